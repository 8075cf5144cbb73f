"""Random robot descriptions for tests, and an independent potential energy.

The potential energy here uses 4x4 homogeneous matrices built from the same description
the :class:`dqgravity.Builder` receives, so it shares no code with the library.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import dqgravity as dqg

KINDS = ("revolute", "continuous", "prismatic", "helical", "fixed")


@dataclass
class JointSpec:
    name: str
    parent: str
    child: str
    kind: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray
    pitch: float


@dataclass
class TreeSpec:
    links: dict[str, tuple[float, np.ndarray]] = field(default_factory=dict)
    joints: list[JointSpec] = field(default_factory=list)

    def build(self, name: str = "random") -> dqg.Model:
        b = dqg.Builder(name)
        for link, (mass, com) in self.links.items():
            b.add_link(link, mass=mass, com=com)
        for j in self.joints:
            b.add_joint(
                j.name, j.parent, j.child, j.kind, xyz=j.xyz, rpy=j.rpy, axis=j.axis, pitch=j.pitch
            )
        return b.build()


def planar_arm(m1: float, a: float, m2: float, b: float, l1: float) -> dqg.Model:
    """The planar arm ``base - upper - fore`` in the x-z plane: continuous hinges ``shoulder``
    and ``elbow`` about y (no limits), the elbow ``l1`` along x; ``upper`` has ``m1`` at
    ``(a, 0, 0)``, ``fore`` ``m2`` at ``(b, 0, 0)``, both point masses."""
    builder = dqg.Builder("arm")
    builder.add_link("base")
    builder.add_link("upper", mass=m1, com=(a, 0, 0))
    builder.add_link("fore", mass=m2, com=(b, 0, 0))
    builder.add_joint("shoulder", "base", "upper", "continuous", axis=(0, 1, 0))
    builder.add_joint("elbow", "upper", "fore", "continuous", axis=(0, 1, 0), xyz=(l1, 0, 0))
    return builder.build()


def random_tree(
    rng: np.random.Generator, n_links: int = 8, kinds: tuple[str, ...] = KINDS
) -> TreeSpec:
    """A random tree: each new link hangs from a random earlier one, by a random joint kind."""
    spec = TreeSpec()
    spec.links["base"] = (float(rng.uniform(0, 2)), rng.normal(size=3) * 0.1)
    names = ["base"]
    for k in range(1, n_links):
        link = f"link{k}"
        mass = 0.0 if rng.random() < 0.15 else float(rng.uniform(0.1, 5.0))
        spec.links[link] = (mass, rng.normal(size=3) * 0.2)
        parent = names[int(rng.integers(0, len(names)))]
        kind = kinds[int(rng.integers(0, len(kinds)))]
        spec.joints.append(
            JointSpec(
                name=f"j{k}",
                parent=parent,
                child=link,
                kind=kind,
                xyz=rng.normal(size=3) * 0.3,
                rpy=rng.uniform(-np.pi, np.pi, size=3),
                axis=rng.normal(size=3),
                pitch=float(rng.normal() * 0.05),
            )
        )
        names.append(link)
    return spec


def movable_tree(rng: np.random.Generator, n_links: int) -> tuple[TreeSpec, dqg.Model]:
    """A random tree (spec, model) with at least two movable joints."""
    while True:
        spec = random_tree(rng, n_links=n_links)
        robot = spec.build()
        if robot.n >= 2:
            return spec, robot


def rot_rpy(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def rot_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' formula."""
    u = axis / np.linalg.norm(axis)
    k = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def homogeneous(rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    h = np.eye(4)
    h[:3, :3] = rot
    h[:3, 3] = trans
    return h


def rot_quat(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def link_poses(spec: TreeSpec, model: dqg.Model, q: np.ndarray) -> dict[str, np.ndarray]:
    """base_from_link 4x4 matrices, by forward kinematics on the description."""
    pose = {"base": np.eye(4)}
    qi = {name: q[i] for i, name in enumerate(model.joint_names)}
    pending = list(spec.joints)
    while pending:
        rest = []
        for j in pending:
            if j.parent not in pose:
                rest.append(j)
                continue
            u = j.axis / np.linalg.norm(j.axis)
            x = qi.get(j.name, 0.0)
            if j.kind in ("revolute", "continuous"):
                motion = homogeneous(rot_axis(u, x), np.zeros(3))
            elif j.kind == "prismatic":
                motion = homogeneous(np.eye(3), x * u)
            elif j.kind == "helical":
                motion = homogeneous(rot_axis(u, x), j.pitch * x * u)
            else:
                motion = np.eye(4)
            pose[j.child] = pose[j.parent] @ homogeneous(rot_rpy(j.rpy), j.xyz) @ motion
        pending = rest
    return pose


def potential_energy(
    spec: TreeSpec,
    model: dqg.Model,
    q: np.ndarray,
    gravity: np.ndarray,
    base_orientation: np.ndarray,
    payload: dict[str, list[dqg.Centroid]] | None = None,
) -> float:
    """V = -sum m g . c, with g and c in the base frame."""
    g0 = rot_quat(base_orientation).T @ gravity
    poses = link_poses(spec, model, q)
    energy = 0.0
    masses = [(link, m, c) for link, (m, c) in spec.links.items()]
    for link, centroids in (payload or {}).items():
        masses += [(link, c.mass, np.array(c.com)) for c in centroids]
    for link, m, c in masses:
        p = poses[link] @ np.append(c, 1.0)
        energy -= m * float(g0 @ p[:3])
    return energy
