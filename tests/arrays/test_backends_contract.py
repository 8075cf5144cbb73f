"""The backend seam: every adapter's gather, segment sum, scan, device, contiguity and eager
context agree with NumPy on small arrays, and an adapter registered from outside is the
one the passes use (its scan running the padded layout, to 1e-12 of the NumPy results)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.arrays.backends import Backend, backend_for, library_of, register

from ..conftest import assert_close
from ._backends import FUNCTIONS, backend, call, pose_arrays, random_q, tree_robots

LIBRARIES = ("numpy", "strict", "jax", "torch")
#: The adapter class each library gets.
EXPECTED = {"numpy": "Backend", "strict": "Backend", "jax": "JaxBackend", "torch": "TorchBackend"}


def _library(name: str) -> tuple[Backend, Callable[..., Any], Callable[[Any], np.ndarray]]:
    """(adapter, to, back) of a library; NumPy through ``array_api_compat.numpy``."""
    compat = pytest.importorskip("array_api_compat")
    if name == "numpy":
        to: Callable[..., Any] = lambda a, dtype="float64": np.asarray(a, dtype=dtype)  # noqa: E731
        back: Callable[[Any], np.ndarray] = np.asarray
        xp = compat.array_namespace(np.zeros(1))
    else:
        to, back = backend(name)
        xp = compat.array_namespace(to(np.zeros(1)))
    return backend_for(xp), to, back


def _index(to: Callable[..., Any], values: list[int]) -> Any:
    return to(np.array(values, dtype=np.int64), "int64")


@pytest.mark.parametrize("name", LIBRARIES)
def test_each_library_gets_its_adapter_once(name: str) -> None:
    be, _, _ = _library(name)
    assert type(be).__name__ == EXPECTED[name]
    assert backend_for(be.xp) is be
    assert library_of(be.xp) == {"strict": "array_api_strict"}.get(name, name)


@pytest.mark.parametrize("name", LIBRARIES)
def test_gather_and_segment_sum_agree_with_numpy(name: str) -> None:
    be, to, back = _library(name)
    x = np.random.default_rng(0).normal(size=(5, 3))
    index = [3, 0, 0, 4, 1]
    assert_close(back(be.gather(to(x), _index(to, index))), x[index], rtol=1e-15)
    # k = 2 children per parent; index 5 reads the appended zero row
    seg = [0, 2, 5, 5, 4, 1, 3, 5]
    padded = np.concatenate([x, np.zeros((1, 3))])
    expected = padded[seg].reshape(4, 2, 3).sum(axis=1)
    assert_close(back(be.segment_sum(to(x), _index(to, seg), 2)), expected, rtol=1e-15)
    assert_close(back(be.segment_sum(to(x), _index(to, [4, 5]), 1)), padded[[4, 5]])
    assert_close(back(be.contiguous(to(x.T))), x.T, rtol=0.0)


@pytest.mark.parametrize("name", LIBRARIES)
@pytest.mark.parametrize("reverse", (False, True))
def test_scan_agrees_with_a_numpy_loop(name: str, reverse: bool) -> None:
    """``carry, y = step(carry, x)`` over the first axis of a tree of arrays, as
    ``jax.lax.scan``: the final carry and the stacked ``y`` in the order of ``xs``."""
    be, to, back = _library(name)
    rng = np.random.default_rng(1)
    a, b, c0 = rng.normal(size=(4, 3)), rng.normal(size=(4, 3)), rng.normal(size=3)

    def step(carry: Any, xs: Any) -> tuple[Any, Any]:
        new = 0.5 * carry[0] + xs[0] * xs[1][0]
        return (new,), (new, xs[0] - carry[0])

    carry, ys = be.scan(step, (to(c0),), (to(a), (to(b),)), reverse=reverse)
    expected_carry, got = c0, []
    for i in range(3, -1, -1) if reverse else range(4):
        new = 0.5 * expected_carry + a[i] * b[i]
        got.append((i, new, a[i] - expected_carry))
        expected_carry = new
    got.sort(key=lambda t: t[0])
    assert_close(back(carry[0]), expected_carry, rtol=1e-15)
    assert_close(back(ys[0]), np.stack([g[1] for g in got]), rtol=1e-15)
    assert_close(back(ys[1]), np.stack([g[2] for g in got]), rtol=1e-15)


@pytest.mark.parametrize("name", LIBRARIES)
def test_device_and_eager_context(name: str) -> None:
    """Arrays made in :meth:`Backend.eager` on :meth:`Backend.device` are concrete, on the
    device of the array they meet; under ``jax.jit`` too."""
    be, to, back = _library(name)
    x = to(np.arange(3.0))
    assert be.device(x) == x.device
    with be.eager():
        made = be.xp.asarray(np.ones(3), device=be.device(x))
    assert made.device == x.device
    assert_close(back(made + x), np.arange(3.0) + 1.0, rtol=0.0)
    if name == "jax":
        import jax

        def inside(v: Any) -> Any:
            assert be.device(v) is None  # a tracer has no device to read
            with be.eager():
                kept = be.xp.asarray(np.full(3, 2.0))
            assert not isinstance(kept, jax.core.Tracer)
            return v * kept

        assert_close(np.asarray(jax.jit(inside)(x)), 2.0 * np.arange(3.0), rtol=0.0)


class _Counting(Backend):
    """A registered adapter: the generic one, counting its calls, with every pass as a
    scan over the padded layout (the generic scan, a Python loop)."""

    calls: dict[str, int]

    def __init__(self, xp: Any) -> None:
        super().__init__(xp)
        self.calls = {"gather": 0, "segment_sum": 0, "scan": 0}

    def use_scan(self, q: Any, levels: Any) -> bool:
        return levels.depth > 0

    def gather(self, x: Any, index: Any) -> Any:
        self.calls["gather"] += 1
        return super().gather(x, index)

    def segment_sum(self, x: Any, index: Any, k: int) -> Any:
        self.calls["segment_sum"] += 1
        return super().segment_sum(x, index, k)

    def scan(self, step: Any, init: Any, xs: Any, *, reverse: bool = False) -> Any:
        self.calls["scan"] += 1
        return super().scan(step, init, xs, reverse=reverse)


def test_a_registered_adapter_runs_the_passes() -> None:
    """An adapter for ``array_api_strict`` registered from outside the package: the public
    calls use it (its scan, gathers and segment sums), with the NumPy results to 1e-12."""
    to, back = backend("strict")
    made: list[_Counting] = []

    def factory(xp: Any) -> Backend:
        made.append(_Counting(xp))
        return made[-1]

    previous = register("array_api_strict", factory)
    try:
        for robot in tree_robots((0, 1)):
            rng = np.random.default_rng(7)
            q = random_q(rng, robot, (3,))
            numpy_pose, convert = pose_arrays(rng, robot)
            for name in FUNCTIONS:
                expected = call(robot, name, q, numpy_pose)
                got = back(call(robot, name, to(q), convert(to)))
                assert_close(got, expected, rtol=1e-12, what=f"{robot.name} {name}")
    finally:
        register("array_api_strict", previous)
    assert len(made) == 1
    assert made[0].calls["scan"] > 0 and made[0].calls["segment_sum"] > 0
    assert made[0].calls["gather"] > 0
    xp = made[0].xp
    assert type(backend_for(xp)) is Backend  # the generic adapter again
    ur5, q = dqg.load("ur5"), np.linspace(0.1, 0.6, 6)
    assert_close(back(ur5.gravity_torques(to(q))), ur5.gravity_torques(q), rtol=1e-12)


@pytest.mark.parametrize("all_slots", (True, False))
def test_both_forms_of_the_joint_transforms_agree_with_numpy(all_slots: bool) -> None:
    """The loop takes the joint transforms made over all slots or level by level, as the
    adapter says (JAX: by the tree's shape); either gives the NumPy results to 1e-12."""
    jax = pytest.importorskip("jax")
    from dqgravity.arrays.backends.jax import JaxBackend

    class Forced(JaxBackend):
        def all_slots_motion(self, layout: Any) -> bool:
            return all_slots

    to, back = backend("jax")
    previous = register("jax", Forced)
    try:
        for robot in (dqg.load("ur5"), *tree_robots((0, 3))):
            q = random_q(np.random.default_rng(9), robot, (3,))
            for name in ("gravity_torques", "centroids", "local_gravity"):
                expected = getattr(robot, name)(q)
                got = jax.jit(jax.vmap(getattr(robot, name)))(to(q))
                assert_close(back(got), expected, rtol=1e-12, what=f"{robot.name} {name}")
    finally:
        register("jax", previous)
    assert type(backend_for(jax.numpy)) is JaxBackend
