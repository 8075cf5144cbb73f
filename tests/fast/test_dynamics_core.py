"""The dynamics of the C core (dqgravity.fast.dynamics) against Pinocchio and identities.

Oracles: Pinocchio's ``rnea``, ``crba`` (symmetrised) and ``nonLinearEffects`` on
fixed-base models of the example-robot-data URDFs (matched joint by joint by name,
continuous joints as ``(cos q, sin q)``) and on models built from our arrays with the real
body inertias for random trees of every joint kind (revolute, continuous, prismatic,
helical; fixed joints folded); the gravity torques at ``qd = qdd = 0``; the regressor's
linearity (its product with another model's parameters is that model's efforts) and its
gravity columns against ``gravity_regressor``.
"""

from __future__ import annotations

import dataclasses
import zlib
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity._errors import InputError
from dqgravity.algebra.inertia import inertia_matrix, inertia_six
from dqgravity.fast import dynamics as dyn
from dqgravity.model.defaults import DEFAULT_GRAVITY
from dqgravity.reference.gravity import base_gravity

from .._trees import TreeSpec, random_tree
from ..conftest import ROBOTS, URDFS, assert_close, random_q, random_unit_quaternion, se3_from_dq

_core = pytest.importorskip("dqgravity.fast._core")

#: Relative tolerance against Pinocchio.
PIN_RTOL = 1e-9
SHAPES = ((), (3,), (2, 3))
KINDS = ("revolute", "continuous", "prismatic", "helical", "fixed")


# -- models ------------------------------------------------------------------------------


def _random_inertia(rng: np.random.Generator, mass: float) -> tuple[float, ...]:
    """A physical inertia about the com (principal moments obeying the triangle rule),
    turned by a random rotation."""
    moments = rng.uniform(0.05, 0.1, 3) * mass
    quat = random_unit_quaternion(rng)
    rot = np.asarray(dqg.qto_matrix(quat))
    return tuple(float(x) for x in inertia_six(rot @ np.diag(moments) @ rot.T))


def _build(spec: TreeSpec, rng: np.random.Generator, name: str = "tree") -> dqg.Model:
    """The tree of ``spec`` with a random inertia on every link with mass."""
    b = dqg.Builder(name)
    for link, (mass, com) in spec.links.items():
        b.add_link(link, mass=mass, com=com, inertia=_random_inertia(rng, mass) if mass else None)
    for j in spec.joints:
        b.add_joint(
            j.name, j.parent, j.child, j.kind, xyz=j.xyz, rpy=j.rpy, axis=j.axis, pitch=j.pitch
        )
    return b.build()


def _tree(seed: int, n_links: int = 9) -> tuple[TreeSpec, dqg.Model]:
    rng = np.random.default_rng(seed)
    while True:
        spec = random_tree(rng, n_links=n_links, kinds=KINDS)
        robot = _build(spec, rng)
        if robot.n >= 2:
            return spec, robot


def pinocchio_dynamics_model(
    robot: dqg.Model, g0: np.ndarray, extra: list[tuple[int, Any, Any]] | None = None
) -> Any:
    """Pinocchio's fixed-base model of our arrays: ``N_i``, axes, pitches, each body's
    centroid and rotational inertia (moved to its centre of mass), the armature, gravity
    ``g0`` in the base frame; ``extra`` appends ``(joint, pin.Inertia, placement)``."""
    import pinocchio as pin

    model = pin.Model()
    for i in range(robot.n):
        axis = np.array(robot.joint_axis[i])
        kind = robot.joint_kinds[i]
        if kind in ("revolute", "continuous"):
            jm = pin.JointModelRevoluteUnaligned(axis)
        elif kind == "prismatic":
            jm = pin.JointModelPrismaticUnaligned(axis)
        else:
            jm = pin.JointModelHelicalUnaligned(axis, float(robot.joint_pitch[i]))
        jid = model.addJoint(
            int(robot.joint_parent[i]) + 1, jm, se3_from_dq(robot.joint_neutral[i]), f"j{i}"
        )
        m, *h = robot.body_centroid[i]
        c = np.array(h) / m if m > 0 else np.zeros(3)
        about_com = inertia_matrix(robot.body_inertia[i]) - m * (c @ c * np.eye(3) - np.outer(c, c))
        model.appendBodyToJoint(jid, pin.Inertia(m, c, about_com), pin.SE3.Identity())
    for joint, inertia, placement in extra or []:
        model.appendBodyToJoint(joint, inertia, placement)
    model.armature = np.array(robot.joint_armature)
    model.gravity = pin.Motion(np.concatenate([g0, np.zeros(3)]))
    return model


def _pin_rows(f: Any, *arrays: np.ndarray) -> np.ndarray:
    """``f(*row)`` for every row of the batch of ``arrays`` (..., n), stacked (..., ...)."""
    shape = arrays[0].shape[:-1]
    flat = [a.reshape(-1, a.shape[-1]) for a in arrays]
    out = np.stack([np.array(f(*row)) for row in zip(*flat, strict=True)])
    return out.reshape(shape + out.shape[1:])


def _symmetric(m: np.ndarray) -> np.ndarray:
    return np.triu(m) + np.triu(m, 1).T


# -- random trees of every joint kind ------------------------------------------------------


@pytest.mark.usefixtures("pin")
@pytest.mark.parametrize("seed", range(6))
def test_random_trees_agree_with_pinocchio(seed: int) -> None:
    import pinocchio as pin

    _, robot = _tree(seed)
    rng = np.random.default_rng(100 + seed)
    robot = dataclasses.replace(robot, joint_armature=rng.uniform(0, 0.5, robot.n))
    gravity = rng.normal(size=3) * 5
    base = random_unit_quaternion(rng)
    g0 = base_gravity(gravity, base)
    pm = pinocchio_dynamics_model(robot, g0)
    pd = pm.createData()
    pose = {"gravity": gravity, "base_orientation": base}
    for shape in SHAPES:
        q = random_q(rng, robot, shape)
        qd = rng.normal(size=q.shape)
        qdd = rng.normal(size=q.shape)
        tau = dyn.inverse_dynamics(robot, q, qd, qdd, **pose)
        assert_close(tau, _pin_rows(lambda *x: pin.rnea(pm, pd, *x), q, qd, qdd), PIN_RTOL)
        nle = dyn.nonlinear_effects(robot, q, qd, **pose)
        theirs = _pin_rows(lambda *x: pin.nonLinearEffects(pm, pd, *x), q, qd)
        assert_close(nle, theirs, PIN_RTOL)
        mass = dyn.mass_matrix(robot, q)
        assert_close(mass, _pin_rows(lambda x: _symmetric(pin.crba(pm, pd, x)), q), PIN_RTOL)
        assert np.array_equal(mass, np.swapaxes(mass, -1, -2))


def _long_chain(rng: np.random.Generator, n: int) -> dqg.Model:
    """A serial chain of ``n`` joints of every moving kind, random placements and axes."""
    b = dqg.Builder("chain")
    kinds = KINDS[:-1]
    b.add_link("l0", mass=1.0, com=(0.0, 0.0, 0.1), inertia=_random_inertia(rng, 1.0))
    for k in range(1, n + 1):
        mass = float(rng.uniform(0.1, 2.0))
        com = tuple(rng.normal(size=3) * 0.05)
        b.add_link(f"l{k}", mass=mass, com=com, inertia=_random_inertia(rng, mass))
        axis = rng.normal(size=3)
        b.add_joint(
            f"j{k}",
            f"l{k - 1}",
            f"l{k}",
            kinds[int(rng.integers(0, len(kinds)))],
            xyz=tuple(rng.normal(size=3) * 0.05),
            rpy=tuple(rng.uniform(-1, 1, 3)),
            axis=tuple(axis / np.linalg.norm(axis)),
            pitch=0.01,
        )
    return b.build()


@pytest.mark.usefixtures("pin")
@pytest.mark.parametrize("which", ["chain200", "tree0", "tree1"])
def test_long_chains_and_trees_agree_with_pinocchio_and_the_reference(which: str) -> None:
    """Past DQG_DYN_CRBA_BASE_JOINTS joints the core computes M in the base frame; it
    equals Pinocchio's crba and the NumPy reference (each column moved frame by frame),
    on a chain and on branched trees (runs of parent i - 1 broken by branches)."""
    import pinocchio as pin

    from dqgravity.reference import dynamics as ref

    rng = np.random.default_rng(zlib.crc32(which.encode()))
    robot = _long_chain(rng, 200) if which == "chain200" else _tree(int(which[-1]), 70)[1]
    assert robot.n > 40
    assert any(p != i - 1 for i, p in enumerate(robot.joint_parent)) == (which != "chain200")
    robot = dataclasses.replace(robot, joint_armature=rng.uniform(0, 0.5, robot.n))
    pm = pinocchio_dynamics_model(robot, np.zeros(3))
    pd = pm.createData()
    q = random_q(rng, robot, (3,))
    mass = dyn.mass_matrix(robot, q)
    assert_close(mass, _pin_rows(lambda x: _symmetric(pin.crba(pm, pd, x)), q), PIN_RTOL)
    assert_close(mass, ref.mass_matrix(robot, q), 1e-12)
    assert np.array_equal(mass, np.swapaxes(mass, -1, -2))
    assert np.array_equal(dyn.mass_matrix(robot, q[1]), mass[1])


def test_long_chains_refuse_nan_and_overflow() -> None:
    """The base-frame path tests a bound on the S's and F's instead of the n^2 entries: a
    NaN position is refused, and bodies heavy enough to overflow never give an infinity."""
    rng = np.random.default_rng(7)
    robot = _long_chain(rng, 40)
    rows, links = dyn.make_dynamics_plan(robot)
    q = random_q(rng, robot, ())
    plan = _core.DynamicsPlan(rows, links, None)
    assert np.isfinite(_core.crba(plan, q, 1)).all()
    assert _core.crba(plan, np.where(np.arange(robot.n) == 30, np.nan, q), 1) is None
    refused = 0
    for scale in (1e300, 1e304, 1e305, 1e306, 1e307):
        heavy = rows.copy()
        heavy[:-1, dyn.DYNAMICS_LAYOUT["body"]] *= scale
        heavy[:-1, dyn.DYNAMICS_LAYOUT["inertia"]] *= scale
        got = _core.crba(_core.DynamicsPlan(heavy, links, None), q, 1)
        refused += got is None
        assert got is None or np.isfinite(got).all(), scale
    assert refused > 0


@pytest.mark.parametrize("seed", range(4))
def test_at_rest_the_efforts_are_the_gravity_torques(seed: int) -> None:
    _, robot = _tree(seed)
    rng = np.random.default_rng(seed)
    zeros = np.zeros(robot.n)
    link = robot.link_names[int(rng.integers(1, len(robot.link_names)))]
    pose = {
        "gravity": rng.normal(size=3) * 5,
        "base_orientation": random_unit_quaternion(rng),
        "payload": {link: dqg.Centroid(1.5, (0.1, -0.2, 0.05))},
    }
    for shape in SHAPES:
        q = random_q(rng, robot, shape)
        assert_close(dyn.inverse_dynamics(robot, q, zeros, zeros), robot.gravity_torques(q))
        assert_close(
            dyn.inverse_dynamics(robot, q, zeros, zeros, **pose),
            robot.gravity_torques(q, **pose),
        )


@pytest.mark.usefixtures("pin")
@pytest.mark.parametrize("seed", range(3))
def test_rigid_body_payload_agrees_with_pinocchio(seed: int) -> None:
    import pinocchio as pin

    _, robot = _tree(seed)
    rng = np.random.default_rng(200 + seed)
    moving = [k for k in range(len(robot.link_names)) if robot.link_joint[k] >= 0]
    k = moving[int(rng.integers(0, len(moving)))]
    body = dqg.RigidBody(2.0, rng.normal(size=3) * 0.1, _random_inertia(rng, 2.0))
    payload = {robot.link_names[k]: [body, dqg.Centroid(0.5, (0.0, 0.1, 0.0))]}
    extra = [
        (
            int(robot.link_joint[k]) + 1,
            pin.Inertia(c.mass, np.array(c.com), inertia_matrix(six)),
            se3_from_dq(robot.link_placement[k]),
        )
        for c, six in ((body, body.inertia), (payload[robot.link_names[k]][1], np.zeros(6)))
    ]
    pm = pinocchio_dynamics_model(robot, np.array(DEFAULT_GRAVITY), extra)
    pd = pm.createData()
    q = random_q(rng, robot, (3,))
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    tau = dyn.inverse_dynamics(robot, q, qd, qdd, payload=payload)
    assert_close(tau, _pin_rows(lambda *x: pin.rnea(pm, pd, *x), q, qd, qdd), PIN_RTOL)
    mass = dyn.mass_matrix(robot, q, payload=payload)
    assert_close(mass, _pin_rows(lambda x: _symmetric(pin.crba(pm, pd, x)), q), PIN_RTOL)


def test_armature_adds_to_the_efforts_and_the_diagonal() -> None:
    _, robot = _tree(7)
    rng = np.random.default_rng(7)
    armature = rng.uniform(0.1, 1.0, robot.n)
    geared = dataclasses.replace(robot, joint_armature=armature)
    q = random_q(rng, robot, (4,))
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    assert_close(
        dyn.inverse_dynamics(geared, q, qd, qdd),
        dyn.inverse_dynamics(robot, q, qd, qdd) + armature * qdd,
    )
    assert_close(dyn.mass_matrix(geared, q), dyn.mass_matrix(robot, q) + np.diag(armature))


@pytest.mark.parametrize("seed", range(4))
def test_the_mass_matrix_maps_accelerations_to_efforts(seed: int) -> None:
    """``tau(q, qd, qdd) = M(q) qdd + tau(q, qd, 0)``: the two algorithms agree."""
    _, robot = _tree(seed)
    rng = np.random.default_rng(seed)
    q = random_q(rng, robot, (5,))
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    expected = np.einsum("...ij,...j->...i", dyn.mass_matrix(robot, q), qdd)
    expected += dyn.nonlinear_effects(robot, q, qd)
    assert_close(dyn.inverse_dynamics(robot, q, qd, qdd), expected)


# -- the regressor -----------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_regressor_is_linear_in_every_links_parameters(seed: int) -> None:
    """The regressor of one model times another's parameters (same tree, other masses,
    centres and inertias) is the other's efforts; times its own, its own."""
    spec, robot = _tree(seed)
    rng = np.random.default_rng(300 + seed)
    other = _build(
        TreeSpec(
            {
                k: (m + float(rng.uniform(0.1, 1)), c + rng.normal(size=3) * 0.1)
                for k, (m, c) in spec.links.items()
            },
            spec.joints,
        ),
        rng,
    )
    pose = {"gravity": rng.normal(size=3) * 5, "base_orientation": random_unit_quaternion(rng)}
    for shape in SHAPES:
        q = random_q(rng, robot, shape)
        qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
        y = dyn.dynamics_regressor(robot, q, qd, qdd, **pose)
        assert y.shape == q.shape[:-1] + (robot.n, 10 * len(robot.link_names))
        mine = dyn.inverse_dynamics(robot, q, qd, qdd, **pose)
        assert_close(y @ robot.inertial_parameters(), mine)
        theirs = dyn.inverse_dynamics(other, q, qd, qdd, **pose)
        assert_close(y @ other.inertial_parameters(), theirs)


def test_regressor_at_rest_holds_the_gravity_regressor() -> None:
    _, robot = _tree(11)
    rng = np.random.default_rng(11)
    q = random_q(rng, robot, (3,))
    zeros = np.zeros(robot.n)
    y = dyn.dynamics_regressor(robot, q, zeros, zeros)
    links = len(robot.link_names)
    centroid_columns = y.reshape(3, robot.n, links, 10)[..., :4].reshape(3, robot.n, 4 * links)
    assert_close(centroid_columns, robot.gravity_regressor(q))
    assert np.all(y.reshape(3, robot.n, links, 10)[..., 4:] == 0.0)  # no inertia at rest


# -- example-robot-data ----------------------------------------------------------------------


def _fixed_base_pinocchio(relpath: str) -> tuple[Any, dqg.Model]:
    import pinocchio as pin

    assert ROBOTS is not None
    path = ROBOTS / relpath
    try:
        pm = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        pytest.skip(f"Pinocchio cannot load it: {exc}")
    for j in range(1, pm.njoints):
        if pm.joints[j].nv != 1:
            pytest.skip(
                f"joint {pm.names[j]!r} is {pm.joints[j].shortname()}: a floating root, whose "
                "base dqgravity fixes at its child (gravity through base_orientation)"
            )
    return pm, dqg.load(path)


def _to_pinocchio(pm: Any, robot: dqg.Model, q: np.ndarray, position: bool) -> np.ndarray:
    """Our (..., n) in Pinocchio's order, continuous joints as (cos, sin) for positions."""
    parts = []
    for j in range(1, pm.njoints):
        x = q[..., robot.joint_index(pm.names[j])]
        if position and pm.joints[j].nq == 2:
            parts += [np.cos(x), np.sin(x)]
        else:
            parts.append(x)
    return np.stack(parts, axis=-1)


HEAVY = (
    "ur_description/urdf/ur5_robot.urdf",
    "panda_description/urdf/panda.urdf",
    "talos_data/robots/talos_full_v2.urdf",
)


@pytest.mark.usefixtures("pin")
@pytest.mark.filterwarnings("ignore::dqgravity.JointLimitWarning")
@pytest.mark.parametrize("relpath", URDFS)
def test_example_robot_data_agrees_with_pinocchio(relpath: str) -> None:
    import pinocchio as pin

    pm, robot = _fixed_base_pinocchio(relpath)
    if robot.n == 0:  # nothing moves: empty efforts and matrices
        assert dyn.mass_matrix(robot, np.zeros((2, 0))).shape == (2, 0, 0)
        return
    pd = pm.createData()
    order = np.array([robot.joint_index(pm.names[j]) for j in range(1, pm.njoints)], dtype=int)
    rng = np.random.default_rng(zlib.crc32(relpath.encode()))
    for shape in SHAPES if relpath in HEAVY else ((2,),):
        q = random_q(rng, robot, shape, bound=2.5, slide_bound=None)
        qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
        tau = dyn.inverse_dynamics(robot, q, qd, qdd)
        mass = dyn.mass_matrix(robot, q)
        qp = _to_pinocchio(pm, robot, q, True)
        vp, ap = _to_pinocchio(pm, robot, qd, False), _to_pinocchio(pm, robot, qdd, False)
        theirs = _pin_rows(lambda *x: pin.rnea(pm, pd, *x), qp, vp, ap)
        assert_close(tau[..., order], theirs, PIN_RTOL, what=f"{relpath} rnea")
        theirs = _pin_rows(lambda x: _symmetric(pin.crba(pm, pd, x)), qp)
        assert_close(mass[..., order[:, None], order], theirs, PIN_RTOL, what=f"{relpath} crba")
        y = dyn.dynamics_regressor(robot, q, qd, qdd)
        assert_close(y @ robot.inertial_parameters(), tau, what=f"{relpath} regressor")


# -- the core's boundary ------------------------------------------------------------------------


def test_layouts_are_the_ones_the_core_reads() -> None:
    assert _core.DYNAMICS_COLUMNS == dyn.DYNAMICS_COLUMNS
    assert _core.DYNAMICS_LAYOUT == {k: (c.start, c.stop) for k, c in dyn.DYNAMICS_LAYOUT.items()}
    assert _core.LINK_COLUMNS == dyn.LINK_COLUMNS
    assert _core.LINK_LAYOUT == {k: (c.start, c.stop) for k, c in dyn.LINK_LAYOUT.items()}


def test_threads_give_the_rows_of_one_thread(ur5: dqg.Model) -> None:
    rng = np.random.default_rng(5)
    rows = _core.DYNAMICS_PARALLEL_MIN_WORK // ur5.n + 7
    q = random_q(rng, ur5, (rows,))
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    plan = dyn.dynamics_plan(ur5)
    g0 = np.array(DEFAULT_GRAVITY)
    for kind, width in ((0, ()), (1, (ur5.n,)), (2, (10 * len(ur5.link_names),))):
        one, two = np.empty((rows, ur5.n, *width)), np.empty((rows, ur5.n, *width))
        assert _core.dynamics(kind, plan, g0, q, qd, qdd, one, 1) == 0
        assert _core.dynamics(kind, plan, g0, q, qd, qdd, two, 2) == 0
        assert np.array_equal(one, two)
        if kind == 0:
            single = [dyn.inverse_dynamics(ur5, q[j], qd[j], qdd[j]) for j in (0, rows - 1)]
            assert np.array_equal(one[[0, -1]], np.stack(single))


def test_hot_path_equals_the_careful_path(ur5: dqg.Model) -> None:
    rng = np.random.default_rng(6)
    q = random_q(rng, ur5, (4,), bound=1.0)
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    dyn.dynamics_plan(ur5)
    # the hot paths are the front door's; the functions of fast.dynamics the careful ones
    fast = ur5.inverse_dynamics(q, qd, qdd)
    careful = dyn.inverse_dynamics(ur5, q.tolist(), qd.tolist(), qdd.tolist())
    assert np.array_equal(fast, careful)
    assert np.array_equal(ur5.mass_matrix(q), dyn.mass_matrix(ur5, q.tolist()))
    assert np.array_equal(ur5.nonlinear_effects(q, qd), dyn.nonlinear_effects(ur5, q, qd))
    # qd broadcast against a batch of q
    spread = np.broadcast_to(qd[0], q.shape).copy()
    assert np.array_equal(
        dyn.inverse_dynamics(ur5, q, qd[0], qdd), dyn.inverse_dynamics(ur5, q, spread, qdd)
    )


def test_limits_warn_and_compute(ur5_urdf: dqg.Model) -> None:
    q = np.full(ur5_urdf.n, 10.0)
    zeros = np.zeros(ur5_urdf.n)
    with pytest.warns(dqg.JointLimitWarning):
        tau = dyn.inverse_dynamics(ur5_urdf, q, zeros, zeros)
    assert_close(tau, ur5_urdf.gravity_torques(np.full(ur5_urdf.n, 10.0 - 4 * np.pi)))
    with pytest.warns(dqg.JointLimitWarning):
        dyn.mass_matrix(ur5_urdf, q)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((np.zeros(6), np.zeros(5), np.zeros(6)), "qd has shape"),
        ((np.zeros(6), np.zeros(6), np.zeros((2, 5))), "qdd has shape"),
        ((np.zeros(5), np.zeros(6), np.zeros(6)), "q has shape"),
        ((np.zeros(6), [0, 0, np.nan, 0, 0, 0], np.zeros(6)), r"qd\[2\] is nan"),
        ((np.zeros(6), np.zeros(6), np.full(6, np.inf)), r"qdd\[0\] is inf"),
        ((np.full(6, np.nan), np.zeros(6), np.zeros(6)), r"q\[0\] is nan"),
        ((np.zeros((2, 6)), np.zeros((3, 6)), np.zeros(6)), "do not broadcast"),
        ((np.zeros(6), np.zeros(6) + 1j, np.zeros(6)), "qd is complex"),
        ((np.zeros(6), "abc", np.zeros(6)), "qd must be numbers"),
    ],
)
def test_bad_arguments_are_named(ur5: dqg.Model, args: tuple[Any, ...], message: str) -> None:
    for call in (dyn.inverse_dynamics, dyn.dynamics_regressor):
        with pytest.raises(InputError, match=message):
            call(ur5, *args)


def test_huge_batches_are_refused_before_memory_is_spent(ur5: dqg.Model) -> None:
    huge = np.broadcast_to(np.zeros(6), (2**40, 6))
    zeros = np.zeros(6)
    with pytest.raises(InputError, match="configurations"):
        dyn.inverse_dynamics(ur5, huge, zeros, zeros)
    with pytest.raises(InputError, match="configurations"):
        dyn.inverse_dynamics(ur5, zeros, huge, zeros)
    with pytest.raises(InputError, match="configurations"):
        dyn.mass_matrix(ur5, huge)
    # the regressor's (n, 10 L) a configuration: 2**24 configurations are too many
    with pytest.raises(InputError, match="configurations"):
        dyn.dynamics_regressor(ur5, np.broadcast_to(zeros, (2**26, 6)), zeros, zeros)


def test_pose_arguments_are_checked(ur5: dqg.Model) -> None:
    zeros = np.zeros(6)
    with pytest.raises(InputError, match="gravity"):
        dyn.inverse_dynamics(ur5, zeros, zeros, zeros, gravity=(0, 0))
    with pytest.raises(InputError, match="base_orientation"):
        dyn.nonlinear_effects(ur5, zeros, zeros, base_orientation=(2, 0, 0, 0))
    with pytest.raises(InputError, match="link"):
        dyn.mass_matrix(ur5, zeros, payload={"nowhere": dqg.Centroid(1.0, (0, 0, 0))})


def test_core_refuses_what_it_cannot_read(ur5: dqg.Model) -> None:
    plan_rows, links = dyn.make_dynamics_plan(ur5)
    bad = plan_rows.copy()
    bad[2, dyn.DYNAMICS_LAYOUT["parent"]] = 5.0  # a parent after its child
    with pytest.raises(ValueError, match="plan row 2"):
        _core.DynamicsPlan(bad, links, None)
    bad_links = links.copy()
    bad_links[1, dyn.LINK_LAYOUT["joint"]] = 99.0
    with pytest.raises(ValueError, match="links row 1"):
        _core.DynamicsPlan(plan_rows, bad_links, None)
    with pytest.raises(ValueError, match="shape"):
        _core.DynamicsPlan(np.ascontiguousarray(plan_rows[:, :24]), links, None)
    with pytest.raises(TypeError):
        _core.DynamicsPlan(plan_rows.astype(np.float32), links, None)
    plan = dyn.dynamics_plan(ur5)
    q = np.zeros((2, 6))
    g0 = np.zeros(3)
    with pytest.raises(ValueError, match="out overlaps q"):
        _core.dynamics(0, plan, g0, q, q.copy(), q.copy(), q, 1)
    with pytest.raises(ValueError, match="out has the wrong shape"):
        _core.dynamics(1, plan, g0, q, q, q, np.empty((2, 6)), 1)
    with pytest.raises(TypeError, match="qd"):
        _core.dynamics(0, plan, g0, q, q.astype(np.float32), q, np.empty((2, 6)), 1)
    with pytest.raises(ValueError, match="read-only"):
        out = np.empty((2, 6))
        out.setflags(write=False)
        _core.dynamics(0, plan, g0, q, q, q, out, 1)
    with pytest.raises(ValueError, match="threads"):
        _core.rnea(plan, q, q, q, 0)
    with pytest.raises(TypeError, match="DynamicsPlan"):
        _core.rnea(plan_rows, q, q, q, 1)
    # the hot paths hand back what they do not take
    assert _core.rnea(plan, q.tolist(), q, q, 1) is None
    assert _core.rnea(plan, q, q[0], q, 1) is None
    assert _core.rnea(plan, np.zeros((2, 12))[:, ::2], q, q, 1) is None
    assert _core.rnea(plan, q, q, np.full((2, 6), np.nan), 1) is None
    assert _core.crba(plan, q.astype(np.float32), 1) is None


def test_a_model_without_joints() -> None:
    b = dqg.Builder("still")
    b.add_link("base", mass=1.0)
    robot = b.build()
    empty = np.zeros((3, 0))
    assert dyn.inverse_dynamics(robot, empty, empty, empty).shape == (3, 0)
    assert dyn.mass_matrix(robot, empty).shape == (3, 0, 0)
    assert dyn.dynamics_regressor(robot, empty, empty, empty).shape == (3, 0, 10)
