"""The dynamics on JAX and PyTorch arrays (:mod:`dqgravity.arrays.dynamics`) against
Pinocchio's ``rnea``, ``crba`` and ``nonLinearEffects`` (1e-9 relative in float64), the
gravity torques at rest, the algebraic identities of the regressor and the mass matrix,
``jit`` and ``vmap``, and derivatives by central differences.

Robots: the UR5, Panda and Talos of example-robot-data (Pinocchio's fixed-base model read
from the same URDF), and random trees and a deep chain with every joint kind, physical
random inertias and armature (Pinocchio's model built from the same arrays, each body's
ten parameters given to ``pin.Inertia.FromDynamicParameters``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.algebra.inertia import inertia_matrix
from dqgravity.arrays import api

from ..conftest import (
    UR5_URDF,
    assert_close,
    central_differences,
    example_robot,
    pinocchio_model,
    random_unit_quaternion,
    se3_from_dq,
)
from ._backends import PANDA_URDF, TALOS_URDF, backend, chain_robot, random_q, tree_robots

#: The dynamics against Pinocchio, float64.
RTOL = 1e-9
LIBRARIES = ("jax", "torch")


def _physical_inertias(rng: np.random.Generator, model: dqg.Model) -> np.ndarray:
    """Random rotational inertias (L, 6) about each link's com: ``R diag(d) R^T`` with
    principal moments that obey the triangle inequality, zero for massless links."""
    out = np.zeros((len(model.link_names), 6))
    for k, (mass, *_) in enumerate(model.link_centroid):
        if mass == 0.0:
            continue
        d = rng.uniform(0.5, 1.0, 3) * 0.01 * mass
        r = np.asarray(dqg.qto_matrix(random_unit_quaternion(rng)))
        full = r @ np.diag(d) @ r.T
        out[k] = full[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
    return out


def rigid(model: dqg.Model, seed: int = 0, armature: bool = True) -> dqg.Model:
    """``model`` with physical random inertias on its links and random joint armature
    (none without ``armature``)."""
    rng = np.random.default_rng(seed)
    inertias = _physical_inertias(rng, model)
    motors = rng.uniform(0.0, 0.2, model.n) if armature else np.zeros(model.n)
    return dataclasses.replace(model, link_inertia=inertias, joint_armature=motors)


def _parameters(centroid: np.ndarray, six: np.ndarray) -> np.ndarray:
    """``(m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)``: Pinocchio's dynamic parameters."""
    return np.concatenate([centroid, six[[0, 1, 3, 2, 4, 5]]])


def pinocchio_rigid(
    robot: dqg.Model, payload: dict[str, Any] | None = None, gravity: np.ndarray | None = None
) -> Any:
    """Pinocchio's model of ``robot`` built from its arrays (joints as
    :func:`tests.conftest.pinocchio_model`) with the bodies' real inertias, the armature,
    gravity ``gravity`` in the base frame, and each payload entry (Centroid or RigidBody)
    appended to its link's joint at the link's placement."""
    import pinocchio as pin

    model = pinocchio_model(robot, gravity=gravity)
    for i in range(robot.n):
        params = _parameters(robot.body_centroid[i], robot.body_inertia[i])
        massless = params[0] == 0.0  # Pinocchio divides by the mass
        assert not (massless and np.any(params))
        model.inertias[i + 1] = (
            pin.Inertia.Zero() if massless else pin.Inertia.FromDynamicParameters(params)
        )
    model.armature[:] = robot.joint_armature
    for link, body in (payload or {}).items():
        index = robot.link_index(link)
        six = body.as_inertia() if isinstance(body, dqg.RigidBody) else np.zeros(6)
        full = inertia_matrix(six)
        inertia = pin.Inertia(body.mass, np.array(body.com), full)
        placement = se3_from_dq(robot.link_placement[index])
        model.appendBodyToJoint(int(robot.link_joint[index]) + 1, inertia, placement)
    return model


def pinocchio_dynamics(pm: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> dict[str, Any]:
    """``rnea``, ``nonLinearEffects`` and ``crba`` (symmetrised) per configuration, for
    a Pinocchio model whose joints are ours in order (one q entry each)."""
    import pinocchio as pin

    data = pm.createData()
    out: dict[str, list[np.ndarray]] = {"tau": [], "nle": [], "mass": []}
    for a, b, c in zip(q, qd, qdd, strict=True):
        out["tau"].append(pin.rnea(pm, data, a, b, c).copy())
        out["nle"].append(pin.nonLinearEffects(pm, data, a, b).copy())
        m = pin.crba(pm, data, a).copy()
        out["mass"].append(np.triu(m) + np.triu(m, 1).T)
    return {k: np.array(v) for k, v in out.items()}


def pinocchio_urdf(
    robot: dqg.Model, path: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> dict[str, Any]:
    """:func:`pinocchio_dynamics` of Pinocchio's own fixed-base model of the URDF at
    ``path``, joints matched by name (a continuous joint's q as ``(cos, sin)``), results
    in ``robot.joint_names`` order."""
    import pinocchio as pin

    pm = pin.buildModelFromUrdf(str(path))
    data = pm.createData()
    order = [robot.joint_index(pm.names[j]) for j in range(1, pm.njoints)]
    assert sorted(order) == list(range(robot.n))
    out: dict[str, list[np.ndarray]] = {"tau": [], "nle": [], "mass": []}
    inverse = np.argsort(order)
    for a, b, c in zip(q, qd, qdd, strict=True):
        qp = pin.neutral(pm)
        for j in range(1, pm.njoints):
            jm, i = pm.joints[j], order[j - 1]
            if jm.nq == 2:
                qp[jm.idx_q : jm.idx_q + 2] = (math.cos(a[i]), math.sin(a[i]))
            else:
                qp[jm.idx_q] = a[i]
        out["tau"].append(pin.rnea(pm, data, qp, b[order], c[order])[inverse])
        out["nle"].append(pin.nonLinearEffects(pm, data, qp, b[order])[inverse])
        m = pin.crba(pm, data, qp)
        m = np.triu(m) + np.triu(m, 1).T
        out["mass"].append(m[np.ix_(inverse, inverse)])
    return {k: np.array(v) for k, v in out.items()}


def _motion(rng: np.random.Generator, model: dqg.Model, shape: tuple[int, ...]) -> tuple:
    q = random_q(rng, model, shape)
    qd = rng.normal(size=q.shape) * 1.5
    qdd = rng.normal(size=q.shape) * 3.0
    return q, qd, qdd


def _ours(model: dqg.Model, lib: str, q: Any, qd: Any, qdd: Any, **pose: Any) -> dict[str, Any]:
    to, back = backend(lib)
    args = [to(x) for x in (q, qd, qdd)]
    tau = api.inverse_dynamics(model, *args, **pose)
    pose.pop("payload", None)
    y = api.dynamics_regressor(model, *args, **pose)
    return {
        "tau": back(tau),
        "regressor": back(y),
        "type": type(tau).__module__.partition(".")[0],
    }


# -- example-robot-data -------------------------------------------------------------------


@pytest.mark.parametrize("lib", LIBRARIES)
@pytest.mark.parametrize("relpath", [UR5_URDF, PANDA_URDF, TALOS_URDF], ids=lambda p: p[:5])
def test_urdf_robots_equal_pinocchio(pin: Any, lib: str, relpath: str) -> None:
    path = example_robot(relpath)
    robot = dqg.load(path)
    to, back = backend(lib)
    q, qd, qdd = _motion(np.random.default_rng(0), robot, (3,))
    expected = pinocchio_urdf(robot, path, q, qd, qdd)
    args = [to(x) for x in (q, qd, qdd)]
    tau = api.inverse_dynamics(robot, *args)
    assert type(tau).__module__.partition(".")[0].startswith(lib)
    assert_close(back(tau), expected["tau"], RTOL, what=f"{relpath} rnea")
    nle = back(api.nonlinear_effects(robot, args[0], args[1]))
    assert_close(nle, expected["nle"], RTOL, what=f"{relpath} nle")
    assert_close(back(api.mass_matrix(robot, args[0])), expected["mass"], RTOL, what="crba")
    y = back(api.dynamics_regressor(robot, *args))
    assert_close(y @ robot.inertial_parameters(), expected["tau"], RTOL, what="Y @ params")


# -- random trees with every joint kind ----------------------------------------------------


def _trees() -> list[dqg.Model]:
    return [rigid(t, seed=k) for k, t in enumerate(tree_robots((0, 1, 2, 3)))]


@pytest.mark.parametrize("lib", LIBRARIES)
@pytest.mark.parametrize("robot", _trees(), ids=lambda r: r.name)
def test_random_trees_with_a_pose_and_a_payload_equal_pinocchio(
    pin: Any, lib: str, robot: dqg.Model
) -> None:
    rng = np.random.default_rng(len(robot.name) + robot.n)
    q, qd, qdd = _motion(rng, robot, (2, 2))
    gravity, base = rng.normal(size=3) * 4.0, random_unit_quaternion(rng)
    moving = [name for name, j in zip(robot.link_names, robot.link_joint, strict=True) if j >= 0]
    payload = {
        moving[0]: dqg.RigidBody(1.3, (0.05, -0.02, 0.1), (0.02, 0.001, 0.0, 0.03, 0.0, 0.025)),
        moving[-1]: dqg.Centroid(0.7, (0.0, 0.1, -0.05)),
    }
    in_base = np.asarray(dqg.qto_matrix(base)).T @ gravity
    pm = pinocchio_rigid(robot, payload, gravity=in_base)
    flat = [x.reshape(-1, robot.n) for x in (q, qd, qdd)]
    expected = {
        k: v.reshape(*q.shape[:-1], *v.shape[1:]) for k, v in pinocchio_dynamics(pm, *flat).items()
    }
    to, back = backend(lib)
    pose = {"gravity": gravity, "base_orientation": base, "payload": payload}
    args = [to(x) for x in (q, qd, qdd)]
    tau = back(api.inverse_dynamics(robot, *args, **pose))
    assert_close(tau, expected["tau"], RTOL, what=f"{robot.name} rnea")
    nle = back(api.nonlinear_effects(robot, args[0], args[1], **pose))
    assert_close(nle, expected["nle"], RTOL, what=f"{robot.name} nle")
    mass = back(api.mass_matrix(robot, args[0], payload=payload))
    assert_close(mass, expected["mass"], RTOL, what=f"{robot.name} crba")


@pytest.mark.parametrize("robot", _trees()[:2], ids=lambda r: r.name)
def test_the_regressor_times_any_parameters_is_the_dynamics_of_those_parameters(
    pin: Any, robot: dqg.Model
) -> None:
    """``Y(q, qd, qdd)`` depends on the kinematics only: times the parameters of another
    set of inertias it gives Pinocchio's efforts for those inertias."""
    to, back = backend("jax")
    rng = np.random.default_rng(7)
    q, qd, qdd = _motion(rng, robot, (3,))
    gravity = rng.normal(size=3) * 4.0
    other = rigid(robot, seed=99, armature=False)
    expected = pinocchio_dynamics(pinocchio_rigid(other, gravity=gravity), q, qd, qdd)["tau"]
    y = back(api.dynamics_regressor(robot, *(to(x) for x in (q, qd, qdd)), gravity=to(gravity)))
    assert y.shape == (3, robot.n, 10 * len(robot.link_names))
    assert_close(y @ other.inertial_parameters(), expected, RTOL, what="Y @ other parameters")
    # at rest its mass and first-moment columns are the gravity regressor's
    zero = np.zeros_like(q)
    at_rest = back(api.dynamics_regressor(robot, to(q), to(zero), to(zero), gravity=gravity))
    first = at_rest.reshape(3, robot.n, -1, 10)[..., :4].reshape(3, robot.n, -1)
    assert_close(first, robot.gravity_regressor(q, gravity=gravity), 1e-12, what="m, h columns")
    assert not np.any(at_rest.reshape(3, robot.n, -1, 10)[..., 4:])


@pytest.mark.parametrize("lib", LIBRARIES)
def test_a_deep_chain_takes_the_scan_and_equals_pinocchio(pin: Any, lib: str) -> None:
    robot = rigid(chain_robot(api.SCAN_DEPTH + 2, "deep"), seed=3)
    assert robot.levels.depth >= api.SCAN_DEPTH
    q, qd, qdd = _motion(np.random.default_rng(4), robot, (2,))
    expected = pinocchio_dynamics(pinocchio_rigid(robot), q, qd, qdd)
    to, back = backend(lib)
    args = [to(x) for x in (q, qd, qdd)]
    assert_close(back(api.inverse_dynamics(robot, *args)), expected["tau"], RTOL, what="rnea")
    assert_close(back(api.mass_matrix(robot, args[0])), expected["mass"], RTOL, what="crba")
    y = back(api.dynamics_regressor(robot, *args))
    assert_close(
        y @ robot.inertial_parameters(),
        expected["tau"] - qdd * robot.joint_armature,
        RTOL,
        what="Y @ params",
    )


# -- identities --------------------------------------------------------------------------


@pytest.mark.parametrize("lib", LIBRARIES)
def test_at_rest_the_efforts_are_the_gravity_torques(lib: str) -> None:
    to, back = backend(lib)
    for robot in (dqg.load("ur5"), *_trees()):
        rng = np.random.default_rng(robot.n)
        q = random_q(rng, robot, (4,))
        zero = np.zeros_like(q)
        g, b = rng.normal(size=3) * 4, random_unit_quaternion(rng)
        expected = robot.gravity_torques(q, gravity=g, base_orientation=b)
        pose = {"gravity": to(g), "base_orientation": to(b)}
        tau = back(api.inverse_dynamics(robot, to(q), to(zero), to(zero), **pose))
        assert_close(tau, expected, 1e-12, what=f"{robot.name} at rest")
        nle = back(api.nonlinear_effects(robot, to(q), to(zero), **pose))
        assert_close(nle, expected, 1e-12, what=f"{robot.name} nle at rest")


def test_mass_matrix_identities() -> None:
    """``M`` symmetric positive definite, ``M qdd = ID(q, qd, qdd) - ID(q, qd, 0)``, and the
    armature on its diagonal."""
    to, back = backend("jax")
    for robot in _trees():
        q, qd, qdd = _motion(np.random.default_rng(5), robot, (3,))
        mass = back(api.mass_matrix(robot, to(q)))
        assert_close(mass, np.swapaxes(mass, -1, -2), 1e-14, what="symmetric")
        assert np.all(np.linalg.eigvalsh(mass) > 0), robot.name
        tau = back(api.inverse_dynamics(robot, to(q), to(qd), to(qdd)))
        nle = back(api.nonlinear_effects(robot, to(q), to(qd)))
        assert_close(np.einsum("...ij,...j->...i", mass, qdd), tau - nle, 1e-12, what="M qdd")
        bare = dataclasses.replace(robot, joint_armature=np.zeros(robot.n))
        assert_close(
            mass - back(api.mass_matrix(bare, to(q))),
            np.diag(robot.joint_armature) + np.zeros_like(mass),
            1e-12,
            what="armature",
        )


def test_broadcast_shapes_and_float32() -> None:
    to, back = backend("torch")
    robot = rigid(dqg.load("ur5"))
    rng = np.random.default_rng(6)
    q, qd, qdd = _motion(rng, robot, (2, 3))
    full = back(api.inverse_dynamics(robot, to(q), to(qd), to(qdd)))
    # qd and qdd of one configuration broadcast against a batch of q
    one = back(api.inverse_dynamics(robot, to(q), to(qd[0, 0]), to(qdd[0, 0])))
    each = np.array(
        [
            [back(api.inverse_dynamics(robot, to(a), to(qd[0, 0]), to(qdd[0, 0]))) for a in row]
            for row in q
        ]
    )
    assert one.shape == (2, 3, 6)
    assert_close(one, each, 1e-12, what="broadcast")
    for lib in LIBRARIES:
        to, back = backend(lib)
        single = api.inverse_dynamics(robot, *(to(x, "float32") for x in (q, qd, qdd)))
        assert str(single.dtype).endswith("float32")
        assert_close(back(single), full, 2e-5, what=f"{lib} float32")
        mass = api.mass_matrix(robot, to(q, "float32"))
        assert str(mass.dtype).endswith("float32")
        assert_close(back(mass), back(api.mass_matrix(robot, to(q))), 2e-5, what="M float32")


def test_errors_name_the_argument() -> None:
    to, _ = backend("jax")
    robot = dqg.load("ur5")
    q = to(np.zeros(6))
    with pytest.raises(dqg.InputError, match=r"qd has shape \(5,\)"):
        api.inverse_dynamics(robot, q, to(np.zeros(5)), q)
    bad = np.zeros(6)
    bad[2] = np.nan
    with pytest.raises(dqg.InputError, match=r"qdd\[2\] is nan"):
        api.inverse_dynamics(robot, q, q, to(bad))
    with pytest.raises(dqg.InputError, match="do not broadcast"):
        api.inverse_dynamics(robot, to(np.zeros((2, 6))), to(np.zeros((3, 6))), q)


def test_a_model_without_joints_gives_empty_results() -> None:
    b = dqg.Builder("rock")
    b.add_link("base", mass=2.0)
    robot = b.build()
    to, back = backend("torch")
    q = to(np.zeros((3, 0)))
    assert back(api.inverse_dynamics(robot, q, q, q)).shape == (3, 0)
    assert back(api.mass_matrix(robot, q)).shape == (3, 0, 0)
    assert back(api.dynamics_regressor(robot, q, q, q)).shape == (3, 0, 10)


# -- JAX transforms and derivatives --------------------------------------------------------


@pytest.mark.slow
def test_jit_and_vmap_of_every_function() -> None:
    from ._backends import jax_module

    jax = jax_module()
    jnp = jax.numpy
    for robot in (rigid(dqg.load("ur5")), _trees()[1]):
        q, qd, qdd = _motion(np.random.default_rng(8), robot, (4,))
        calls: dict[str, Callable[..., Any]] = {
            "inverse_dynamics": lambda a, b, c, r=robot: api.inverse_dynamics(r, a, b, c),
            "nonlinear_effects": lambda a, b, c, r=robot: api.nonlinear_effects(r, a, b),
            "mass_matrix": lambda a, b, c, r=robot: api.mass_matrix(r, a),
            "dynamics_regressor": lambda a, b, c, r=robot: api.dynamics_regressor(r, a, b, c),
        }
        args = [jnp.asarray(x) for x in (q, qd, qdd)]
        if robot.name != "ur5":  # a branching tree: the one call, to keep the compiles few
            calls = {"inverse_dynamics": calls["inverse_dynamics"]}
        for name, f in calls.items():
            expected = np.asarray(f(*args))
            single = jax.jit(f)(*(x[1] for x in args))
            assert_close(np.asarray(single), expected[1], 1e-12, what=f"jit {name}")
            assert_close(np.asarray(jax.vmap(f)(*args)), expected, 1e-12, what=f"vmap {name}")
            batch = jax.jit(jax.vmap(f))(*args)
            assert_close(np.asarray(batch), expected, 1e-12, what=f"jit vmap {name}")


@pytest.mark.slow
@pytest.mark.parametrize("robot", [rigid(dqg.load("ur5")), *_trees()[2:]], ids=lambda r: r.name)
def test_jax_derivatives_equal_central_differences(robot: dqg.Model) -> None:
    from ._backends import jax_module

    jax = jax_module()
    jnp = jax.numpy
    q, qd, qdd = _motion(np.random.default_rng(9), robot, ())

    def tau(x: Any, y: Any) -> Any:
        return api.inverse_dynamics(robot, x, y, jnp.asarray(qdd))

    for argnum, at in ((0, q), (1, qd)):
        jac = np.asarray(jax.jit(jax.jacfwd(tau, argnums=argnum))(jnp.asarray(q), jnp.asarray(qd)))

        def f(x: np.ndarray, argnum: int = argnum) -> np.ndarray:
            batch = [jnp.asarray(x), jnp.asarray(np.broadcast_to(qd, x.shape))]
            if argnum == 1:
                batch = [jnp.asarray(np.broadcast_to(q, x.shape)), jnp.asarray(x)]
            return np.asarray(tau(*batch))

        assert_close(jac, central_differences(f, at), 1e-7, what=f"d tau / d arg {argnum}")
    mass = jax.jit(jax.jacrev(lambda x: api.mass_matrix(robot, x)))(jnp.asarray(q))
    fd = central_differences(lambda x: np.asarray(api.mass_matrix(robot, jnp.asarray(x))), q)
    assert_close(np.asarray(mass), fd, 1e-7, what="d M / d q")


def test_torch_autograd_into_q_qd_and_the_payload_mass() -> None:
    torch = pytest.importorskip("torch")
    robot = rigid(dqg.load("ur5"))
    q, qd, qdd = _motion(np.random.default_rng(10), robot, ())
    com = np.array([0.0, 0.02, 0.1])

    def tensor(a: Any) -> Any:
        return torch.asarray(np.array(a), dtype=torch.float64)

    def numpy_tau(x: np.ndarray, y: np.ndarray, mass: float) -> np.ndarray:
        payload = {"flange": dqg.Centroid(tensor(mass), tensor(com))}
        return api.inverse_dynamics(
            robot, tensor(x), tensor(y), tensor(qdd), payload=payload
        ).numpy()

    def tau(x: Any, y: Any, mass: Any) -> Any:
        payload = {"flange": dqg.Centroid(mass, tensor(com))}
        return api.inverse_dynamics(robot, x, y, tensor(qdd), payload=payload)

    jac = torch.autograd.functional.jacobian(tau, (tensor(q), tensor(qd), tensor(1.5)))
    fd_q = central_differences(lambda x: np.stack([numpy_tau(v, qd, 1.5) for v in x]), q)
    fd_qd = central_differences(lambda x: np.stack([numpy_tau(q, v, 1.5) for v in x]), qd)
    h = 1e-6
    fd_m = (numpy_tau(q, qd, 1.5 + h) - numpy_tau(q, qd, 1.5 - h)) / (2 * h)
    assert_close(jac[0].numpy(), fd_q, 1e-7, what="d tau / d q")
    assert_close(jac[1].numpy(), fd_qd, 1e-7, what="d tau / d qd")
    assert_close(jac[2].numpy(), fd_m, 1e-7, what="d tau / d payload mass")
    # a payload of array fields gives what the same payload of numbers gives
    numbers = {"flange": dqg.Centroid(1.5, com)}
    expected = api.inverse_dynamics(robot, tensor(q), tensor(qd), tensor(qdd), payload=numbers)
    assert_close(tau(tensor(q), tensor(qd), tensor(1.5)).numpy(), expected.numpy(), 1e-14)
