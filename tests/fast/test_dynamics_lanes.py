"""The C core's Newton-Euler in lanes, its joints of aligned axes, and its overflow check.

Oracles: the core's own one-configuration call (a batch runs DQG_DYN_LANES configurations
side by side and the rest one by one: every row equals the call for that row alone, bit
for bit, for batch sizes 1 to 17, odd sizes and on several threads); Pinocchio's ``rnea``,
``crba`` and the reference (:mod:`dqgravity.reference.dynamics`) on random trees whose
axes are along ``+-e_x``, ``+-e_y``, ``+-e_z`` or elsewhere, with neutral rotations that
are or are not the identity (the cases the plan's ``axis_kind`` and ``neutral_turns`` tell
apart); and finite arguments whose efforts overflow are refused, naming their magnitudes.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity._errors import InputError
from dqgravity.fast import dynamics as dyn
from dqgravity.model.defaults import DEFAULT_GRAVITY
from dqgravity.reference import dynamics as ref
from dqgravity.reference.gravity import base_gravity

from .._trees import random_tree
from ..conftest import assert_close, example_robot, random_q, random_unit_quaternion
from .test_dynamics_core import KINDS, _build, _pin_rows, _symmetric, pinocchio_dynamics_model

_core = pytest.importorskip("dqgravity.fast._core")

PIN_RTOL = 1e-9
ROBOT_FILES = (
    "ur_description/urdf/ur5_robot.urdf",
    "panda_description/urdf/panda.urdf",
    "talos_data/robots/talos_full_v2.urdf",
)
AXES = tuple(s * e for e in np.eye(3) for s in (1.0, -1.0))
#: rpy of neutral rotations that are the identity, turn by quarter turns, or anywhere
RPYS = ((0.0, 0.0, 0.0), (0.0, np.pi / 2, 0.0), (-np.pi / 2, 0.0, 0.0), None)


def _aligned_tree(seed: int) -> dqg.Model:
    """A random tree of every joint kind whose axes are mostly along +-e_k and whose
    neutral rotations are mostly the identity or quarter turns."""
    rng = np.random.default_rng(seed)
    while True:
        spec = random_tree(rng, n_links=10, kinds=KINDS)
        for j in spec.joints:
            pick = int(rng.integers(0, len(AXES) + 1))
            if pick < len(AXES):
                j.axis = AXES[pick] * rng.choice([1.0, 2.5])  # the loader normalises
            rpy = RPYS[int(rng.integers(0, len(RPYS)))]
            if rpy is not None:
                j.rpy = np.array(rpy)
        robot = _build(spec, rng, name=f"aligned{seed}")
        if robot.n >= 3:
            return robot


def _states(robot: dqg.Model, rows: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    q = random_q(rng, robot, (rows,))
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)


def _plan(robot: dqg.Model) -> Any:
    """The core's plan of ``robot`` without joint limits (so that any q is computed)."""
    return _core.DynamicsPlan(*dyn.make_dynamics_plan(robot), None)


def _one_by_one(plan: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    return np.stack([_core.rnea(plan, q[r], qd[r], qdd[r], 1) for r in range(q.shape[0])])


# -- lanes ---------------------------------------------------------------------------------


@pytest.mark.parametrize("relpath", ROBOT_FILES)
def test_every_batch_size_gives_the_rows_of_one_configuration(relpath: str) -> None:
    robot = dqg.load(example_robot(relpath))
    plan = _plan(robot)
    q, qd, qdd = _states(robot, 17, 1)
    alone = _one_by_one(plan, q, qd, qdd)
    for rows in range(1, 18):
        batch = _core.rnea(plan, q[:rows], qd[:rows], qdd[:rows], 1)
        assert batch is not None and np.array_equal(batch, alone[:rows]), rows


@pytest.mark.parametrize("seed", range(4))
def test_lanes_of_trees_with_aligned_and_other_axes(seed: int) -> None:
    robot = _aligned_tree(seed)
    plan = _plan(robot)
    kinds = dyn.make_dynamics_plan(robot)[0][:-1, dyn.DYNAMICS_LAYOUT["axis_kind"]]
    assert set(kinds.ravel()) <= {0.0, 1.0, 2.0, 3.0}
    q, qd, qdd = _states(robot, 21, 2 + seed)
    assert np.array_equal(_core.rnea(plan, q, qd, qdd, 1), _one_by_one(plan, q, qd, qdd))


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_threads_split_odd_batches_into_the_same_rows(threads: int) -> None:
    robot = dqg.load("ur5")
    plan = dyn.dynamics_plan(robot)
    rows = _core.DYNAMICS_PARALLEL_MIN_WORK // robot.n + 13  # several threads, odd
    q, qd, qdd = _states(robot, rows, 3)
    out = _core.rnea(plan, q, qd, qdd, threads)
    assert out is not None
    assert np.array_equal(out, _one_by_one(plan, q, qd, qdd))
    assert np.array_equal(out, dyn.inverse_dynamics(robot, q, qd, qdd))


@pytest.mark.filterwarnings("ignore::dqgravity.JointLimitWarning")
def test_a_far_angle_in_one_lane_only() -> None:
    """Lanes whose angles need the C library's sin and cos (beyond the polynomials' range)
    next to lanes that do not: each row as alone, and as the reference."""
    robot = dqg.load("ur5")
    plan = _plan(robot)
    q, qd, qdd = _states(robot, 9, 4)
    q[3, 2] = 4e5
    q[8, 0] = -1e6
    out = _core.rnea(plan, q, qd, qdd, 1)
    assert np.array_equal(out, _one_by_one(plan, q, qd, qdd))
    for r in (3, 8):
        assert_close(out[r], ref.inverse_dynamics(robot, q[r], qd[r], qdd[r]), 1e-9)


# -- aligned axes against Pinocchio ----------------------------------------------------


@pytest.mark.usefixtures("pin")
@pytest.mark.parametrize("seed", range(5))
def test_aligned_axes_agree_with_pinocchio(seed: int) -> None:
    import pinocchio as pin

    robot = _aligned_tree(10 + seed)
    rng = np.random.default_rng(seed)
    robot = dataclasses.replace(robot, joint_armature=rng.uniform(0, 0.5, robot.n))
    gravity, base = rng.normal(size=3) * 5, random_unit_quaternion(rng)
    pm = pinocchio_dynamics_model(robot, base_gravity(gravity, base))
    pd = pm.createData()
    q, qd, qdd = _states(robot, 11, 20 + seed)  # lanes and one by one
    pose = {"gravity": gravity, "base_orientation": base}
    tau = dyn.inverse_dynamics(robot, q, qd, qdd, **pose)
    assert_close(tau, _pin_rows(lambda *x: pin.rnea(pm, pd, *x), q, qd, qdd), PIN_RTOL)
    mass = dyn.mass_matrix(robot, q)
    assert_close(mass, _pin_rows(lambda x: _symmetric(pin.crba(pm, pd, x)), q), PIN_RTOL)
    # the default pose through the hot path, in lanes, against the reference
    dyn.dynamics_plan(robot)
    fast = dqg.inverse_dynamics(robot, q, qd, qdd)
    for r in (0, 7, 10):
        assert_close(fast[r], ref.inverse_dynamics(robot, q[r], qd[r], qdd[r]), 1e-11)


def test_a_negative_axis_is_stored_positive_with_negated_weights() -> None:
    b = dqg.Builder("flip")
    b.add_link("base", mass=1.0)
    b.add_link("a", mass=1.0, com=(0.1, 0.2, 0.3), inertia=(0.1, 0.0, 0.0, 0.1, 0.0, 0.1))
    b.add_link("b", mass=1.0, com=(0.1, -0.2, 0.3), inertia=(0.1, 0.0, 0.0, 0.1, 0.0, 0.1))
    b.add_joint("j0", "base", "a", "revolute", xyz=(0, 0, 0.1), axis=(0, -1, 0))
    b.add_joint("j1", "a", "b", "prismatic", xyz=(0.2, 0, 0), rpy=(0.3, 0, 0), axis=(0, 0, -2))
    robot = b.build()
    rows, _ = dyn.make_dynamics_plan(robot)
    col = dyn.DYNAMICS_LAYOUT
    assert rows[:2, col["axis_kind"]].ravel().tolist() == [1.0, 2.0]
    assert rows[:2, col["neutral_turns"]].ravel().tolist() == [0.0, 1.0]
    assert rows[0, col["u"]].tolist() == [0.0, 1.0, 0.0]
    assert rows[0, col["turn"]][0] == -1.0 and rows[1, col["slide"]][0] == -1.0
    q, qd, qdd = _states(robot, 9, 5)
    dyn.dynamics_plan(robot)
    fast = dqg.inverse_dynamics(robot, q, qd, qdd)
    for r in range(9):
        assert_close(fast[r], ref.inverse_dynamics(robot, q[r], qd[r], qdd[r]), 1e-12)


def test_the_core_refuses_an_axis_kind_that_is_not_its_axis() -> None:
    robot = dqg.load("ur5")
    rows, links = dyn.make_dynamics_plan(robot)
    col = dyn.DYNAMICS_LAYOUT
    for column, value in (("axis_kind", 4.0), ("axis_kind", 0.5), ("neutral_turns", 2.0)):
        bad = rows.copy()
        bad[1, col[column]] = value
        with pytest.raises(ValueError, match="plan row 1"):
            _core.DynamicsPlan(bad, links, None)
    wrong = rows.copy()  # joint 0 turns about z: kind 0 (x) does not fit its u
    assert rows[0, col["axis_kind"]][0] == 2.0
    wrong[0, col["axis_kind"]] = 0.0
    with pytest.raises(ValueError, match="plan row 0"):
        _core.DynamicsPlan(wrong, links, None)
    turned = rows.copy()  # marked as not turning, but r_N turns
    turned[0, col["rn"]] = (np.cos(0.1), np.sin(0.1), 0.0, 0.0)
    turned[0, col["neutral_turns"]] = 0.0
    with pytest.raises(ValueError, match="plan row 0"):
        _core.DynamicsPlan(turned, links, None)


# -- overflow ----------------------------------------------------------------------------


@pytest.mark.parametrize("rows", [None, 1, 9, 20])
def test_efforts_that_overflow_are_refused_with_the_magnitudes(rows: int | None) -> None:
    robot = dqg.load("ur5")
    shape = (robot.n,) if rows is None else (rows, robot.n)
    q, qd, qdd = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    robot.inverse_dynamics(q, qd, qdd)  # the plan kept: the hot path is taken
    plan = dyn.dynamics_plan(robot)
    qd[..., 1] = 1e200
    assert _core.rnea(plan, q, qd, qdd, 1) is None
    with pytest.raises(InputError, match=r"efforts overflow.*max \|qd\| = 1e\+200"):
        robot.inverse_dynamics(q, qd, qdd)
    with pytest.raises(InputError, match=r"max \|qd\| = 1e\+200"):
        dqg.nonlinear_effects(robot, q, qd)
    with pytest.raises(InputError, match=r"regressors overflow"):
        dqg.dynamics_regressor(robot, q, qd, qdd)
    out = np.empty(np.atleast_2d(q).shape)
    g0 = np.array(DEFAULT_GRAVITY)
    flat = [np.ascontiguousarray(np.atleast_2d(a)) for a in (q, qd, qdd)]
    assert _core.dynamics(0, plan, g0, *flat, out, 2) > 0


def test_a_mass_matrix_that_overflows_is_refused() -> None:
    b = dqg.Builder("slide")
    b.add_link("base", mass=1.0)
    b.add_link("a", mass=1.0, com=(0.1, 0.0, 0.0))
    b.add_link("b", mass=1.0, com=(0.0, 0.1, 0.0), inertia=(0.1, 0.0, 0.0, 0.1, 0.0, 0.1))
    b.add_joint("j0", "base", "a", "revolute", axis=(0, 0, 1))
    b.add_joint("j1", "a", "b", "prismatic", axis=(1, 0, 0))  # m d^2 about j0 overflows
    robot = b.build()
    q = np.array([0.3, 1e200])
    robot.mass_matrix(np.zeros(2))
    with pytest.raises(InputError, match=r"mass matrices overflow.*max \|q\| = 1e\+200"):
        robot.mass_matrix(q)


def test_finite_large_arguments_still_compute() -> None:
    robot = dqg.load("ur5")
    q, qd, qdd = _states(robot, 9, 6)
    qd *= 1e100  # squares to 1e200: finite
    out = robot.inverse_dynamics(q, qd, qdd)
    assert np.all(np.isfinite(out))
    assert_close(out[2], ref.inverse_dynamics(robot, q[2], qd[2], qdd[2]), 1e-9)
