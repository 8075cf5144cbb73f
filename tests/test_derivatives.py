"""The analytic gravity Jacobian against central differences and against Pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

import dqgravity as dqg

from ._trees import TreeSpec, random_tree

pin = pytest.importorskip("pinocchio")


def random_unit_quaternion(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=4)
    return v / np.linalg.norm(v)


def se3_from_dq(dq: np.ndarray) -> pin.SE3:
    """SE3 of a unit dual quaternion r + eps (1/2) t r, through Pinocchio's quaternion."""
    qr = pin.Quaternion(*dq[:4])
    qp = pin.Quaternion(*dq[4:])
    t = qp * qr.conjugate()
    return pin.SE3(qr.toRotationMatrix(), 2.0 * np.array([t.x, t.y, t.z]))


def pinocchio_model(
    robot: dqg.Model, extra: dict[int, list[dqg.Centroid]] | None = None
) -> pin.Model:
    """Pinocchio model from the flat arrays: N_i, axes, pitches, body centroids C_i.

    ``extra`` adds point masses to joint bodies, com in the joint frame.
    """
    model = pin.Model()
    for i in range(robot.n):
        axis = np.array(robot.joint_axis[i])
        kind = robot.joint_kinds[i]
        if kind in ("revolute", "continuous"):
            jm = (
                pin.JointModelRZ()
                if np.allclose(axis, [0, 0, 1])
                else pin.JointModelRevoluteUnaligned(axis)
            )
        elif kind == "prismatic":
            jm = pin.JointModelPrismaticUnaligned(axis)
        else:
            jm = pin.JointModelHelicalUnaligned(axis, float(robot.joint_pitch[i]))
        jid = model.addJoint(
            int(robot.joint_parent[i]) + 1,
            jm,
            se3_from_dq(np.array(robot.joint_neutral[i])),
            robot.joint_names[i],
        )
        m, *s = robot.body_centroid[i]
        com = np.array(s) / m if m > 0 else np.zeros(3)
        model.appendBodyToJoint(jid, pin.Inertia(m, com, np.eye(3) * 1e-3 * m), pin.SE3.Identity())
        for c in (extra or {}).get(i, []):
            model.appendBodyToJoint(
                jid, pin.Inertia(c.mass, np.array(c.com), np.zeros((3, 3))), pin.SE3.Identity()
            )
    return model


def movable_tree(rng: np.random.Generator, n_links: int) -> tuple[TreeSpec, dqg.Model]:
    """A random tree (spec, model) with at least two movable joints."""
    while True:
        spec = random_tree(rng, n_links=n_links)
        robot = spec.build()
        if robot.n >= 2:
            return spec, robot


def central_differences(
    robot: dqg.Model, q: np.ndarray, h: float = 1e-6, **kw: object
) -> np.ndarray:
    n = robot.n
    steps = np.eye(n) * h
    plus = robot.gravity_torques(q + steps, **kw)  # row j: q + h e_j
    minus = robot.gravity_torques(q - steps, **kw)
    return ((plus - minus) / (2 * h)).T  # [i, j] = d tau_i / d q_j


@pytest.mark.parametrize("seed", range(6))
def test_ur5_jacobian_matches_pinocchio(seed: int) -> None:
    rng = np.random.default_rng(seed)
    robot = dqg.load("ur5")
    gravity = rng.normal(size=3) * 5
    model = pinocchio_model(robot)
    model.gravity = pin.Motion(np.concatenate([gravity, np.zeros(3)]))
    data = model.createData()
    for q in rng.uniform(-np.pi, np.pi, (4, 6)):
        expected = pin.computeGeneralizedGravityDerivatives(model, data, q)
        got = robot.gravity_jacobian(q, gravity=gravity)
        np.testing.assert_allclose(
            got, expected, rtol=0, atol=1e-8 * max(1.0, np.abs(expected).max())
        )


@pytest.mark.parametrize("seed", range(10))
def test_random_tree_jacobian_matches_pinocchio(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    _, robot = movable_tree(rng, int(rng.integers(3, 11)))
    gravity = rng.normal(size=3) * 5
    model = pinocchio_model(robot)
    model.gravity = pin.Motion(np.concatenate([gravity, np.zeros(3)]))
    data = model.createData()
    for q in rng.uniform(-2, 2, (3, robot.n)):
        expected = pin.computeGeneralizedGravityDerivatives(model, data, q)
        got = robot.gravity_jacobian(q, gravity=gravity)
        np.testing.assert_allclose(
            got, expected, rtol=0, atol=1e-8 * max(1.0, np.abs(expected).max())
        )


@pytest.mark.parametrize("seed", range(10))
def test_jacobian_matches_central_differences(seed: int) -> None:
    """Every joint kind, any base orientation, payloads on random links."""
    rng = np.random.default_rng(200 + seed)
    spec, robot = movable_tree(rng, int(rng.integers(3, 12)))
    links = list(spec.links)
    kw: dict[str, object] = {
        "gravity": rng.normal(size=3) * 5,
        "base_orientation": random_unit_quaternion(rng),
        "payload": {
            links[int(rng.integers(0, len(links)))]: dqg.Centroid(1.5, rng.normal(size=3) * 0.2)
        },
    }
    q = rng.uniform(-2, 2, robot.n)
    got = robot.gravity_jacobian(q, **kw)
    expected = central_differences(robot, q, **kw)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6 * max(1.0, np.abs(expected).max()))


def test_jacobian_with_payload_matches_pinocchio() -> None:
    rng = np.random.default_rng(7)
    robot = dqg.load("ur5")
    load = dqg.Centroid(2.5, (0.01, -0.02, 0.05))  # in the flange frame, 0.0823 m along z of O_6
    model = pinocchio_model(robot, {5: [dqg.Centroid(2.5, (0.01, -0.02, 0.05 + 0.0823))]})
    data = model.createData()
    for q in rng.uniform(-np.pi, np.pi, (4, 6)):
        expected = pin.computeGeneralizedGravityDerivatives(model, data, q)
        got = robot.gravity_jacobian(q, payload={"flange": load})
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-8 * np.abs(expected).max())


@pytest.mark.parametrize("shape", [(), (3,), (2, 4)])
def test_batch_shapes_agree_with_single_poses(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(3)
    _, robot = movable_tree(rng, 7)
    q = rng.uniform(-2, 2, (*shape, robot.n))
    got = robot.gravity_jacobian(q)
    assert got.shape == (*shape, robot.n, robot.n)
    flat = q.reshape(-1, robot.n)
    one_by_one = np.stack([robot.gravity_jacobian(x) for x in flat]).reshape(got.shape)
    np.testing.assert_allclose(got, one_by_one, rtol=0, atol=1e-12)


def test_jacobian_rejects_bad_q() -> None:
    robot = dqg.load("ur5")
    with pytest.raises(dqg.InputError, match=r"q has shape \(5,\), expected \(\.\.\., 6\)"):
        robot.gravity_jacobian(np.zeros(5))
    with pytest.raises(dqg.InputError, match="nan"):
        robot.gravity_jacobian([0, 0, np.nan, 0, 0, 0])
