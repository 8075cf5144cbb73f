"""The dynamics reference against identities and peers beyond the plain comparisons.

Oracles: the gravity passes and the gravity regressor at rest (1e-12); the energy balance
``d/dt (T + V) = qd . tau`` along ``q(t) = q0 + qd t + qdd t^2 / 2`` and the skew symmetry
``qd^T (Mdot - 2 C) qd = 0``, by central differences; Pinocchio's joint torque regressor
column by column, and ``rnea`` of a model with other inertial parameters; Pinocchio with a
payload body appended and with armature; MuJoCo's ``mj_inverse`` and full mass matrix on an
MJCF written here; batches against one configuration at a time; every bad argument.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity import calls
from dqgravity.algebra.dual_quaternion import DQ_IDENTITY
from dqgravity.algebra.inertia import inertia_matrix
from dqgravity.reference import dynamics as ref

from ..conftest import (
    RTOL,
    assert_close,
    pinocchio_dynamics_model,
    random_q,
    random_unit_quaternion,
    se3_from_dq,
)
from .test_dynamics import assert_rel, random_rigid_tree


def _tree(seed: int, n_links: int = 9) -> dqg.Model:
    rng = np.random.default_rng(1000 + seed)
    while True:
        robot = random_rigid_tree(rng, n_links)
        if robot.n >= 2:
            return robot


def _pose(rng: np.random.Generator) -> dict[str, Any]:
    return {"gravity": rng.normal(size=3) * 5, "base_orientation": random_unit_quaternion(rng)}


def _payload(rng: np.random.Generator, robot: dqg.Model) -> dict[str, Any]:
    """A rigid body and a point mass on two random links (either may be a base link)."""
    a, b = rng.choice(len(robot.link_names), size=2, replace=False)
    body = dqg.RigidBody(1.5, rng.normal(size=3) * 0.1, (0.02, 0.001, 0.0, 0.03, 0.0, 0.04))
    return {
        robot.link_names[int(a)]: body,
        robot.link_names[int(b)]: dqg.Centroid(0.7, (0, 0, 0.1)),
    }


# -- at rest: the gravity passes ---------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
def test_at_rest_the_efforts_are_the_gravity_torques(seed: int) -> None:
    robot = _tree(seed)
    rng = np.random.default_rng(seed)
    q = random_q(rng, robot, (4,))
    zero = np.zeros_like(q)
    for kw in ({}, {**_pose(rng), "payload": _payload(rng, robot)}):
        expected = robot.gravity_torques(q, **kw)
        assert_close(ref.inverse_dynamics(robot, q, zero, zero, **kw), expected, RTOL)
        assert_close(ref.nonlinear_effects(robot, q, zero, **kw), expected, RTOL)
    ur5 = dqg.load("ur5")
    q = random_q(rng, ur5, (3,))
    assert_close(dqg.inverse_dynamics(ur5, q, 0 * q, 0 * q), ur5.gravity_torques(q), RTOL)


@pytest.mark.parametrize("seed", range(4))
def test_regressor_at_rest_is_the_gravity_regressor(seed: int) -> None:
    robot = _tree(seed)
    rng = np.random.default_rng(seed)
    q = random_q(rng, robot, (3,))
    pose = _pose(rng)
    y = ref.dynamics_regressor(robot, q, 0 * q, 0 * q, **pose).reshape(3, robot.n, -1, 10)
    g = robot.gravity_regressor(q, **pose).reshape(3, robot.n, -1, 4)
    assert_close(y[..., :4], g, RTOL)
    assert np.all(y[..., 4:] == 0.0)  # rotational inertia does not feel gravity


# -- energy ------------------------------------------------------------------------------


def _energy(robot: dqg.Model, q: np.ndarray, qd: np.ndarray, pose: dict[str, Any]) -> Any:
    m = ref.mass_matrix(robot, q, payload=pose.get("payload"))
    kinetic = 0.5 * np.einsum("...i,...ij,...j->...", qd, m, qd)
    return kinetic + robot.potential_energy(q, **pose)


@pytest.mark.parametrize("seed", range(6))
def test_power_is_the_rate_of_energy(seed: int) -> None:
    """``d/dt (T + V) = qd . tau`` at t = 0 along q(t) = q0 + qd t + qdd t^2 / 2."""
    robot = _tree(seed)
    rng = np.random.default_rng(seed)
    robot = replace(robot, joint_armature=rng.uniform(0, 0.2, robot.n))
    pose = {**_pose(rng), "payload": _payload(rng, robot)}
    q0 = random_q(rng, robot, bound=np.pi)
    qd, qdd = rng.normal(size=(2, robot.n))
    h = 1e-4
    t = np.array([-2 * h, -h, h, 2 * h])[:, None]
    energy = _energy(robot, q0 + qd * t + 0.5 * qdd * t**2, qd + qdd * t, pose)
    rate = (8 * (energy[2] - energy[1]) - (energy[3] - energy[0])) / (12 * h)
    power = qd @ ref.inverse_dynamics(robot, q0, qd, qdd, **pose)
    assert abs(rate - power) <= 1e-7 * max(1.0, abs(power), float(np.max(np.abs(energy))))


@pytest.mark.parametrize("seed", range(4))
def test_mdot_minus_two_c_is_skew(seed: int) -> None:
    """``qd^T (Mdot - 2 C) qd = 0`` with ``C qd = nle(q, qd) - g(q)``."""
    robot = _tree(seed)
    rng = np.random.default_rng(seed)
    q = random_q(rng, robot, bound=np.pi)
    qd = rng.normal(size=robot.n)
    h = 1e-5
    m_dot = (ref.mass_matrix(robot, q + h * qd) - ref.mass_matrix(robot, q - h * qd)) / (2 * h)
    c_qd = ref.nonlinear_effects(robot, q, qd) - robot.gravity_torques(q)
    value = qd @ m_dot @ qd - 2 * qd @ c_qd
    assert abs(value) <= 1e-7 * max(1.0, float(np.abs(qd @ m_dot @ qd)))


def test_mass_matrix_is_symmetric_positive_definite() -> None:
    robot = _tree(0, n_links=12)
    q = random_q(np.random.default_rng(0), robot, (5,))
    m = ref.mass_matrix(robot, q)
    assert np.array_equal(m, np.swapaxes(m, -1, -2))
    massive = all(robot.body_centroid[i, 0] > 0 for i in range(robot.n))
    if massive:
        assert np.all(np.linalg.eigvalsh(m) > 0)


# -- Pinocchio: regressor, payload, armature -----------------------------------------------


def test_regressor_columns_are_pinocchio_joint_regressor(pin: Any) -> None:
    """The columns of each joint's child link (placement identity: the frame O_i) equal
    Pinocchio's ``computeJointTorqueRegressor`` columns of that joint."""
    robot = _tree(3, n_links=10)
    rng = np.random.default_rng(3)
    pm = pinocchio_dynamics_model(robot)
    data = pm.createData()
    q = random_q(rng, robot, bound=np.pi)
    qd, qdd = rng.normal(size=(2, robot.n))
    theirs = pin.computeJointTorqueRegressor(pm, data, q, qd, qdd)
    ours = ref.dynamics_regressor(robot, q, qd, qdd, gravity=pm.gravity.linear)
    compared = 0
    for link in range(len(robot.link_names)):
        i = int(robot.link_joint[link])
        if i >= 0 and np.array_equal(robot.link_placement[link], DQ_IDENTITY):
            cols = slice(10 * link, 10 * link + 10)
            assert_rel(ours[:, cols], theirs[:, 10 * i : 10 * i + 10], what=str(link))
            compared += 1
    assert compared == robot.n


@pytest.mark.parametrize("seed", range(3))
def test_regressor_times_other_parameters_is_their_rnea(pin: Any, seed: int) -> None:
    """The regressor depends on the kinematics only: times the parameters of a model with
    the same joints and other masses and inertias it is that model's ``rnea``."""
    robot = _tree(seed)
    rng = np.random.default_rng(50 + seed)
    n_links = len(robot.link_names)
    other = random_rigid_tree(np.random.default_rng(70 + seed), n_links)
    heavier = replace(
        robot,
        link_centroid=robot.link_centroid * rng.uniform(0.5, 2.0, (n_links, 1)),
        link_inertia=other.link_inertia * (robot.link_centroid[:, :1] > 0),
    )
    pose = _pose(rng)
    q = random_q(rng, robot, bound=np.pi)
    qd, qdd = rng.normal(size=(2, robot.n))
    y = ref.dynamics_regressor(robot, q, qd, qdd, **pose)
    g0 = dqg.qto_matrix(pose["base_orientation"]).T @ pose["gravity"]
    for model in (robot, heavier):
        pm = pinocchio_dynamics_model(model, gravity=g0)
        expected = pin.rnea(pm, pm.createData(), q, qd, qdd)
        assert_rel(y @ model.inertial_parameters(), expected, what=model.name)


@pytest.mark.parametrize("seed", range(4))
def test_payload_and_armature_against_pinocchio(pin: Any, seed: int) -> None:
    robot = _tree(seed)
    rng = np.random.default_rng(seed)
    armature = rng.uniform(0, 0.3, robot.n)
    robot = replace(robot, joint_armature=armature)
    carried = [k for k in range(len(robot.link_names)) if robot.link_joint[k] >= 0]
    link = carried[int(rng.integers(len(carried)))]
    body = dqg.RigidBody(2.0, rng.normal(size=3) * 0.1, (0.03, 0.002, -0.001, 0.02, 0.0, 0.04))
    pose = _pose(rng)
    pm = pinocchio_dynamics_model(
        robot, gravity=dqg.qto_matrix(pose["base_orientation"]).T @ pose["gravity"]
    )
    pm.armature = armature
    inertia = inertia_matrix(body.inertia)
    pm.appendBodyToJoint(
        int(robot.link_joint[link]) + 1,
        pin.Inertia(body.mass, np.array(body.com), inertia),
        se3_from_dq(robot.link_placement[link]),
    )
    data = pm.createData()
    payload = {robot.link_names[link]: body}
    q = random_q(rng, robot, bound=np.pi)
    qd, qdd = rng.normal(size=(2, robot.n))
    tau = ref.inverse_dynamics(robot, q, qd, qdd, payload=payload, **pose)
    assert_rel(tau, pin.rnea(pm, data, q, qd, qdd), what="rnea with payload and armature")
    m = np.triu(pin.crba(pm, data, q))
    assert_rel(ref.mass_matrix(robot, q, payload=payload), m + np.triu(m, 1).T, what="crba")
    plain = replace(robot, joint_armature=np.zeros(robot.n))
    assert_close(
        tau - ref.inverse_dynamics(plain, q, qd, qdd, payload=payload, **pose), armature * qdd
    )


# -- MuJoCo -------------------------------------------------------------------------------

_MJCF = """<mujoco model="chain">
  <option gravity="0.3 -0.4 -9.81"/>
  <worldbody>
    <body name="a" pos="0.1 0 0.2" quat="0.9 0.1 0.3 0.2">
      <joint name="j1" type="hinge" axis="0 0.6 0.8" armature="0.05"/>
      <inertial pos="0.05 0.02 0.1" quat="0.8 0.2 0.1 0.4" mass="2" diaginertia="0.03 0.04 0.05"/>
      <body name="b" pos="0 0.1 0.3" quat="0.7 -0.2 0.5 0.1">
        <joint name="j2" type="slide" axis="1 0 0" armature="0.2"/>
        <inertial pos="0.1 0 0" mass="1.2" diaginertia="0.01 0.02 0.025"/>
        <body name="c" pos="0.2 0.05 0" quat="0.6 0.3 -0.3 0.4">
          <joint name="j3" type="hinge" axis="1 1 0"/>
          <inertial pos="0 0.04 0.12" quat="0.5 0.5 -0.5 0.5" mass="0.8"
                    diaginertia="0.004 0.006 0.009"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _unit(values: Any) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    return v / np.linalg.norm(v)


def _chain_model(mujoco: Any) -> tuple[dqg.Model, Any]:
    """The MJCF above compiled by MuJoCo, and the same chain through the Builder from
    MuJoCo's compiled bodies (positions, orientations, inertial frames, armature)."""
    m = mujoco.MjModel.from_xml_string(_MJCF)
    b = dqg.Builder("chain")
    b.add_link("world")
    for body in range(1, m.nbody):
        name = m.body(body).name
        rot = dqg.qto_matrix(_unit(m.body_iquat[body]))
        six = (rot @ np.diag(m.body_inertia[body]) @ rot.T)[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
        b.add_link(name, mass=float(m.body_mass[body]), com=m.body_ipos[body], inertia=six)
        j = int(m.body_jntadr[body])
        kind = "revolute" if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE else "prismatic"
        b.add_joint(
            m.joint(j).name,
            m.body(int(m.body_parentid[body])).name,
            name,
            kind,
            xyz=m.body_pos[body],
            quat=_unit(m.body_quat[body]),
            axis=m.jnt_axis[j],
        )
    robot = b.build()
    return replace(robot, joint_armature=np.array(m.dof_armature)), m


def test_mujoco_inverse_dynamics_and_mass_matrix(mujoco: Any) -> None:
    robot, m = _chain_model(mujoco)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(7)
    for _ in range(4):
        q = rng.uniform(-2, 2, robot.n)
        qd, qdd = rng.normal(size=(2, robot.n))
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        tau = ref.inverse_dynamics(robot, q, qd, qdd, gravity=m.opt.gravity)
        assert_rel(tau, d.qfrc_inverse, what="mj_inverse")
        full = np.zeros((m.nv, m.nv))
        if hasattr(d, "qM"):  # older MuJoCo: mj_fullM(m, dst, qM)
            mujoco.mj_fullM(m, full, d.qM)
        else:
            mujoco.mj_fullM(m, d, full)
        assert_rel(ref.mass_matrix(robot, q), full, what="mj_fullM")


# -- batches and arguments ------------------------------------------------------------------


def test_batches_broadcast_and_equal_one_configuration_at_a_time() -> None:
    robot = _tree(1)
    rng = np.random.default_rng(1)
    q = random_q(rng, robot, (2, 3))
    qd = rng.normal(size=robot.n)  # one velocity for the whole batch
    qdd = rng.normal(size=(3, robot.n))
    tau = dqg.inverse_dynamics(robot, q, qd, qdd)
    m = robot.mass_matrix(q)
    y = robot.dynamics_regressor(q, qd, qdd)
    assert tau.shape == (2, 3, robot.n) and m.shape == (2, 3, robot.n, robot.n)
    for i in range(2):
        for j in range(3):
            assert_close(tau[i, j], ref.inverse_dynamics(robot, q[i, j], qd, qdd[j]), RTOL)
            assert_close(m[i, j], ref.mass_matrix(robot, q[i, j]), RTOL)
            assert_close(y[i, j], ref.dynamics_regressor(robot, q[i, j], qd, qdd[j]), RTOL)
    # M qdd + nle is the inverse dynamics
    nle = robot.nonlinear_effects(q, qd)
    assert_close(np.einsum("...ij,...j->...i", m, qdd) + nle, tau, 1e-11)


def test_the_front_door_is_the_method_and_agrees_with_the_reference() -> None:
    """The public call is the method, documented by the reference; NumPy inputs run the C
    core (or the reference without it), equal to the reference to round-off."""
    robot = dqg.load("ur5")
    q = np.full(6, 0.3)
    for name in ("inverse_dynamics", "nonlinear_effects", "mass_matrix", "dynamics_regressor"):
        assert getattr(dqg, name) is getattr(calls, name)
        assert getattr(robot, name).__func__ is getattr(calls, name)
        assert getattr(calls, name).__doc__ == getattr(ref, name).__doc__
        assert name in dqg.__all__
    args = (q, q, q)
    assert_close(robot.inverse_dynamics(*args), ref.inverse_dynamics(robot, *args), 1e-13)
    assert calls.route_dynamics(q, [0.0] * 6, 0.0, None) == calls.NUMPY


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"qd": np.zeros(5)}, r"qd has shape \(5,\)"),
        ({"qdd": np.zeros((2, 7))}, r"qdd has shape \(2, 7\)"),
        ({"qd": [0, 0, np.inf, 0, 0, 0]}, r"qd\[2\] is inf"),
        ({"qdd": "fast"}, "qdd must be numbers"),
        ({"qd": np.zeros((3, 6)), "qdd": np.zeros((2, 6))}, "do not broadcast"),
        ({"gravity": (0, 0)}, "gravity must have shape"),
        ({"base_orientation": (1, 1, 0, 0)}, "not a unit quaternion"),
        ({"payload": {"nowhere": dqg.Centroid(1.0)}}, "unknown link 'nowhere'"),
    ],
)
def test_bad_arguments_are_named(kwargs: dict[str, Any], words: str) -> None:
    robot = dqg.load("ur5")
    args = {"q": np.zeros(6), "qd": np.zeros(6), "qdd": np.zeros(6), **kwargs}
    with pytest.raises(dqg.InputError, match=words):
        robot.inverse_dynamics(args.pop("q"), args.pop("qd"), args.pop("qdd"), **args)


def test_a_foreign_velocity_sends_the_call_to_its_library() -> None:
    """The route looks at qd and qdd as much as at q: a PyTorch qd with NumPy q and qdd
    runs the array-API version and returns a tensor, equal to the NumPy call."""
    torch = pytest.importorskip("torch")
    robot = dqg.load("ur5")
    q = np.full(6, 0.2)
    out = robot.inverse_dynamics(q, torch.full((6,), 0.5, dtype=torch.float64), q)
    assert isinstance(out, torch.Tensor)
    assert_close(out.numpy(), robot.inverse_dynamics(q, np.full(6, 0.5), q), 1e-12)
    assert calls.route_dynamics(q, q, torch.zeros(6)) == calls.ARRAYS
