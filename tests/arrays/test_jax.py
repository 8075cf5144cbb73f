"""JAX: jit, vmap, grad, jacfwd and jacrev through every function, and gradients against
the analytic ``gravity_jacobian`` (1e-10) and central differences."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import dqgravity as dqg

from ..conftest import assert_close, central_differences, random_unit_quaternion
from ._backends import FUNCTIONS, chain_robot, jax_module, random_q, tree_robots

jax = jax_module()
jnp = jax.numpy


@pytest.mark.parametrize("name", FUNCTIONS)
def test_jit_and_vmap_of_every_function(ur5: dqg.Model, name: str) -> None:
    q = random_q(np.random.default_rng(0), ur5, (4,))
    expected = getattr(ur5, name)(q)
    f = getattr(ur5, name)
    assert_close(np.asarray(jax.jit(f)(jnp.asarray(q[0]))), expected[0], what=f"jit {name}")
    assert_close(np.asarray(jax.vmap(f)(jnp.asarray(q))), expected, what=f"vmap {name}")
    assert_close(np.asarray(jax.jit(jax.vmap(f))(jnp.asarray(q))), expected, what=name)


@pytest.mark.parametrize("robot", [dqg.load("ur5"), *tree_robots((1, 2))], ids=lambda r: r.name)
def test_jacobians_equal_the_analytic_gravity_jacobian(robot: dqg.Model) -> None:
    rng = np.random.default_rng(1)
    q = random_q(rng, robot)
    g, b = rng.normal(size=3) * 4, random_unit_quaternion(rng)
    expected = robot.gravity_jacobian(q, gravity=g, base_orientation=b)

    def f(x: Any) -> Any:
        return robot.gravity_torques(x, gravity=jnp.asarray(g), base_orientation=jnp.asarray(b))

    for transform in (jax.jacfwd, jax.jacrev):
        jac = np.asarray(jax.jit(transform(f))(jnp.asarray(q)))
        assert_close(jac, expected, rtol=1e-10, what=f"{robot.name} {transform.__name__}")


def test_the_gradient_of_the_energy_is_the_torque_and_its_hessian_the_jacobian() -> None:
    for robot in (dqg.load("ur5"), *tree_robots((3,))):
        q = random_q(np.random.default_rng(2), robot)
        grad = jax.jit(jax.grad(robot.potential_energy))(jnp.asarray(q))
        assert_close(np.asarray(grad), robot.gravity_torques(q), rtol=1e-10)
        hess = jax.jit(jax.hessian(robot.potential_energy))(jnp.asarray(q))
        assert_close(np.asarray(hess), robot.gravity_jacobian(q), rtol=1e-10)


def test_gradients_in_gravity_base_orientation_and_payload_match_differences(
    ur5: dqg.Model,
) -> None:
    rng = np.random.default_rng(3)
    q = random_q(rng, ur5)
    g0 = np.array([0.5, -0.3, -9.81])
    b0 = random_unit_quaternion(rng)
    c0 = np.array([1.2, 0.01, 0.02, 0.1])  # mass, com

    def numpy_torques(g: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        payload = {"flange": dqg.Centroid(float(c[0]), c[1:])}
        return ur5.gravity_torques(q, gravity=g, base_orientation=b, payload=payload)

    def torques(g: Any, b: Any, c: Any) -> Any:
        payload = {"flange": dqg.Centroid(c[0], c[1:])}
        return ur5.gravity_torques(jnp.asarray(q), gravity=g, base_orientation=b, payload=payload)

    jac = jax.jit(jax.jacfwd(torques, argnums=(0, 1, 2)))(
        jnp.asarray(g0), jnp.asarray(b0), jnp.asarray(c0)
    )
    fd_g = central_differences(lambda g: np.stack([numpy_torques(x, b0, c0) for x in g]), g0)
    fd_c = central_differences(lambda c: np.stack([numpy_torques(g0, b0, x) for x in c]), c0)
    assert_close(np.asarray(jac[0]), fd_g, rtol=1e-7, what="d tau / d gravity")
    assert_close(np.asarray(jac[2]), fd_c, rtol=1e-7, what="d tau / d payload")
    # along the unit sphere the quaternion's derivative is that of the normalised one
    tangent = rng.normal(size=4)
    tangent -= tangent @ b0 * b0
    h = 1e-6
    fd_b = (numpy_torques(g0, b0 + h * tangent, c0) - numpy_torques(g0, b0 - h * tangent, c0)) / (
        2 * h
    )
    assert_close(np.asarray(jac[1]) @ tangent, fd_b, rtol=1e-7, what="d tau / d base")


def test_vmap_over_gravity_and_payload_mass(ur5: dqg.Model) -> None:
    q = random_q(np.random.default_rng(4), ur5)
    gs = np.array([[0.0, 0.0, -9.81], [0.0, 1.0, -9.0], [2.0, 0.0, -9.5]])
    masses = np.array([0.0, 1.0, 2.5])

    def f(g: Any, m: Any) -> Any:
        payload = {"flange": dqg.Centroid(m, jnp.asarray([0.0, 0.0, 0.1]))}
        return ur5.gravity_torques(jnp.asarray(q), gravity=g, payload=payload)

    got = jax.jit(jax.vmap(f))(jnp.asarray(gs), jnp.asarray(masses))
    for k in range(3):
        payload = {"flange": dqg.Centroid(float(masses[k]), (0.0, 0.0, 0.1))}
        assert_close(np.asarray(got[k]), ur5.gravity_torques(q, gravity=gs[k], payload=payload))


def test_the_scan_of_a_deep_chain_differentiates() -> None:
    from dqgravity.arrays.api import SCAN_DEPTH

    robot = chain_robot(SCAN_DEPTH + 2)
    q = random_q(np.random.default_rng(5), robot)
    for transform in (jax.jacfwd, jax.jacrev):
        jac = jax.jit(transform(robot.gravity_torques))(jnp.asarray(q))
        assert_close(np.asarray(jac), robot.gravity_jacobian(q), rtol=1e-10)


def test_a_trace_grows_with_the_depth_not_the_number_of_joints() -> None:
    """Two trees of the same depth, one with four times the joints: traces of about the
    same size; and past ``SCAN_DEPTH`` a deeper chain adds nothing to the trace."""
    from dqgravity.arrays.api import SCAN_DEPTH

    def eqns(robot: dqg.Model) -> int:
        q = jnp.zeros((2, robot.n))  # a batch: the level-by-level loop
        return len(jax.make_jaxpr(robot.gravity_torques)(q).eqns)

    def comb(teeth: int) -> dqg.Model:
        b = dqg.Builder(f"comb{teeth}")
        b.add_link("base", mass=1.0)
        for k in range(teeth):
            parent = "base"
            for d in range(4):
                b.add_link(f"l{k}_{d}", mass=1.0, com=(0.1, 0.0, 0.0))
                b.add_joint(f"j{k}_{d}", parent, f"l{k}_{d}", "revolute", xyz=(0, 0.1 * k, 0.1))
                parent = f"l{k}_{d}"
        return b.build()

    one, four = eqns(comb(1)), eqns(comb(4))
    assert four <= 1.3 * one, (one, four)
    deep = [
        len(jax.make_jaxpr(chain_robot(n).gravity_torques)(jnp.zeros(n)).eqns)
        for n in (SCAN_DEPTH, 4 * SCAN_DEPTH)
    ]
    assert deep[0] == deep[1], deep


def test_no_conversion_to_numpy_inside_a_trace(ur5: dqg.Model) -> None:
    """Under jit, q has no values: a conversion to NumPy would raise a tracer error."""
    for name in FUNCTIONS:
        jax.jit(getattr(ur5, name))(jnp.zeros(6)).block_until_ready()
        jax.jit(jax.vmap(getattr(ur5, name)))(jnp.zeros((2, 6))).block_until_ready()
