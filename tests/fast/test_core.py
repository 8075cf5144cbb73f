"""The compiled core ``dqgravity.fast._core``, tested directly against the NumPy reference.

Every effort, accumulated centroid and local gravity the extension computes must equal the
reference's (the dual-quaternion algebra used literally) to 1e-12 times the largest
magnitude, on the built-in UR5 and on random trees of every joint kind, for single
configurations and batches of every size around the interleaving width (LANES) and the
threading threshold. The interleaved and threaded paths must agree with the
single-configuration one bit for bit. Bad buffers raise TypeError or ValueError; a
``Plan`` (a plan checked once) gives exactly the results of its array; the ``Kernel``
callable takes its fast paths (``kernel(q, out)``, and ``kernel(q)`` into a new array)
only for the right arrays and hands everything else to ``_general``.

The extension is required: an import failure fails this module, unless
``DQGRAVITY_NO_EXTENSION=1`` says that it was built without one.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

import dqgravity as dqg
from dqgravity.fast.plan import PLAN_COLUMNS, PLAN_LAYOUT
from dqgravity.model.joint_types import joint_rates

if os.environ.get("DQGRAVITY_NO_EXTENSION") == "1":
    _core = pytest.importorskip("dqgravity.fast._core")
else:
    from dqgravity.fast import _core

try:
    from dqgravity.fast.plan import make_plan
except ImportError:  # the layout before dqgravity.fast.plan
    from dqgravity import _kernels

    def make_plan(model: Any, body: Any = None, g0: Any = None) -> NDArray[np.float64]:
        return _kernels.make_plan(
            model.joint_neutral,
            model.joint_axis,
            model.joint_pitch,
            model.joint_parent,
            model.joint_type,
            model.body_centroid if body is None else body,
            g0,
        )


try:
    from dqgravity.reference import passes as reference_passes
except ImportError:  # the layouts before dqgravity.reference.passes
    try:
        from dqgravity.reference.gravity import passes as reference_passes
    except ImportError:
        from dqgravity._algorithms import reference_passes

Array = NDArray[np.float64]

#: Agreement with the reference, relative to the largest magnitude compared (at least 1).
RTOL = 1e-12

KINDS = ("revolute", "continuous", "prismatic", "helical", "fixed")

G = (0.0, 0.0, -9.81)


def assert_close(fast: Array, reference: Array, what: str) -> None:
    assert fast.shape == reference.shape, (what, fast.shape, reference.shape)
    scale = max(1.0, float(np.max(np.abs(reference), initial=0.0)))
    error = float(np.max(np.abs(fast - reference), initial=0.0))
    assert error <= RTOL * scale, f"{what}: differs by {error:.3g} (scale {scale:.3g})"


def random_tree(
    rng: np.random.Generator, links: int, kinds: tuple[str, ...] = KINDS, chain: float = 0.0
) -> dqg.Model:
    """Each new link hangs from a random earlier one (so the tree branches) by a random kind;
    with probability ``chain``, from the link just before it (runs of a serial chain)."""
    b = dqg.Builder("random")
    b.add_link("base", mass=float(rng.uniform(0, 2)), com=rng.normal(size=3) * 0.1)
    names = ["base"]
    for k in range(1, links):
        name = f"link{k}"
        mass = 0.0 if rng.random() < 0.15 else float(rng.uniform(0.1, 5.0))
        b.add_link(name, mass=mass, com=rng.normal(size=3) * 0.2)
        b.add_joint(
            f"j{k}",
            names[-1] if rng.random() < chain else names[int(rng.integers(0, len(names)))],
            name,
            kinds[int(rng.integers(0, len(kinds)))],
            xyz=rng.normal(size=3) * 0.3,
            rpy=rng.uniform(-np.pi, np.pi, size=3),
            axis=rng.normal(size=3),
            pitch=float(rng.normal() * 0.05),
        )
        names.append(name)
    return b.build()


def random_q(rng: np.random.Generator, model: dqg.Model, shape: tuple[int, ...]) -> Array:
    """Rotations in (-2 pi, 2 pi), slides in (-1, 1) m."""
    q = rng.uniform(-2 * np.pi, 2 * np.pi, size=(*shape, model.n))
    slides = np.asarray(model.joint_type) == dqg.JOINT_PRISMATIC
    q[..., slides] = rng.uniform(-1, 1, size=q[..., slides].shape)
    return q


def gravity(plan: Array, g0: Array, q: Array, threads: int = 1) -> tuple[Array, int]:
    out = np.full(q.shape, np.nan)
    bad = _core.gravity(plan, g0, q, out, threads)
    return out, bad


@pytest.fixture(scope="module")
def ur5() -> dqg.Model:
    return dqg.load("ur5")


@pytest.fixture(scope="module")
def ur5_plan(ur5: dqg.Model) -> Array:
    return make_plan(ur5, g0=np.array(G))


def test_constants() -> None:
    assert _core.PLAN_COLUMNS == PLAN_COLUMNS == 24
    assert _core.LANES == 8
    assert _core.PARALLEL_MIN_WORK == 6000
    assert _core.simd_target() in ("avx512f", "avx2", "default", "none")
    assert _core.THREADING in ("posix", "win32", "none")


def test_plan_layout_is_the_one_the_core_reads() -> None:
    """Every column the C side reads (its DQG_COL_* offsets and the widths of the packed
    fields) is where dqgravity.fast.plan.PLAN_LAYOUT puts it, and the columns tile a row."""
    assert _core.PLAN_LAYOUT == {k: (c.start, c.stop) for k, c in PLAN_LAYOUT.items()}
    spans = sorted((c.start, c.stop) for c in PLAN_LAYOUT.values())
    assert [a for a, _ in spans[1:]] == [b for _, b in spans[:-1]]
    assert spans[0][0] == 0 and spans[-1][1] == PLAN_COLUMNS


def test_plan_carries_the_joint_rule(ur5: dqg.Model) -> None:
    """The plan's turn and slide columns are joint_rates' weights, for every joint type."""
    robot = random_tree(np.random.default_rng(5), 40)
    assert {0, 1, 2} <= set(robot.joint_type.tolist())  # every type
    for model in (ur5, robot):
        plan = make_plan(model)
        turn, slide = joint_rates(model.joint_type, model.joint_pitch)
        assert np.array_equal(plan[:-1, PLAN_LAYOUT["turn"]][:, 0], turn)
        assert np.array_equal(plan[:-1, PLAN_LAYOUT["slide"]][:, 0], slide)
        assert np.array_equal(plan[:-1, PLAN_LAYOUT["parent"]][:, 0], model.joint_parent)


@pytest.mark.parametrize("rows", [None, 0, 1, 7, 8, 9, 17, 1000])
def test_ur5_against_reference(ur5: dqg.Model, ur5_plan: Array, rows: int | None) -> None:
    rng = np.random.default_rng(rows or 0)
    q = random_q(rng, ur5, () if rows is None else (rows,))
    out, bad = gravity(ur5_plan, np.array(G), q)
    assert bad == 0
    assert_close(out, reference_passes(ur5, q, gravity=G)[0], f"ur5 {q.shape}")


def test_ur5_table_iv(ur5_plan: Array) -> None:
    """The paper's Table IV torques, from the extension alone."""
    out, _ = gravity(ur5_plan, np.array(G), 0.1 * np.arange(1.0, 7.0))
    np.testing.assert_allclose(out, [0.0, -6.29883, -1.28212, -0.27943, 0.089465, 0.0], atol=5e-6)


@pytest.mark.parametrize("seed", range(10))
def test_random_trees_against_reference(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    model = random_tree(rng, links=int(rng.integers(2, 16)))
    g = tuple(float(x) for x in rng.normal(size=3) * 5)
    plan = make_plan(model)
    for shape in [(), (1,), (9,), (17,), (40,)]:
        q = random_q(rng, model, shape)
        out, bad = gravity(plan, np.array(g), q)
        assert bad == 0
        assert_close(out, reference_passes(model, q, gravity=g)[0], f"tree {seed} {shape}")


@pytest.mark.parametrize("kind", ["revolute", "continuous", "prismatic", "helical"])
def test_trees_of_one_kind(kind: str) -> None:
    rng = np.random.default_rng(7)
    model = random_tree(rng, links=12, kinds=(kind, "fixed"))
    q = random_q(rng, model, (11,))
    out, _ = gravity(make_plan(model), np.array(G), q)
    assert_close(out, reference_passes(model, q, gravity=G)[0], kind)


@pytest.mark.parametrize("seed", range(4))
def test_passes_against_reference(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    model = random_tree(rng, links=int(rng.integers(2, 16)))
    g = tuple(float(x) for x in rng.normal(size=3) * 5)
    for rows in (0, 1, 9):
        q = random_q(rng, model, (rows,))
        out = np.empty(q.shape)
        centroids = np.empty((*q.shape, 4))
        local = np.empty((*q.shape, 3))
        bad = _core.passes(make_plan(model), np.array(g), q, out, centroids, local)
        assert bad == 0
        efforts, a, gi = reference_passes(model, q, gravity=g)
        assert_close(out, efforts, "efforts")
        assert_close(centroids, a, "centroids")
        assert_close(local, gi, "local gravity")
        assert np.array_equal(out, gravity(make_plan(model), np.array(g), q)[0])


def test_lanes_and_threads_equal_single_configurations() -> None:
    """Interleaved rows and threaded blocks give exactly the row-by-row results."""
    rng = np.random.default_rng(3)
    model = random_tree(rng, links=14)
    plan = make_plan(model)
    g0 = np.array(G)
    rows = _core.PARALLEL_MIN_WORK // model.n + 2 * _core.LANES + 3
    assert rows * model.n >= _core.PARALLEL_MIN_WORK
    q = random_q(rng, model, (rows,))
    single = np.array([gravity(plan, g0, row)[0] for row in q])
    one, bad1 = gravity(plan, g0, q, threads=1)
    two, bad2 = gravity(plan, g0, q, threads=2)
    assert bad1 == bad2 == 0
    assert np.array_equal(one, single)
    assert np.array_equal(two, single)
    assert_close(two, reference_passes(model, q, gravity=G)[0], "threaded batch")


@pytest.mark.parametrize("joints", [15, 16, 17, 63, 64, 65, 255, 256, 257, 600])
def test_trees_around_the_thresholds(joints: int) -> None:
    """Around the sizes where the single-configuration passes change their ways (cos and sin
    in vectors from 16 joints, in blocks of 256 joints; stack scratch up to 64), trees made
    mostly of serial runs (a child right after its parent takes g_i and A_i over in
    registers) and branching at random, with every moving joint kind: efforts, centroids
    and local gravity as the reference's, and the interleaved rows exactly as the single
    ones."""
    rng = np.random.default_rng(joints)
    moving = tuple(kind for kind in KINDS if kind != "fixed")
    model = random_tree(rng, links=joints + 1, kinds=moving, chain=0.7)
    assert model.n == joints
    g = tuple(float(x) for x in rng.normal(size=3) * 5)
    plan = make_plan(model)
    q = random_q(rng, model, (_core.LANES + 1,))
    q[1, ::5] *= 1e3  # far angles: the C library's sin and cos
    out = np.empty(q.shape)
    centroids = np.empty((*q.shape, 4))
    local = np.empty((*q.shape, 3))
    assert _core.passes(plan, np.array(g), q, out, centroids, local) == 0
    efforts, a, gi = reference_passes(model, q, gravity=g)
    assert_close(out, efforts, f"efforts, {joints} joints")
    assert_close(centroids, a, f"centroids, {joints} joints")
    assert_close(local, gi, f"local gravity, {joints} joints")
    lanes, bad = gravity(plan, np.array(g), q)
    assert bad == 0
    assert np.array_equal(lanes, out)
    assert np.array_equal(lanes[0], gravity(plan, np.array(g), q[0])[0])


def test_big_batch_threads(ur5: dqg.Model, ur5_plan: Array) -> None:
    q = random_q(np.random.default_rng(5), ur5, (20_000,))
    reference = reference_passes(ur5, q, gravity=G)[0]
    for threads in (1, 2, 3):
        out, bad = gravity(ur5_plan, np.array(G), q, threads)
        assert bad == 0
        assert_close(out, reference, f"threads={threads}")


def test_big_model_single_configuration() -> None:
    """Above the stack scratch (64 joints) and the interleaving limit (1024 joints)."""
    b = dqg.Builder("chain")
    b.add_link("link0", mass=1.0, com=(0.0, 0.0, 0.05))
    for i in range(1, 1100):
        b.add_link(f"link{i}", mass=0.01, com=(0.0, 0.0, 0.05))
        axis = (0.0, 1.0, 0.0) if i % 2 else (1.0, 0.0, 0.0)
        b.add_joint(f"j{i}", f"link{i - 1}", f"link{i}", xyz=(0.0, 0.0, 0.1), axis=axis)
    model = b.build()
    rng = np.random.default_rng(1)
    plan = make_plan(model)
    for shape in [(), (9,)]:
        q = rng.uniform(-0.1, 0.1, size=(*shape, model.n))
        out, _ = gravity(plan, np.array(G), q)
        assert_close(out, reference_passes(model, q, gravity=G)[0], f"chain {shape}")


def test_non_finite_entries_are_counted(ur5: dqg.Model, ur5_plan: Array) -> None:
    rng = np.random.default_rng(9)
    for rows, threads in [(1, 1), (9, 1), (17, 1), (1500, 2)]:
        q = random_q(rng, ur5, (rows,))
        bad_rows = rng.choice(rows, size=min(rows, 3), replace=False)
        q[bad_rows[0], 0] = np.nan
        if len(bad_rows) > 1:
            q[bad_rows[1], 2:4] = np.inf
            q[bad_rows[2], 5] = -np.inf
        expected = int(np.sum(~np.isfinite(q)))
        out, bad = gravity(ur5_plan, np.array(G), q, threads)
        assert bad == expected
        good = np.all(np.isfinite(q), axis=1)
        assert_close(out[good], reference_passes(ur5, q[good], gravity=G)[0], "finite rows")
    out, bad = gravity(ur5_plan, np.array(G), np.full(ur5.n, np.nan))
    assert bad == ur5.n


def test_far_angles(ur5: dqg.Model, ur5_plan: Array) -> None:
    """|q / 2| >= 1e5 takes the C library's sin and cos, in the single and interleaved paths."""
    q = random_q(np.random.default_rng(4), ur5, (9,))
    q[::2, 1] = 3e5
    q[1::3, 3] = -1e7
    for qs in (q, q[0]):
        out, bad = gravity(ur5_plan, np.array(G), qs)
        assert bad == 0
        assert_close(out, reference_passes(ur5, qs, gravity=G)[0], "far angles")


def test_out_may_be_q(ur5: dqg.Model, ur5_plan: Array) -> None:
    rng = np.random.default_rng(11)
    for shape in [(), (9,), (2000,)]:
        q = random_q(rng, ur5, shape)
        expected, _ = gravity(ur5_plan, np.array(G), q, 2)
        assert _core.gravity(ur5_plan, np.array(G), q, q, 2) == 0
        assert np.array_equal(q, expected)


def test_n_zero() -> None:
    plan = np.zeros((1, 24))
    assert _core.gravity(plan, np.zeros(3), np.zeros(0), np.zeros(0), 1) == 0
    assert _core.gravity(plan, np.zeros(3), np.zeros((5, 0)), np.zeros((5, 0)), 2) == 0


# --- bad buffers -----------------------------------------------------------------------


def _call(plan: Any, g0: Any, q: Any, out: Any, threads: Any = 1) -> int:
    return int(_core.gravity(plan, g0, q, out, threads))


def _readonly(shape: tuple[int, ...]) -> Array:
    a = np.empty(shape)
    a.setflags(write=False)
    return a


_N = 6  # the UR5's joints
_G0 = np.array(G)

#: gravity() calls that must raise TypeError: wrong type, element type or layout
TYPE_ERRORS: dict[str, Callable[[Array], object]] = {
    "q float32": lambda p: _call(p, _G0, np.zeros(_N, np.float32), np.empty(_N)),
    "q int64": lambda p: _call(p, _G0, np.zeros(_N, np.int64), np.empty(_N)),
    "out float32": lambda p: _call(p, _G0, np.zeros(_N), np.empty(_N, np.float32)),
    "q list": lambda p: _call(p, _G0, [0.0] * _N, np.empty(_N)),
    "q strided": lambda p: _call(p, _G0, np.zeros((3, 2 * _N))[:, ::2], np.empty((3, _N))),
    "q transposed": lambda p: _call(p, _G0, np.zeros((_N, 3)).T, np.empty((3, _N))),
    "out transposed": lambda p: _call(p, _G0, np.zeros((3, _N)), np.empty((_N, 3)).T),
    "plan float32": lambda p: _call(p.astype(np.float32), _G0, np.zeros(_N), np.empty(_N)),
    "plan fortran": lambda p: _call(np.asfortranarray(p), _G0, np.zeros(_N), np.empty(_N)),
    "g0 int64": lambda p: _call(p, np.zeros(3, np.int64), np.zeros(_N), np.empty(_N)),
    "threads float": lambda p: _call(p, _G0, np.zeros(_N), np.empty(_N), 1.5),
    "four arguments": lambda p: _core.gravity(p, _G0, np.zeros(_N), np.empty(_N)),
}

#: gravity() calls that must raise ValueError: wrong shape, read-only or overlapping out
VALUE_ERRORS: dict[str, Callable[[Array], object]] = {
    "q too long": lambda p: _call(p, _G0, np.zeros(_N + 1), np.empty(_N + 1)),
    "rows too short": lambda p: _call(p, _G0, np.zeros((2, _N - 1)), np.empty((2, _N - 1))),
    "q 3-d": lambda p: _call(p, _G0, np.zeros((2, 2, _N)), np.empty((2, 2, _N))),
    "out other shape": lambda p: _call(p, _G0, np.zeros(_N), np.empty((1, _N))),
    "out read-only": lambda p: _call(p, _G0, np.zeros(_N), _readonly((_N,))),
    "out overlaps q": lambda p: (lambda b: _call(p, _G0, b[:_N], b[1:]))(np.zeros(_N + 1)),
    "out overlaps plan": lambda p: (lambda c: _call(c, _G0, np.zeros(_N), c[1, :_N]))(p.copy()),
    "out overlaps g0": lambda p: (lambda b: _call(p, b[:3], np.zeros(_N), b))(np.zeros(_N)),
    "g0 too long": lambda p: _call(p, np.zeros(4), np.zeros(_N), np.empty(_N)),
    "plan columns": lambda p: _call(np.zeros((_N + 1, 23)), _G0, np.zeros(_N), np.empty(_N)),
    "threads 0": lambda p: _call(p, _G0, np.zeros(_N), np.empty(_N), 0),
    "threads too many": lambda p: _call(p, _G0, np.zeros(_N), np.empty(_N), 10**4),
}


@pytest.mark.parametrize("case", sorted(TYPE_ERRORS))
def test_bad_buffers_raise_type_error(ur5_plan: Array, case: str) -> None:
    with pytest.raises(TypeError):
        TYPE_ERRORS[case](ur5_plan)


@pytest.mark.parametrize("case", sorted(VALUE_ERRORS))
def test_bad_buffers_raise_value_error(ur5_plan: Array, case: str) -> None:
    with pytest.raises(ValueError):
        VALUE_ERRORS[case](ur5_plan)


@pytest.mark.parametrize(
    ("column", "value"),
    [
        ("parent", 5.0),
        ("parent", 0.5),
        ("parent", np.nan),
        ("parent", -2.0),
        ("turn", np.nan),
        ("turn", np.inf),
        ("slide", np.nan),
        ("slide", -np.inf),
    ],
)
def test_bad_plans_raise(ur5_plan: Array, column: str, value: float) -> None:
    plan = ur5_plan.copy()
    plan[3, PLAN_LAYOUT[column]] = value
    with pytest.raises(ValueError, match="plan row 3"):
        _call(plan, np.array(G), np.zeros(6), np.empty(6))
    with pytest.raises(ValueError, match="plan row 3"):
        _core.Kernel()._set_plan(plan)
    with pytest.raises(ValueError, match="plan row 3"):
        _core.Plan(plan)


def test_passes_bad_buffers_raise(ur5_plan: Array) -> None:
    n = ur5_plan.shape[0] - 1
    g0 = np.array(G)
    q = np.zeros((4, n))

    def run(out: Any = None, a: Any = None, g: Any = None, q: Any = q) -> int:
        out = np.empty((4, n)) if out is None else out
        a = np.empty((4, n, 4)) if a is None else a
        g = np.empty((4, n, 3)) if g is None else g
        return int(_core.passes(ur5_plan, g0, q, out, a, g))

    assert run(out=q) == 0  # out is q: allowed
    with pytest.raises(TypeError):
        run(a=np.empty((4, n, 4), dtype=np.float32))
    with pytest.raises(TypeError):
        run(q=np.zeros((n, 4)).T)
    with pytest.raises(ValueError):
        run(q=np.zeros(n))
    with pytest.raises(ValueError):
        run(a=np.empty((4, n, 3)))
    with pytest.raises(ValueError):
        run(g=np.empty((3, n, 3)))
    shared = np.empty(4 * n * 7)
    with pytest.raises(ValueError, match="overlaps"):
        run(a=shared[: 16 * n].reshape(4, n, 4), g=shared[4 * n : 16 * n].reshape(4, n, 3))
    rows = np.zeros(5 * n)
    with pytest.raises(ValueError, match="overlaps"):
        run(q=rows[: 4 * n].reshape(4, n), out=rows[n:].reshape(4, n))
    readonly = np.empty((4, n, 3))
    readonly.setflags(write=False)
    with pytest.raises(ValueError, match="read-only"):
        run(g=readonly)


# --- Plan ------------------------------------------------------------------------------


def test_plan_is_a_checked_immutable_copy(ur5_plan: Array) -> None:
    source = ur5_plan.copy()
    plan = _core.Plan(source)
    assert plan.n == 6
    view = np.asarray(plan)
    assert view.dtype == np.float64 and view.shape == (7, _core.PLAN_COLUMNS)
    assert np.array_equal(view, ur5_plan)
    source[0, 0] = 5.0  # a copy: later changes to the array are not seen
    assert np.array_equal(np.asarray(plan), ur5_plan)
    with pytest.raises(ValueError):  # read-only
        view[0, 0] = 1.0
    assert _core.Plan(plan) is plan  # a Plan already: no second copy
    kernel = _core.Kernel()
    kernel._set_plan(plan)
    assert kernel.plan is plan
    assert _core.Plan(np.zeros((1, 24))).n == 0


def test_plan_arguments(ur5_plan: Array) -> None:
    with pytest.raises(TypeError):
        _core.Plan()
    with pytest.raises(TypeError):
        _core.Plan(ur5_plan, None, None)
    with pytest.raises(ValueError, match=r"limits must have shape \(2, 6\)"):
        _core.Plan(ur5_plan, ur5_plan)
    with pytest.raises(TypeError):
        _core.Plan(plan=ur5_plan)
    with pytest.raises(TypeError):
        _core.Plan(ur5_plan.astype(np.float32))
    with pytest.raises(TypeError):
        _core.Plan(np.asfortranarray(ur5_plan))
    with pytest.raises(TypeError):
        _core.Plan(ur5_plan.tolist())
    with pytest.raises(ValueError):
        _core.Plan(np.zeros((7, 23)))
    with pytest.raises(ValueError):
        _core.Plan(np.zeros(24))
    with pytest.raises(ValueError):
        _core.Plan(np.zeros((0, 24)))


@pytest.mark.parametrize("seed", range(4))
def test_plan_object_equals_its_array(seed: int) -> None:
    """gravity() and passes() give exactly the same results for a Plan as for its array,
    single configurations, interleaved rows and threaded batches alike."""
    rng = np.random.default_rng(300 + seed)
    model = random_tree(rng, links=int(rng.integers(2, 16)))
    g0 = rng.normal(size=3) * 5
    array = make_plan(model, g0=g0)
    plan = _core.Plan(array)
    for shape, threads in [((), 1), ((1,), 1), ((9,), 1), ((17,), 1), ((900,), 2)]:
        q = random_q(rng, model, shape)
        a = np.full(q.shape, np.nan)
        b = np.full(q.shape, np.nan)
        assert _core.gravity(array, g0, q, a, threads) == 0
        assert _core.gravity(plan, g0, q, b, threads) == 0
        assert np.array_equal(a, b), shape
        assert_close(b, reference_passes(model, q, gravity=tuple(g0))[0], f"plan {shape}")
    q = random_q(rng, model, (9,))
    results = []
    for p in (array, plan):
        out = np.empty(q.shape)
        centroids = np.empty((*q.shape, 4))
        local = np.empty((*q.shape, 3))
        assert _core.passes(p, g0, q, out, centroids, local) == 0
        results.append((out, centroids, local))
    for x, y in zip(*results, strict=True):
        assert np.array_equal(x, y)
    q[3, 0] = np.nan  # the count, as for an array
    assert _core.gravity(plan, g0, q, np.empty(q.shape), 1) == 1


def test_plan_object_in_every_bad_buffer_case(ur5_plan: Array) -> None:
    """A Plan changes only how the plan is checked: every other bad argument still raises."""
    plan = _core.Plan(ur5_plan)
    for cases, error in [(TYPE_ERRORS, TypeError), (VALUE_ERRORS, ValueError)]:
        for case, call in cases.items():
            if "plan" in case:
                continue  # these make a bad plan array of their own
            with pytest.raises(error):
                call(plan)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="read-only"):  # a Plan's memory is not an out
        _call(plan, _G0, np.zeros(7 * 24), np.asarray(plan).reshape(-1))


def test_kernel_plan_feeds_gravity(ur5: dqg.Model, ur5_plan: Array) -> None:
    kernel = Recording(ur5_plan)
    plan = kernel.plan
    assert isinstance(plan, _core.Plan)
    q = random_q(np.random.default_rng(16), ur5, (9,))
    out = np.empty(q.shape)
    assert _core.gravity(plan, np.array(G), q, out, 1) == 0
    assert np.array_equal(out, kernel(q, np.empty(q.shape)))


# --- Kernel ----------------------------------------------------------------------------


class Recording(_core.Kernel):
    """A kernel whose careful path records its arguments."""

    __slots__ = ("calls",)

    def __init__(self, plan: Array) -> None:
        self.calls: list[tuple[Any, Any]] = []
        self._set_plan(plan)

    def _general(self, q: Any, out: Any) -> str:
        self.calls.append((q, out))
        return "general"


def test_kernel_fast_path_returns_out(ur5: dqg.Model, ur5_plan: Array) -> None:
    kernel = Recording(ur5_plan)
    rng = np.random.default_rng(12)
    for shape in [(), (1,), (9,), (1000,)]:
        q = random_q(rng, ur5, shape)
        out = np.empty(q.shape)
        assert kernel(q, out) is out
        assert kernel(q, out=out) is out
        assert kernel(q=q, out=out) is out
        assert_close(out, reference_passes(ur5, q, gravity=G)[0], f"kernel {shape}")
    assert kernel(q, q) is q  # out is q: the fast path too
    assert kernel.calls == []


def test_kernel_fast_path_for_other_buffers(ur5: dqg.Model, ur5_plan: Array) -> None:
    """Two plain ndarrays are checked directly; other buffers (a subclass, a memoryview)
    through the buffer protocol, as fast and as exact. An array misaligned for doubles
    never reaches the passes: it goes to _general."""
    kernel = Recording(ur5_plan)
    rng = np.random.default_rng(18)
    q = random_q(rng, ur5, (9,))
    expected = kernel(q, np.empty(q.shape)).copy()

    def unaligned(shape: tuple[int, ...]) -> Array:
        raw = np.zeros(int(np.prod(shape)) * 8 + 1, np.uint8)
        return raw[1:].view(np.float64).reshape(shape)

    pairs: list[tuple[Any, Any]] = [
        (q, np.empty(q.shape).view(_Sub)),
        (q.view(_Sub), np.empty(q.shape)),
        (memoryview(q), memoryview(np.empty(q.shape))),
    ]
    for k, (qq, oo) in enumerate(pairs):
        assert kernel(qq, oo) is oo, k
        assert np.array_equal(np.asarray(oo), expected), k
    assert kernel.calls == []
    misaligned = [(q, unaligned(q.shape)), (unaligned(q.shape), np.empty(q.shape))]
    misaligned[1][0][...] = q
    assert not misaligned[0][1].flags.aligned
    for qq, oo in misaligned:
        for found in (kernel(qq, oo), kernel(memoryview(qq), memoryview(oo))):
            assert found == "general"
    assert len(kernel.calls) == 4


def test_kernel_falls_back_for_every_bad_case(ur5_plan: Array) -> None:
    n = ur5_plan.shape[0] - 1
    kernel = Recording(ur5_plan)
    q = np.zeros(n)
    out = np.empty(n)
    readonly = np.empty(n)
    readonly.setflags(write=False)
    shared = np.zeros(n + 1)
    nan_q = np.zeros(n)
    nan_q[2] = np.nan
    inf_batch = np.zeros((9, n))
    inf_batch[8, 0] = np.inf
    cases: list[tuple[Any, Any]] = [
        (q.tolist(), out),
        (q, out.tolist()),
        (q.astype(np.float32), out),
        (q, out.astype(np.float32)),
        (q.astype(np.int64), out),
        (np.zeros((n, 2)).T, np.empty((2, n))),
        (q, readonly),
        (q, np.empty(n + 1)),
        (q, np.empty((1, n))),
        (np.zeros((1, n)), out),
        (np.zeros((2, n)), np.empty((3, n))),
        (q, np.empty(n, ">f8")),
        (q, np.empty(2 * n)[::2]),
        (np.zeros(n + 1), np.empty(n + 1)),
        (np.zeros((2, 2, n)), np.empty((2, 2, n))),
        (np.float64(1.0), np.float64(1.0)),
        (shared[:n], shared[1:]),
        (nan_q, out),
        (inf_batch, np.empty((9, n))),
        ("abc", out),
    ]
    for k, (qq, oo) in enumerate(cases):
        assert kernel(qq, oo) == "general", k
        assert len(kernel.calls) == k + 1 and kernel.calls[-1][0] is qq, k
        assert kernel.calls[-1][1] is oo, k
    assert kernel(nan_q) == "general" and kernel.calls[-1] == (nan_q, None)
    fresh = Recording.__new__(Recording)  # no plan set
    fresh.calls = []
    assert fresh(q, out) == "general"
    assert fresh(q) == "general" and fresh.calls[-1] == (q, None)


def test_kernel_without_out_allocates(ur5: dqg.Model, ur5_plan: Array) -> None:
    """kernel(q): a new C-contiguous float64 array of q's shape, equal to the reference and
    to kernel(q, out) bit for bit, without _general."""
    kernel = Recording(ur5_plan)
    kernel._set_threads(2)
    rng = np.random.default_rng(17)
    for shape in [(), (1,), (7,), (9,), (1000,), (0,)]:
        q = random_q(rng, ur5, shape)
        before = q.copy()
        expected = kernel(q, np.empty(q.shape))
        for result in (kernel(q), kernel(q, None), kernel(q, out=None), kernel(q=q)):
            assert type(result) is np.ndarray
            assert result.dtype == np.float64 and result.shape == q.shape
            assert result.flags.c_contiguous and result.flags.writeable
            assert result.flags.owndata and result.base is None
            assert not np.shares_memory(result, q)
            assert np.array_equal(result, expected)
        assert_close(kernel(q), reference_passes(ur5, q, gravity=G)[0], f"kernel(q) {shape}")
        assert np.array_equal(q, before)
        assert kernel(q) is not kernel(q)
    readonly = random_q(rng, ur5, ())
    readonly.setflags(write=False)  # q is only read: a read-only q takes the fast path
    assert np.array_equal(kernel(readonly), kernel(readonly, np.empty(6)))
    assert kernel.calls == []


def test_kernel_without_out_references(ur5_plan: Array) -> None:
    """Neither the fast path nor the NaN fallback leaks a reference to q or the result."""
    kernel = Recording(ur5_plan)
    q = np.zeros(6)
    nan_q = np.full(6, np.nan)
    counts = (sys.getrefcount(q), sys.getrefcount(nan_q))
    for _ in range(100):
        result = kernel(q)
        assert sys.getrefcount(result) == 2  # the name and getrefcount's argument
        kernel(nan_q)
        kernel.calls.clear()
    assert (sys.getrefcount(q), sys.getrefcount(nan_q)) == counts


class _Sub(np.ndarray):
    pass


def test_kernel_without_out_falls_back(ur5_plan: Array) -> None:
    """Every q the allocating path does not take reaches _general(q, None) unchanged."""
    n = ur5_plan.shape[0] - 1
    kernel = Recording(ur5_plan)
    unaligned = np.frombuffer(bytes(8 * n + 1), dtype=np.float64, offset=1, count=n)
    nan_q = np.zeros(n)
    nan_q[2] = np.nan
    inf_batch = np.zeros((17, n))  # lanes and the single-row tail
    inf_batch[16, 0] = np.inf
    big = np.zeros((1500, n))  # released GIL
    big[700, 3] = -np.inf
    cases: list[Any] = [
        [0.0] * n,
        tuple([0.0] * n),
        np.zeros(n, np.float32),
        np.zeros(n, np.int64),
        np.zeros(n, ">f8"),  # not the native byte order
        unaligned,
        np.zeros((3, 2 * n))[:, ::2],
        np.zeros((n, 3)).T,
        np.zeros(n + 1),
        np.zeros((2, n - 1)),
        np.zeros((2, 2, n)),
        np.zeros(()),
        np.float64(1.0),
        np.zeros(n).view(_Sub),  # a subclass: _general decides what to return
        memoryview(np.zeros(n)),
        "abc",
        nan_q,
        inf_batch,
        big,
    ]
    assert not unaligned.flags.aligned
    for k, q in enumerate(cases):
        assert kernel(q) == "general", k
        assert len(kernel.calls) == k + 1, k
        assert kernel.calls[-1][0] is q and kernel.calls[-1][1] is None, k
    with pytest.raises(TypeError, match="float64"):  # Kernel's own _general, no plan
        _core.Kernel()(np.zeros(n))
    plain = _core.Kernel()
    plain._set_plan(ur5_plan)
    with pytest.raises(TypeError, match="float64"):
        plain(nan_q)


def test_kernel_arguments() -> None:
    kernel = _core.Kernel()
    with pytest.raises(TypeError):
        kernel()
    with pytest.raises(TypeError):
        kernel(np.zeros(1), np.zeros(1), np.zeros(1))
    with pytest.raises(TypeError):
        kernel(np.zeros(1), bogus=1)
    with pytest.raises(TypeError):
        kernel(np.zeros(1), q=np.zeros(1))
    with pytest.raises(TypeError):
        _core.Kernel(1)
    with pytest.raises(TypeError, match="float64"):  # Kernel's own _general
        kernel(np.zeros(1))
    with pytest.raises(ValueError):
        kernel._set_threads(0)
    kernel._set_threads(2)
    assert kernel.threads == 2
    assert kernel.plan is None


def test_kernel_plan_swap(ur5: dqg.Model) -> None:
    first = make_plan(ur5, g0=np.array(G))
    second = make_plan(ur5, g0=np.array([1.0, 2.0, -3.0]))
    kernel = Recording(first)
    q = random_q(np.random.default_rng(13), ur5, ())
    a = kernel(q, np.empty(ur5.n)).copy()
    kernel._set_plan(second)
    b = kernel(q, np.empty(ur5.n))
    assert_close(a, reference_passes(ur5, q, gravity=G)[0], "first plan")
    assert_close(b, reference_passes(ur5, q, gravity=(1.0, 2.0, -3.0))[0], "second plan")
    assert np.array_equal(np.asarray(kernel.plan), second)
    second[-1, 0:3] = 0.0  # the kernel keeps a copy: later changes are not seen
    assert np.array_equal(kernel(q, np.empty(ur5.n)), b)
    with pytest.raises(ValueError):  # the copy is read-only
        np.asarray(kernel.plan)[0, 0] = 1.0


def test_kernel_threads_with_their_own_out(ur5: dqg.Model) -> None:
    """Several threads call one kernel, each with its own out or none, while its plan is
    swapped."""
    plans = [make_plan(ur5, g0=np.array(G)), make_plan(ur5, g0=np.array([0.0, 9.81, 0.0]))]
    kernel = Recording(plans[0])
    kernel._set_threads(2)
    rng = np.random.default_rng(14)
    batches = [random_q(rng, ur5, shape) for shape in [(), (9,), (1200,), (1,)]]
    expected = [[gravity(plan, plan[-1, :3].copy(), q, 1)[0] for plan in plans] for q in batches]
    errors: list[str] = []
    stop = threading.Event()

    def work(k: int) -> None:
        q = batches[k % len(batches)]
        out = np.empty(q.shape)
        for _ in range(300):
            if k < 4:
                result = kernel(q, out)
                ok = result is out
            else:  # without out: a new array every call
                result = kernel(q)
                ok = result is not out and result.shape == q.shape
            if not ok or not any(np.array_equal(result, e) for e in expected[k % 4]):
                errors.append(f"thread {k}: wrong result")
                return

    def swap() -> None:
        k = 0
        while not stop.is_set():
            kernel._set_plan(plans[k % 2])
            k += 1

    swapper = threading.Thread(target=swap)
    swapper.start()
    workers = [threading.Thread(target=work, args=(k,)) for k in range(8)]
    for t in workers:
        t.start()
    for t in workers:
        t.join()
    stop.set()
    swapper.join()
    assert errors == []
    assert kernel.calls == []


def test_kernel_subclass_and_weakref(ur5_plan: Array) -> None:
    class Plain(_core.Kernel):
        pass

    for kernel in (_core.Kernel(), Recording(ur5_plan), Plain()):
        ref = weakref.ref(kernel)
        assert ref() is kernel
    plain = Plain()
    plain._set_plan(ur5_plan)
    plain.note = "subclasses without __slots__ get a __dict__"
    out = np.empty(6)
    assert plain(np.zeros(6), out) is out
    kernel = Recording(ur5_plan)
    ref = weakref.ref(kernel)
    del kernel
    assert ref() is None

    class Counting(_core.Kernel):
        __slots__ = ("count",)

        def __call__(self, q: Any, out: Any = None) -> Any:
            self.count = getattr(self, "count", 0) + 1
            return super().__call__(q, out)

    counting = Counting()
    counting._set_plan(ur5_plan)
    assert counting(np.zeros(6), out) is out and counting.count == 1


# --- sincos ----------------------------------------------------------------------------


def test_sincos_within_two_ulp() -> None:
    rng = np.random.default_rng(15)
    xs = np.concatenate(
        [
            rng.uniform(-1e5, 1e5, 20_000),
            rng.uniform(-10, 10, 20_000),
            [0.0, -0.0, 1e-300, -5e-324, 0.785398163397448, 99_999.99999999999],
        ]
    )
    for x in xs.tolist():
        s, c = _core.sincos(x)
        assert abs(s - math.sin(x)) <= 2 * math.ulp(math.sin(x)), x
        assert abs(c - math.cos(x)) <= 2 * math.ulp(math.cos(x)), x


def test_sincos_near_multiples_of_half_pi() -> None:
    """The three-part reduction drops pi/2's bits past 119: near k pi/2 (where sin or cos is
    tiny) the error is up to |k| 8.5e-32 absolute, many ulp of a tiny result but far below
    anything a torque could show."""
    for k in range(-63_000, 63_000, 997):
        x = k * (math.pi / 2)
        s, c = _core.sincos(x)
        assert abs(s - math.sin(x)) <= 1e-26 + 2 * math.ulp(math.sin(x)), x
        assert abs(c - math.cos(x)) <= 1e-26 + 2 * math.ulp(math.cos(x)), x


def test_sincos_falls_back_outside_the_range() -> None:
    for x in [1e5, -1e5, 1e5 + 1e-6, 3.3e6, -1e18, 1e300, 2.0**60]:
        assert _core.sincos(x) == (math.sin(x), math.cos(x)), x
    for x in [math.inf, -math.inf, math.nan]:
        s, c = _core.sincos(x)
        assert math.isnan(s) and math.isnan(c)
