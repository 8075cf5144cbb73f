"""Every array-API function on JAX, PyTorch and array-api-strict arrays against NumPy.

Types, dtypes (float64 to 1e-12, float32 to 1e-5 relative), batch shapes (), (k,), (a, b),
with and without a pose given as arrays (gravity, base orientation, a payload centroid
with array fields), on the paper's UR5, example-robot-data URDFs and random trees with
every joint kind.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg

from ..conftest import UR5_URDF, assert_close
from ._backends import (
    FUNCTIONS,
    PANDA_URDF,
    SHAPES,
    TALOS_URDF,
    backend,
    call,
    chain_robot,
    pose_arrays,
    random_q,
    tree_robots,
    urdf_robot,
)

BACKENDS = ("jax", "torch", "strict")


def _type_name(name: str) -> str:
    return {"jax": "jax", "torch": "torch", "strict": "array_api_strict"}[name]


def _jitted(model: dqg.Model, name: str) -> Callable[..., Any]:
    """``model.<name>`` under ``jax.jit``, the pose passed as arrays (the payload's centroid
    made inside the trace from its mass and com)."""
    import jax

    def f(q: Any, pose: dict[str, Any]) -> Any:
        if "payload" in pose:
            ((link, (mass, com)),) = pose["payload"].items()
            pose = {**pose, "payload": {link: dqg.Centroid(mass, com)}}
        return call(model, name, q, pose)

    return jax.jit(f)


def _check(
    model: dqg.Model,
    name: str,
    lib: str,
    dtype: str,
    seed: int,
    shapes: tuple[tuple[int, ...], ...] = SHAPES,
    jit: bool = False,
) -> None:
    """``name`` on ``lib``'s arrays equals NumPy's, with and without an array pose; with
    ``jit`` (JAX) through ``jax.jit``."""
    to, back = backend(lib)
    rng = np.random.default_rng(seed)
    run = _jitted(model, name) if jit else None
    for shape in shapes:
        q = random_q(rng, model, shape)
        numpy_pose, convert = pose_arrays(rng, model)
        for pose, array_pose in (({}, {}), (numpy_pose, convert(to, dtype))):
            expected = call(model, name, q, pose)
            if run is not None:
                if "payload" in array_pose:
                    ((link, c),) = array_pose["payload"].items()
                    array_pose = {**array_pose, "payload": {link: (c.mass, c.com)}}
                got = run(to(q, dtype), array_pose)
            else:
                got = call(model, name, to(q, dtype), array_pose)
            assert type(got).__module__.startswith(_type_name(lib)), type(got)
            assert str(got.dtype).endswith(dtype), (got.dtype, dtype)
            values = back(got)
            if dtype == "float64":
                assert_close(values, expected, what=f"{model.name} {name} {lib} {shape}")
            else:
                assert_close(values, expected, rtol=1e-5, what=f"{model.name} {name} {shape}")


#: JAX compiles every operation for every new shape, so its share of the matrix is smaller:
#: the passes are one implementation for every namespace, and PyTorch and array-api-strict
#: run all of it.
JAX_FUNCTIONS = ("gravity_torques", "potential_energy")


@pytest.mark.parametrize("lib", BACKENDS)
@pytest.mark.parametrize("name", FUNCTIONS)
def test_every_function_on_the_paper_ur5(ur5: dqg.Model, name: str, lib: str) -> None:
    _check(ur5, name, lib, "float64", seed=1)
    _check(ur5, name, lib, "float32", seed=1, shapes=((3,),))


@pytest.mark.parametrize(
    "relpath", (UR5_URDF, PANDA_URDF, pytest.param(TALOS_URDF, marks=pytest.mark.slow))
)
def test_example_robot_data_urdfs_on_torch(relpath: str) -> None:
    model = urdf_robot(relpath)
    for name in FUNCTIONS:
        _check(model, name, "torch", "float64", seed=2, shapes=((), (2,)))
    _check(model, "gravity_torques", "torch", "float32", seed=3, shapes=((2,),))


@pytest.mark.slow
@pytest.mark.parametrize("relpath", (UR5_URDF, PANDA_URDF, TALOS_URDF))
def test_example_robot_data_urdfs_under_jax_jit(relpath: str) -> None:
    model = urdf_robot(relpath)
    for name in JAX_FUNCTIONS:
        _check(model, name, "jax", "float64", seed=2, shapes=((), (2,)), jit=True)


@pytest.mark.parametrize("lib", ("torch", "strict", "jax"))
def test_random_trees_with_every_joint_kind(lib: str) -> None:
    robots = tree_robots()
    kinds = {k for robot in robots for k in robot.joint_kinds}
    assert {"revolute", "prismatic", "helical"} <= kinds
    names = JAX_FUNCTIONS if lib == "jax" else tuple(FUNCTIONS)
    for robot in robots:
        for name in names:
            _check(robot, name, lib, "float64", seed=4, shapes=((3,),))


def test_a_chain_deeper_than_the_scan_depth() -> None:
    from dqgravity.arrays.api import SCAN_DEPTH

    model = chain_robot(SCAN_DEPTH + 6)
    assert model.levels.depth >= SCAN_DEPTH
    for name in FUNCTIONS:
        _check(model, name, "torch", "float64", seed=5, shapes=((2,),))
    for name in ("gravity_torques", "centroids"):
        _check(model, name, "jax", "float64", seed=5, shapes=((), (2,)), jit=True)


def test_lists_and_numpy_arrays_mixed_with_arrays_of_a_library(ur5: dqg.Model) -> None:
    """q as a list with gravity as a JAX array gives a JAX array; so does the reverse."""
    to, back = backend("jax")
    q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    expected = ur5.gravity_torques(q, gravity=(0.0, 1.0, -9.0))
    got = ur5.gravity_torques(q, gravity=to([0.0, 1.0, -9.0]))
    assert type(got).__module__.startswith("jax")
    assert_close(back(got), expected)
    got = ur5.gravity_torques(to(q), gravity=np.array([0.0, 1.0, -9.0]))
    assert_close(back(got), expected)


def test_integer_q_gives_the_default_float(ur5: dqg.Model) -> None:
    torch = pytest.importorskip("torch")
    got = ur5.gravity_torques(torch.zeros(6, dtype=torch.int64))
    assert got.dtype == torch.get_default_dtype()
    assert_close(got.numpy(), ur5.gravity_torques(np.zeros(6)), rtol=1e-5)


def test_the_device_of_q_is_kept() -> None:
    xps = pytest.importorskip("array_api_strict")
    model = dqg.load("ur5")
    device = xps.Device("device1")
    q = xps.asarray(np.linspace(0.1, 0.6, 6), device=device)
    g = xps.asarray([0.0, 0.0, -9.81], device=device)
    for name in FUNCTIONS:
        out = getattr(model, name)(q, gravity=g)
        assert out.device == device, name


def test_a_model_without_joints() -> None:
    to, back = backend("jax")
    b = dqg.Builder("rock")
    b.add_link("base", mass=2.0, com=(0.0, 0.0, 0.1))
    model = b.build()
    q = to(np.zeros((3, 0)))
    assert back(model.gravity_torques(q)).shape == (3, 0)
    assert back(model.centroids(q)).shape == (3, 0, 4)
    assert_close(back(model.center_of_mass(q)), model.center_of_mass(np.zeros((3, 0))))
    assert_close(back(model.potential_energy(q)), model.potential_energy(np.zeros((3, 0))))
    assert back(model.gravity_regressor(q)).shape == (3, 0, 4)
