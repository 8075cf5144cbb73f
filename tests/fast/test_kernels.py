"""The fast path (the C core behind the public calls and ``Model.compile``) against the
NumPy reference.

The reference (``dqgravity.reference.gravity``) multiplies dual quaternions
literally; the C core expands the products by hand. Every model here, from every loader,
must agree to 1e-12 (relative), and the compiled kernel must follow its gravity, base
orientation and payload when they change after compilation.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.fast.core import core as _core
from dqgravity.reference import gravity as reference

from .._trees import random_tree
from ..conftest import (
    ROBOTS,
    URDFS,
    assert_close,
    assert_fast_equals_reference,
    random_pose,
    random_q,
)


def test_equals_the_reference(checked_model: tuple[dqg.Model, np.random.Generator]) -> None:
    assert_fast_equals_reference(*checked_model)


def test_builtin_ur5_table_iv(ur5: dqg.Model) -> None:
    """The kernel alone (no reference) reproduces the paper's Table IV torques."""
    q = 0.1 * np.arange(1, 7)
    expected = [0.0, -6.29883, -1.28212, -0.27943, 0.089465, 0.0]
    np.testing.assert_allclose(ur5.compile()(q), expected, atol=5e-6)


def test_denavit_hartenberg_model() -> None:
    rng = np.random.default_rng(3)
    rows = [
        {
            "d": float(rng.uniform(0, 0.3)),
            "theta": float(rng.uniform(-1, 1)),
            "a": float(rng.uniform(0, 0.4)),
            "alpha": float(rng.uniform(-2, 2)),
            "mass": float(rng.uniform(0.5, 4)),
            "com": rng.normal(size=3) * 0.1,
            "joint": "prismatic" if i == 2 else "revolute",
        }
        for i in range(6)
    ]
    for convention in ("standard", "modified"):
        assert_fast_equals_reference(dqg.from_dh(rows, convention), rng, shapes=((), (3,)))


@pytest.mark.usefixtures("mujoco")
def test_mjcf_model(tmp_path: Path) -> None:
    path = tmp_path / "arm.xml"
    path.write_text(
        """<mujoco><worldbody><body name="a" pos="0 0 0.1">
        <joint name="j1" type="hinge" axis="0 0 1"/><geom size="0.05" mass="2"/>
        <body name="b" pos="0.2 0 0" euler="0.3 0.2 0.1">
          <joint name="j2" type="slide" axis="1 0 0"/><geom size="0.04" pos="0.1 0 0" mass="1"/>
          <body name="c" pos="0 0.1 0"><joint name="j3" type="hinge" axis="0 1 1"/>
            <geom size="0.03" pos="0 0 0.1" mass="0.5"/></body>
          <body name="d" pos="0 -0.1 0"><joint name="j4" type="hinge" axis="1 0 0"/>
            <geom size="0.03" pos="0 0.1 0" mass="0.7"/></body>
        </body></body></worldbody></mujoco>"""
    )
    assert_fast_equals_reference(dqg.load(path), np.random.default_rng(4))


@pytest.mark.slow
@pytest.mark.skipif(not URDFS, reason="example-robot-data is not installed (extra 'test')")
def test_every_example_robot_data_urdf() -> None:
    """Every URDF the loader accepts (the others are the loader tests' business)."""
    rng = np.random.default_rng(5)
    assert ROBOTS is not None
    checked = 0
    for name in URDFS:
        try:
            model = dqg.load(ROBOTS / name)
        except dqg.DQGravityError:
            continue
        if model.n == 0:
            continue
        assert_fast_equals_reference(model, rng, shapes=((), (2, 3)))
        checked += 1
    assert checked >= 40, checked


def test_compiled_follows_changes_after_compile(ur5: dqg.Model) -> None:
    rng = np.random.default_rng(6)
    kernel = ur5.compile()
    q = random_q(rng, ur5, (5,))
    assert_close(kernel(q), reference.gravity_torques(ur5, q), what="defaults")
    for _ in range(3):
        pose = random_pose(rng, ur5)
        kernel.gravity = pose["gravity"]
        kernel.base_orientation = pose["base_orientation"]
        kernel.payload = pose["payload"]
        assert_close(kernel(q), ur5.gravity_torques(q, **pose), what="setters")
        np.testing.assert_array_equal(kernel.gravity, pose["gravity"])
        assert kernel.payload == pose["payload"]
    pose = random_pose(rng, ur5)
    kernel.set(**pose)
    assert_close(kernel(q), reference.gravity_torques(ur5, q, **pose), what="set()")
    kernel.set(payload=None)
    expected = reference.gravity_torques(
        ur5, q, gravity=pose["gravity"], base_orientation=pose["base_orientation"]
    )
    assert_close(kernel(q), expected, what="payload removed, the rest kept")


def test_out_is_written_and_returned(ur5: dqg.Model) -> None:
    rng = np.random.default_rng(8)
    kernel = ur5.compile(gravity=(0.0, 9.81, 0.0))
    for shape in ((), (7,), (3000,)):  # the last runs the parallel kernel
        q = random_q(rng, ur5, shape)
        out = np.full(q.shape, np.nan)
        assert kernel(q, out=out) is out
        assert_close(out, reference.gravity_torques(ur5, q, gravity=(0, 9.81, 0)), what=str(shape))
        assert_close(kernel(q), out, what=f"{shape} without out")


def test_conversions_on_the_slow_path(ur5: dqg.Model) -> None:
    """Lists, strided views, read-only and float32 arrays are converted, not misread."""
    rng = np.random.default_rng(9)
    kernel = ur5.compile()
    q = random_q(rng, ur5, (4,))
    expected = reference.gravity_torques(ur5, q)
    assert_close(kernel(q.tolist()), expected, what="list")
    wide = np.zeros((4, 12))
    wide[:, ::2] = q
    assert_close(kernel(wide[:, ::2]), expected, what="strided")
    frozen = q.copy()
    frozen.setflags(write=False)
    assert_close(kernel(frozen, np.empty((4, 6))), expected, what="read-only q")
    assert_close(kernel(q[0].tolist(), np.empty(6)), expected[0], what="list with out")
    assert_close(kernel(q.astype(np.float32).astype(np.float64)), kernel(q.astype(np.float32)))


def test_bad_arguments_raise(ur5: dqg.Model) -> None:
    kernel = ur5.compile()
    with pytest.raises(dqg.InputError, match=r"q\[3\] is nan"):
        kernel(np.array([0, 0, 0, np.nan, 0, 0.0]), np.empty(6))
    with pytest.raises(dqg.InputError, match=r"q\[1, 2\] is inf"):
        q = np.zeros((2, 6))
        q[1, 2] = np.inf
        kernel(q)
    with pytest.raises(dqg.InputError, match=r"expected \(6,\) or \(N, 6\)"):
        kernel(np.zeros(5))
    with pytest.raises(dqg.InputError, match=r"out has shape \(5,\); it must be \(6,\)"):
        kernel(np.zeros(6), np.empty(5))
    with pytest.raises(dqg.InputError, match=r"out has shape \(3, 6\); it must be \(2, 6\)"):
        kernel(np.zeros((2, 6)), np.empty((3, 6)))
    frozen = np.empty(6)
    frozen.setflags(write=False)
    with pytest.raises(dqg.InputError, match="out is read-only"):
        kernel(np.zeros(6), frozen)
    with pytest.raises(dqg.InputError, match=r"q\[0, 4\] is nan"):
        ur5.gravity_torques(np.array([[0, 0, 0, 0, np.nan, 0.0]]))
    with pytest.raises(dqg.InputError, match=r"q has shape \(7,\), expected \(\.\.\., 6\)"):
        ur5.gravity_torques(np.zeros(7))


@pytest.mark.parametrize("dtype", [np.int64, np.bool_, np.float32, np.complex128])
def test_out_of_another_dtype_is_refused_not_cast(ur5: dqg.Model, dtype: type) -> None:
    kernel = ur5.compile()
    out = np.zeros(6, dtype=dtype)
    with pytest.raises(
        dqg.InputError, match=f"out has dtype {np.dtype(dtype)}; it must be float64"
    ):
        kernel(np.full(6, 0.3), out)
    assert not np.any(out)


def test_out_overlapping_q_is_refused_and_out_is_q_is_exact(ur5: dqg.Model) -> None:
    kernel = ur5.compile()
    rng = np.random.default_rng(11)
    q = random_q(rng, ur5, (4,))
    expected = reference.gravity_torques(ur5, q)
    buf = np.zeros(30)
    buf[:24] = q.reshape(-1)
    with pytest.raises(dqg.InputError, match="out overlaps q in memory"):
        kernel(buf[:24].reshape(4, 6), buf[3:27].reshape(4, 6))
    with pytest.raises(dqg.InputError, match="out overlaps q in memory"):
        kernel(buf[:6], buf[2:8])
    same = q.copy()
    assert kernel(same, same) is same
    assert_close(same, expected, what="out is q")
    one = q[1].copy()
    assert kernel(one, one) is one
    assert_close(one, expected[1], what="out is q, one configuration")


def test_strided_out_is_refused(ur5: dqg.Model) -> None:
    kernel = ur5.compile()
    strided_out = np.zeros((4, 12))[:, 1::2]
    with pytest.raises(dqg.InputError, match="out must be C-contiguous"):
        kernel(np.zeros((4, 6)), strided_out)


def test_compile_copies_the_payload(ur5: dqg.Model) -> None:
    """Changing the caller's dict after compile() changes neither what the kernel shows
    nor what it computes."""
    payload = {"flange": dqg.Centroid(2.0, (0, 0, 0.05))}
    kernel = ur5.compile(payload=payload)
    q = np.full(6, 0.4)
    before = kernel(q).copy()
    payload["flange"] = dqg.Centroid(9.0, (0, 0, 0.5))
    payload["link3"] = dqg.Centroid(1.0)
    assert set(kernel.payload or {}) == {"flange"}
    assert kernel.payload is not None and kernel.payload["flange"].mass == 2.0
    np.testing.assert_array_equal(kernel(q), before)
    shown = kernel.payload
    shown["link2"] = dqg.Centroid(5.0)
    np.testing.assert_array_equal(kernel(q), before)
    assert set(kernel.payload) == {"flange"}


def test_setters_validate_and_keep_the_old_values(ur5: dqg.Model) -> None:
    kernel = ur5.compile(gravity=(0, 0, -9.0))
    q = np.full(6, 0.3)
    before = kernel(q).copy()
    with pytest.raises(dqg.InputError, match=r"gravity must have shape \(3,\)"):
        kernel.gravity = (0.0, 1.0)
    with pytest.raises(dqg.InputError, match=r"gravity\[2\] is nan"):
        kernel.gravity = (0.0, 0.0, float("nan"))
    with pytest.raises(dqg.InputError, match=r"is not a unit quaternion: its norm is 2\.0"):
        kernel.base_orientation = (2.0, 0.0, 0.0, 0.0)
    with pytest.raises(dqg.InputError, match="unknown link 'gripper'"):
        kernel.payload = {"gripper": dqg.Centroid(1.0)}
    with pytest.raises(dqg.InputError, match="must be a Centroid"):
        kernel.payload = {"flange": 1.0}  # type: ignore[dict-item]
    with pytest.raises(dqg.InputError, match="payload must be a mapping or None"):
        kernel.set(payload="heavy")
    with pytest.raises(dqg.InputError, match=r"gravity must have shape \(3,\)"):
        kernel.set(gravity=(1.0,), payload={"flange": dqg.Centroid(5.0)})
    np.testing.assert_array_equal(kernel(q), before)
    assert kernel.payload is None
    with pytest.raises(ValueError, match="read-only"):
        kernel.gravity[0] = 1.0


def test_threads_with_their_own_out(ur5: dqg.Model) -> None:
    """One kernel, four threads, each with its own out: no scratch is shared."""
    rng = np.random.default_rng(10)
    kernel = ur5.compile(payload={"link3": dqg.Centroid(2.0, (0.1, 0, 0))})
    qs = random_q(rng, ur5, (4, 200))
    expected = [kernel(q) for q in qs]

    def work(t: int) -> float:
        out = np.empty(6)
        worst = 0.0
        for _ in range(5):
            for k, q in enumerate(qs[t]):
                kernel(q, out=out)
                worst = max(worst, float(np.max(np.abs(out - expected[t][k]))))
        return worst

    def batches(t: int) -> float:
        # big batches: each call splits its batch over the CPUs, several calls at once
        q = np.tile(qs[t], (10, 1))
        return float(np.max(np.abs(kernel(q) - np.tile(expected[t], (10, 1)))))

    with ThreadPoolExecutor(max_workers=4) as pool:
        assert max(pool.map(work, range(4))) == 0.0
        assert max(pool.map(batches, range(4))) == 0.0


_DISK_FREE_PROBE = """
import json, os, sys, numpy as np, dqgravity as dqg
robot = dqg.load("ur5")
q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
tau = robot.gravity_torques(q)
out = np.empty(6)
robot.compile()(q, out)
print(json.dumps({"fast": dqg.fast_path_available(), "tau": tau.tolist(), "out": out.tolist(),
                  "jit": sorted(m for m in ("numba", "llvmlite") if m in sys.modules)}))
"""


def test_a_fresh_process_with_no_cache_directory_runs_the_compiled_core(tmp_path: Path) -> None:
    """No JIT, no cache: a process whose home and cache directories do not exist and whose
    working directory cannot be written to computes with the C core and writes nothing."""
    work = tmp_path / "readonly"
    work.mkdir()
    env = dict(os.environ)
    env.update(
        HOME=str(tmp_path / "missing-home"),
        XDG_CACHE_HOME=str(tmp_path / "missing-cache"),
        PYTHONDONTWRITEBYTECODE="1",
    )
    env.pop("DQGRAVITY_NO_EXTENSION", None)
    work.chmod(0o500)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _DISK_FREE_PROBE],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=work,
            env=env,
        )
    finally:
        work.chmod(0o700)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    assert doc["fast"] is True and doc["jit"] == []
    expected = [0.0, -6.29883172, -1.28212049, -0.27943107, 0.08946496, 0.0]
    np.testing.assert_allclose(doc["tau"], expected, atol=5e-9)
    np.testing.assert_array_equal(doc["out"], doc["tau"])
    assert list(work.iterdir()) == []
    assert not (tmp_path / "missing-home").exists()
    assert not (tmp_path / "missing-cache").exists()


def test_sincos_matches_the_c_library() -> None:
    """The C core's sin and cos: within 2 ulp of ``math`` inside the range, NaN for
    non-finite arguments (and the C library's own values beyond the range)."""
    import math

    assert _core is not None

    rng = np.random.default_rng(3)
    k = np.arange(-400, 401)
    xs = np.concatenate(
        [
            rng.uniform(-10, 10, 20_000),
            rng.uniform(-_core.SINCOS_RANGE, _core.SINCOS_RANGE, 20_000),
            k * np.pi / 4,  # quadrant boundaries, where the reduction changes k
            np.nextafter(k * np.pi / 4, np.inf),
            np.nextafter(k * np.pi / 4, -np.inf),
            [0.0, -0.0, 5e-324, 1e-300, _core.SINCOS_RANGE, 1e300, np.inf, -np.inf, np.nan],
        ]
    )
    for x in xs:
        s, c = _core.sincos(float(x))
        es, ec = (
            math.sin(x) if np.isfinite(x) else np.nan,
            math.cos(x) if np.isfinite(x) else np.nan,
        )
        if not np.isfinite(x):
            assert np.isnan(s) and np.isnan(c)
            continue
        assert abs(s - es) <= 2.3e-16 and abs(c - ec) <= 2.3e-16, x


@pytest.mark.parametrize("rows", [1, 2, 7, 8, 9, 17, 999, 1001, 2500])
def test_batches_of_every_size_agree_with_one_at_a_time(rows: int) -> None:
    """Interleaved lanes, their tail and the parallel split give each row's own result."""
    rng = np.random.default_rng(rows)
    model = random_tree(rng, n_links=12).build("lanes")
    kernel = model.compile()
    q = random_q(rng, model, (rows,))
    expected = reference.gravity_torques(model, q)  # the reference, vectorised over the rows
    assert_close(model.gravity_torques(q), expected, what=f"gravity_torques, {rows} rows")
    assert_close(kernel(q, np.empty_like(q)), expected, what=f"kernel(q, out), {rows} rows")


@pytest.mark.parametrize("row", [0, 5, 8, 13])
def test_nan_inside_a_lane_is_reported(ur5: dqg.Model, row: int) -> None:
    q = np.zeros((14, ur5.n))
    q[row, 3] = np.nan
    with pytest.raises(dqg.InputError, match=rf"q\[{row}, 3\] is nan"):
        ur5.gravity_torques(q)
    with pytest.raises(dqg.InputError, match=rf"q\[{row}, 3\] is nan"):
        ur5.compile()(q, np.empty_like(q))
