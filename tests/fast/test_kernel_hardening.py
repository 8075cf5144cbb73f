"""The compiled kernel under hostile use: ``set()`` while a call runs, misaligned buffers,
keyword calls, batches beyond memory, and the joint-limit check of NumPy arrays.

Oracles: the NumPy reference (``dqgravity.reference.gravity``) for every value, computed
for each state on its own; the aligned call for a misaligned one; the message of the
list path for the warning of an array.
"""

from __future__ import annotations

import sys
import threading
import time
import warnings
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.fast.compiled import CompiledGravity, passes
from dqgravity.fast.core import core as _core
from dqgravity.model.validate import outside_limits
from dqgravity.reference import gravity as reference
from dqgravity.reference.derivatives import gravity_jacobian
from dqgravity.reference.energy import center_of_mass, potential_energy

from ..conftest import example_robot, random_q

pytestmark = pytest.mark.skipif(_core is None, reason="the compiled core is not built")

#: Two states of a kernel that differ in every part: gravity, base orientation, payload.
OLD: dict[str, Any] = {
    "gravity": (0.0, 0.0, -9.81),
    "base_orientation": (1.0, 0.0, 0.0, 0.0),
    "payload": None,
}
NEW: dict[str, Any] = {
    "gravity": (0.3, -0.2, -9.7),
    "base_orientation": (np.cos(0.4), np.sin(0.4), 0.0, 0.0),
    "payload": {"link5": dqg.Centroid(3.0, (0.05, 0.02, 0.1))},
}


def _efforts(model: dqg.Model, q: Any, state: dict[str, Any]) -> np.ndarray:
    return reference.gravity_torques(model, np.asarray(q, dtype=float), **state)


def _which(model: dqg.Model, q: Any, found: np.ndarray) -> str:
    """ "old" or "new": the state whose efforts ``found`` are (to 1e-12), else "mixed"."""
    for name, state in (("old", OLD), ("new", NEW)):
        expected = _efforts(model, q, state)
        if np.allclose(found, expected, rtol=1e-12, atol=1e-12):
            return name
    return "mixed"


# --- item: a call never mixes old and new state -----------------------------------------


class _Switching:
    """A q whose conversion (``__array__``) switches the kernel to the new state."""

    def __init__(self, kernel: CompiledGravity, q: np.ndarray) -> None:
        self.kernel, self.q = kernel, q

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        self.kernel.set(**NEW)
        return self.q if dtype is None else self.q.astype(dtype)


@pytest.mark.parametrize("shape", [(), (3,)])
@pytest.mark.parametrize("with_out", [False, True])
def test_set_inside_the_conversion_of_q_gives_one_state(
    ur5: dqg.Model, shape: tuple[int, ...], with_out: bool
) -> None:
    rng = np.random.default_rng(1)
    q = random_q(rng, ur5, shape)
    assert not np.allclose(_efforts(ur5, q, OLD), _efforts(ur5, q, NEW))
    kernel = ur5.compile(**OLD)
    out = np.empty(q.shape) if with_out else None
    found = kernel(_Switching(kernel, q), out)
    assert _which(ur5, q, found) in ("old", "new")
    # the switch happened, and the next call sees the whole new state
    assert _which(ur5, q, kernel(q)) == "new"
    assert np.array_equal(kernel.gravity, NEW["gravity"])


class _Yielding:
    """A q whose conversion lets other threads run (``time.sleep(0)``)."""

    def __init__(self, q: np.ndarray) -> None:
        self.q = q

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        time.sleep(0)
        return self.q if dtype is None else self.q.astype(dtype)


def test_threads_calling_set_while_others_call(ur5: dqg.Model) -> None:
    """Two threads swap the state back and forth while three call, on the fast path and
    on the careful path (a list, an object whose conversion yields to other threads):
    every result is one state's."""
    rng = np.random.default_rng(2)
    q = random_q(rng, ur5, (2,))
    kernel = ur5.compile(**OLD)
    stop = threading.Event()
    results: list[tuple[Any, np.ndarray]] = []
    errors: list[BaseException] = []

    def switch(k: int) -> None:
        try:
            while not stop.is_set():
                kernel.set(**(NEW if k % 2 else OLD))
                k += 1
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    def call(arg: Any) -> None:
        try:
            for _ in range(100):
                results.append((arg, kernel(arg)))
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # many thread switches inside every call
    try:
        switchers = [threading.Thread(target=switch, args=(k,)) for k in range(2)]
        callers = [
            threading.Thread(target=call, args=(arg,)) for arg in (q, q.tolist(), _Yielding(q))
        ]
        for t in switchers + callers:
            t.start()
        for t in callers:
            t.join()
        stop.set()
        for t in switchers:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert errors == []
    assert len(results) == 300
    found = {_which(ur5, arg, tau) for arg, tau in results}
    assert "mixed" not in found


# --- item: misaligned buffers never reach the passes ------------------------------------


def _misaligned(values: np.ndarray) -> np.ndarray:
    """A float64 copy of ``values`` at an odd address, as ``np.frombuffer(b, offset=1)``."""
    raw = bytearray(values.size * 8 + 1)
    arr = np.frombuffer(raw, dtype=np.float64, count=values.size, offset=1).reshape(values.shape)
    arr[...] = values
    assert not arr.flags.aligned and arr.flags.writeable
    return arr


@pytest.mark.parametrize("shape", [(), (5,), (40,)])
def test_misaligned_q_and_out_give_the_aligned_result(
    ur5: dqg.Model, shape: tuple[int, ...]
) -> None:
    rng = np.random.default_rng(3)
    q = random_q(rng, ur5, shape)
    kernel = ur5.compile(**NEW)
    expected = kernel(q)
    np.testing.assert_allclose(expected, _efforts(ur5, q, NEW), rtol=1e-12, atol=1e-12)
    bad_q = _misaligned(q)
    assert np.array_equal(kernel(bad_q), expected)
    out = _misaligned(np.zeros(q.shape))
    assert kernel(q, out) is out and np.array_equal(out, expected)
    out = _misaligned(np.zeros(q.shape))
    assert kernel(bad_q, out=out) is out and np.array_equal(out, expected)
    assert kernel(bad_q, bad_q) is bad_q and np.array_equal(bad_q, expected)  # out is q
    assert np.array_equal(ur5.gravity_torques(_misaligned(q)), ur5.gravity_torques(q))
    for want, got in zip(passes(ur5, q), passes(ur5, _misaligned(q)), strict=True):
        assert np.array_equal(want, got)
    assert np.array_equal(ur5.centroids(_misaligned(q)), ur5.centroids(q))
    assert np.array_equal(ur5.local_gravity(_misaligned(q)), ur5.local_gravity(q))


class _Recording(_core.Kernel if _core is not None else object):  # type: ignore[misc]
    __slots__ = ("calls",)

    def __init__(self, plan: Any) -> None:
        self.calls: list[Any] = []
        self._set_plan(plan)

    def _general(self, q: Any, out: Any) -> str:
        self.calls.append(q)
        return "careful"


def test_misaligned_arrays_take_the_careful_path(ur5: dqg.Model) -> None:
    """The call's fast paths (direct arrays and any other buffer) hand a misaligned q or
    out to _general instead of the passes."""
    kernel = _Recording(ur5.plan)
    q = np.zeros((9, 6))
    for qq, oo in [(_misaligned(q), np.empty(q.shape)), (q, _misaligned(q))]:
        assert kernel(qq, oo) == "careful"
        assert kernel(memoryview(qq), memoryview(oo)) == "careful"
    assert kernel(_misaligned(q)) == "careful"
    assert len(kernel.calls) == 5


def test_core_functions_take_misaligned_buffers(ur5: dqg.Model) -> None:
    """gravity() and passes() of the core: any argument misaligned (plan, g0, q, out,
    centroids, local gravity) gives the result of aligned arguments, bit for bit."""
    rng = np.random.default_rng(4)
    q = random_q(rng, ur5, (11,))
    plan = np.array(ur5.plan)
    g0 = np.array([0.1, -0.3, -9.8])
    out = np.empty(q.shape)
    assert _core.gravity(plan, g0, q, out, 1) == 0
    a, g = np.empty(q.shape + (4,)), np.empty(q.shape + (3,))
    out2 = np.empty(q.shape)
    assert _core.passes(plan, g0, q, out2, a, g) == 0
    assert np.array_equal(out, out2)
    aligned = [plan, g0, q, out, a, g]
    for k in range(6):
        args = [np.array(x) for x in aligned]
        args[k] = _misaligned(args[k])
        if k <= 3:
            assert _core.gravity(args[0], args[1], args[2], args[3], 1) == 0
            assert np.array_equal(args[3], out), k
            args[3][...] = 0.0
        assert _core.passes(*args) == 0
        for got, want in zip(args[3:], [out, a, g], strict=True):
            assert np.array_equal(got, want), k
    bad_out = _misaligned(np.zeros(q.shape))
    assert _core.gravity(plan, g0, q, bad_out, 1) == 0 and np.array_equal(bad_out, out)
    bad_q = _misaligned(q)  # out is q, both misaligned: computed in place
    assert _core.gravity(plan, g0, bad_q, bad_q, 1) == 0 and np.array_equal(bad_q, out)
    same = _core.Plan(_misaligned(plan))
    assert np.array_equal(np.asarray(same), plan)
    out3 = np.empty(q.shape)
    assert _core.gravity(same, g0, q, out3, 1) == 0 and np.array_equal(out3, out)


# --- item: keyword calls as fast as positional ones -------------------------------------


def test_keyword_calls_use_the_vectorcall(ur5: dqg.Model) -> None:
    """Python subclasses of the core's Kernel carry the vectorcall flag, so that
    ``kernel(q, out=tau)`` reaches the C call without a tuple and a dict (checked by the
    flag, not by a timing); names built at run time are recognised too."""
    vectorcall = 1 << 11  # Py_TPFLAGS_HAVE_VECTORCALL
    kernel = ur5.compile()
    assert type(kernel).__flags__ & vectorcall
    assert type(ur5.default_kernel).__flags__ & vectorcall
    q = np.full(6, 0.3)
    tau = np.empty(6)
    expected = kernel(q)
    name = "".join(["o", "u", "t"])  # not interned
    assert kernel(q, **{name: tau}) is tau and np.array_equal(tau, expected)
    assert kernel(**{"".join(["q"]): q, "out": tau}) is tau
    with pytest.raises(TypeError, match="unexpected keyword argument 'outs'"):
        kernel(q, outs=tau)
    with pytest.raises(TypeError, match="multiple values for argument 'out'"):
        kernel(q, tau, out=tau)


def test_a_call_method_assigned_later_is_honoured(ur5: dqg.Model) -> None:
    class Mine(CompiledGravity):
        __slots__ = ()

    kernel = Mine(ur5)
    q = np.zeros(6)
    assert isinstance(kernel(q), np.ndarray)

    def call(self: Any, q: Any, out: Any = None) -> Any:
        return ("mine", CompiledGravity.__call__(self, q, out))

    Mine.__call__ = call  # type: ignore[method-assign]
    found = kernel(q, out=np.empty(6))
    assert found[0] == "mine" and np.array_equal(found[1], ur5.compile()(q))


# --- item: batches beyond memory are refused with their size ----------------------------

#: Broadcast views of 2**56 and 10**12 configurations (NumPy makes no array of 2**63 bytes).
HUGE = [(2**28, 2**28, 6), (10**12, 6)]


@pytest.mark.parametrize("shape", HUGE)
@pytest.mark.parametrize("dtype", [np.float64, np.int64])
def test_huge_broadcasts_are_refused_with_their_size(
    ur5: dqg.Model, shape: tuple[int, ...], dtype: Any
) -> None:
    q = np.broadcast_to(np.zeros(6, dtype=dtype), shape)
    rows = int(np.prod(shape[:-1], dtype=object))
    payload = {"link3": dqg.Centroid(1.0, (0, 0, 0))}
    calls: list[Any] = [
        ur5.gravity_torques,
        lambda q: ur5.gravity_torques(q, gravity=(0, 0, -9.8)),
        lambda q: ur5.gravity_torques(q, payload=payload),
        ur5.centroids,
        ur5.local_gravity,
        lambda q: passes(ur5, q),
        lambda q: reference.gravity_torques(ur5, q),
        lambda q: reference.passes(ur5, q),
        lambda q: gravity_jacobian(ur5, q),
        lambda q: potential_energy(ur5, q),
        lambda q: center_of_mass(ur5, q),
    ]
    if len(shape) == 2:  # the kernels take (N, n)
        calls += [ur5.compile(), ur5.default_kernel, ur5.compile(payload=payload)]
    for k, call in enumerate(calls):
        with pytest.raises(dqg.InputError, match=rf"{rows:,} configurations.* bytes") as info:
            call(q)
        assert "memory" in str(info.value), k


def test_huge_tensor_views_are_refused_with_their_size(ur5: dqg.Model) -> None:
    """A PyTorch CPU tensor runs the C core through its values: refused before they are
    converted; one that autograd tracks runs dqgravity.arrays, refused there."""
    torch = pytest.importorskip("torch")
    for q in (
        torch.zeros(6).expand(10**12, 6),
        torch.zeros(6, dtype=torch.float64, requires_grad=True).expand(10**12, 6),
    ):
        for call in (ur5.gravity_torques, ur5.centroids, ur5.local_gravity):
            with pytest.raises(dqg.InputError, match="1,000,000,000,000 configurations"):
                call(q)


def test_a_batch_that_fits_still_runs(ur5: dqg.Model) -> None:
    q = np.broadcast_to(np.full(6, 0.2), (3, 1000, 6))
    found = ur5.gravity_torques(q)
    assert found.shape == (3, 1000, 6)
    np.testing.assert_allclose(found[2, 999], _efforts(ur5, q[0, 0], OLD), rtol=1e-12, atol=1e-12)


# --- item: the joint-limit check of NumPy arrays ----------------------------------------

#: Degrees for radians: -90 and 90 are beyond the UR5's +-2 pi (one turn).
DEGREES = [0.0, 0.0, 0.0, -90.0, 0.0, 90.0]


def _warnings_of(call: Any, *args: Any) -> list[warnings.WarningMessage]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        call(*args)
    return [w for w in caught if issubclass(w.category, dqg.JointLimitWarning)]


@pytest.mark.parametrize("dtype", [np.float64, np.int64, np.float32])
@pytest.mark.parametrize("batch", [(), (1,), (4,), (2, 3)])
def test_degrees_in_numpy_arrays_warn(ur5: dqg.Model, dtype: Any, batch: tuple[int, ...]) -> None:
    q = np.broadcast_to(np.array(DEGREES, dtype=dtype), batch + (6,)).copy()
    expected = outside_limits(ur5, np.array(DEGREES))  # the message of the list path
    assert "'joint4' at -90" in expected and "degrees given for radians?" in expected
    caught = _warnings_of(ur5.gravity_torques, q)
    assert [str(w.message) for w in caught] == [expected]
    assert caught[0].filename == __file__  # names the caller's line
    assert [str(w.message) for w in _warnings_of(ur5.gravity_torques, DEGREES)] == [expected]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        found = ur5.gravity_torques(q)
    np.testing.assert_allclose(found, _efforts(ur5, q, OLD), rtol=1e-12, atol=1e-12)


def test_one_row_outside_in_a_big_batch_warns(ur5: dqg.Model) -> None:
    rng = np.random.default_rng(5)
    q = rng.uniform(-1.0, 1.0, (1000, 6))
    assert _warnings_of(ur5.gravity_torques, q) == []
    q[999, 2] = 7.0  # beyond one turn, the last row only
    caught = _warnings_of(ur5.gravity_torques, q)
    assert len(caught) == 1 and "'joint3' at 7 outside" in str(caught[0].message)
    out_of_limits = q.copy()
    with warnings.catch_warnings():
        warnings.simplefilter("error", dqg.JointLimitWarning)
        with pytest.raises(dqg.JointLimitWarning):
            ur5.gravity_torques(out_of_limits)
        ur5.gravity_torques(q[:999])  # within: no warning, no error


@pytest.mark.parametrize("rows", [1003, 13, 1])
def test_outside_in_the_lanes_or_the_tail_warns(ur5: dqg.Model, rows: int) -> None:
    """Batches run 8 configurations side by side, then the rest one by one: a position
    outside its limits is found in either, and in place (out is q) too."""
    rng = np.random.default_rng(6)
    for row in sorted({0, rows // 2, rows - 1}):
        q = rng.uniform(-1.0, 1.0, (rows, 6))
        q[row, 4] = -6.5  # just beyond the UR5's -2 pi
        expected = _efforts(ur5, q, OLD)
        caught = _warnings_of(ur5.gravity_torques, q)
        assert len(caught) == 1, row
        assert "'joint5' at -6.5 outside" in str(caught[0].message)
        kernel = ur5.default_kernel
        caught = _warnings_of(kernel, q, q)  # in place: tested before anything is written
        assert len(caught) == 1, row
        np.testing.assert_allclose(q, expected, rtol=1e-12, atol=1e-12)


def test_the_compiled_kernel_skips_the_check(ur5: dqg.Model) -> None:
    """Documented: ``Model.compile()`` kernels do not test the limits, to stay fast."""
    q = np.array(DEGREES)
    assert _warnings_of(ur5.compile(), q) == []
    assert _warnings_of(ur5.compile(), q.tolist()) == []


def test_panda_in_degrees_warns() -> None:
    """The Panda of example-robot-data, its arm in degrees (the fingers are prismatic)."""
    panda = dqg.load(example_robot("panda_description/urdf/panda.urdf"))
    q = np.array([0, 0, 0, -90, 0, 90, 45, 0, 0])
    for arg in (q, q.astype(float), q.astype(np.float32), np.tile(q, (3, 1)).astype(float)):
        caught = _warnings_of(panda.gravity_torques, arg)
        assert len(caught) == 1, arg.dtype
        assert "degrees given for radians?" in str(caught[0].message)
