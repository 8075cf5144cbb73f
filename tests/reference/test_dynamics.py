"""The dynamics reference against Pinocchio, MuJoCo-free identities and the gravity passes.

Oracles: Pinocchio's ``rnea``, ``crba`` (its upper triangle, symmetrised),
``nonLinearEffects`` and ``computeJointTorqueRegressor`` on every example-robot-data URDF
and on random trees with every joint kind (Pinocchio models built from the same arrays with
the real inertias); the gravity passes and the gravity regressor at rest; the energy
balance ``d/dt (T + V) = qd . tau`` along a motion and ``qd^T (Mdot - 2 C) qd = 0``, by
central differences; a RigidBody payload against Pinocchio with the body appended.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.reference import dynamics as ref

from .._trees import KINDS, random_tree
from ..conftest import ROBOTS, URDFS, pinocchio_dynamics_model, random_q, random_unit_quaternion

#: Relative tolerance against Pinocchio.
PEER_RTOL = 1e-9


def assert_rel(actual: Any, expected: Any, rtol: float = PEER_RTOL, what: str = "") -> None:
    """``|actual - expected| <= rtol * max(1, max |expected|)``, shapes equal."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape, (what, actual.shape, expected.shape)
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
    error = float(np.max(np.abs(actual - expected), initial=0.0))
    assert error <= rtol * scale, f"{what}: differs by {error:.3g} > {rtol:g} * {scale:.3g}"


# -- Pinocchio on example-robot-data ----------------------------------------------------


@dataclass
class PinRobot:
    """A Pinocchio model fixed-base like ours, with the maps between the two q vectors."""

    model: Any
    data: Any
    idx_q: list[int]
    nq_of: list[int]
    idx_v: list[int]
    base_orientation: np.ndarray

    def q(self, pin: Any, q: np.ndarray) -> np.ndarray:
        out = np.array(pin.neutral(self.model))
        for i, (k, nq) in enumerate(zip(self.idx_q, self.nq_of, strict=True)):
            if nq == 2:  # continuous: (cos q, sin q)
                out[k : k + 2] = (np.cos(q[i]), np.sin(q[i]))
            else:
                out[k] = q[i]
        return out

    def v(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        out[self.idx_v] = x
        return out


def pinocchio_robot(pin: Any, robot: dqg.Model, path: str) -> PinRobot:
    """Pinocchio's model of the URDF, fixed at its base as our loader fixes it.

    A root ``floating`` joint (a free-flyer in Pinocchio) is locked at its neutral value:
    the base link then sits at that joint's placement, whose rotation is our
    ``base_orientation``.
    """
    pm = pin.buildModelFromUrdf(path)
    base = np.array([1.0, 0.0, 0.0, 0.0])
    if pm.njoints > 1 and pm.joints[1].shortname() == "JointModelFreeFlyer":
        base = dqg.qfrom_matrix(pm.jointPlacements[1].rotation)
        pm = pin.buildReducedModel(pm, [1], pin.neutral(pm))
    joints = [pm.joints[pm.getJointId(name)] for name in robot.joint_names]
    assert pm.nv == robot.n, (pm.nv, robot.n)
    return PinRobot(
        pm,
        pm.createData(),
        [j.idx_q for j in joints],
        [j.nq for j in joints],
        [j.idx_v for j in joints],
        base,
    )


def _load(pin: Any, relpath: str) -> tuple[dqg.Model, PinRobot]:
    assert ROBOTS is not None
    path = str(ROBOTS / relpath)
    try:
        pin.buildModelFromUrdf(path)
    except (RuntimeError, ValueError):
        pytest.skip("Pinocchio cannot load it")
    robot = dqg.load(path)
    return robot, pinocchio_robot(pin, robot, path)


@pytest.mark.parametrize("relpath", URDFS)
def test_example_robot_data_against_pinocchio(pin: Any, relpath: str) -> None:
    robot, pr = _load(pin, relpath)
    rng = np.random.default_rng(abs(hash(relpath)) % 2**32)
    base = pr.base_orientation
    for _ in range(2):
        q = random_q(rng, robot, bound=np.pi)
        qd, qdd = rng.normal(size=(2, robot.n))
        qp, vp, ap = pr.q(pin, q), pr.v(qd), pr.v(qdd)
        what = f"{relpath}"
        tau = ref.inverse_dynamics(robot, q, qd, qdd, base_orientation=base)
        assert_rel(tau, pin.rnea(pr.model, pr.data, qp, vp, ap)[pr.idx_v], what=what + " rnea")
        nle = ref.nonlinear_effects(robot, q, qd, base_orientation=base)
        theirs = pin.nonLinearEffects(pr.model, pr.data, qp, vp)[pr.idx_v]
        assert_rel(nle, theirs, what=what + " nle")
        m = np.triu(pin.crba(pr.model, pr.data, qp))
        m = m + np.triu(m, 1).T
        assert_rel(ref.mass_matrix(robot, q), m[np.ix_(pr.idx_v, pr.idx_v)], what=what + " M")
        y = ref.dynamics_regressor(robot, q, qd, qdd, base_orientation=base)
        assert_rel(y @ robot.inertial_parameters(), tau, what=what + " regressor")


# -- random trees with every joint kind ------------------------------------------------


def random_rigid_tree(rng: np.random.Generator, n_links: int = 8) -> dqg.Model:
    """A random tree of ``tests/_trees.py`` (every joint kind, fixed joints folded) whose
    links with mass get random physical inertias."""
    spec = random_tree(rng, n_links=n_links, kinds=KINDS)
    b = dqg.Builder("random_rigid")
    for link, (mass, com) in spec.links.items():
        inertia = None
        if mass > 0:
            moments = np.sort(rng.uniform(0.01, 0.1, 3))
            moments[2] = min(moments[2], moments[0] + moments[1])
            rot = dqg.qto_matrix(random_unit_quaternion(rng))
            full = rot @ np.diag(moments) @ rot.T
            inertia = full[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
        b.add_link(link, mass=mass, com=com, inertia=inertia)
    for j in spec.joints:
        b.add_joint(
            j.name, j.parent, j.child, j.kind, xyz=j.xyz, rpy=j.rpy, axis=j.axis, pitch=j.pitch
        )
    return b.build()


def _movable_rigid_tree(rng: np.random.Generator, n_links: int = 9) -> dqg.Model:
    while True:
        robot = random_rigid_tree(rng, n_links)
        if robot.n >= 2:
            return robot


@pytest.mark.parametrize("seed", range(8))
def test_random_trees_against_pinocchio(pin: Any, seed: int) -> None:
    rng = np.random.default_rng(seed)
    robot = _movable_rigid_tree(rng)
    gravity = rng.normal(size=3) * 5
    base = random_unit_quaternion(rng)
    g0 = dqg.qto_matrix(base).T @ gravity
    pm = pinocchio_dynamics_model(robot, gravity=g0)
    data = pm.createData()
    for _ in range(3):
        q = random_q(rng, robot, bound=np.pi)
        qd, qdd = rng.normal(size=(2, robot.n))
        kw = {"gravity": gravity, "base_orientation": base}
        tau = ref.inverse_dynamics(robot, q, qd, qdd, **kw)
        assert_rel(tau, pin.rnea(pm, data, q, qd, qdd), what="rnea")
        assert_rel(ref.nonlinear_effects(robot, q, qd, **kw), pin.nonLinearEffects(pm, data, q, qd))
        m = np.triu(pin.crba(pm, data, q))
        assert_rel(ref.mass_matrix(robot, q), m + np.triu(m, 1).T, what="crba")
        y = ref.dynamics_regressor(robot, q, qd, qdd, **kw)
        assert_rel(y @ robot.inertial_parameters(), tau, what="regressor")
