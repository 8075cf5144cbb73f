"""Generated C: code size, time per call and float error, printed as a table.

    python benchmarks/bench_codegen.py [robot.urdf ...]

For the built-in ur5 (and each robot file given), writes the double and the float C and
compiles each with ``cc -std=c99 -Wall -Wextra -pedantic -Werror``: ``-Os -c`` for the
object size (the file, and its ``.text`` machine code), and ``-O2`` with a small timing
main (``clock_gettime``, 10^6 calls over 1,000 poses that change every call, so nothing is
hoisted; the best of five runs). The float error is the largest
``max_i |tau_float - tau_library| / max_i |tau_library|`` over 10,000 random poses (joint
ranges, unlimited joints in [-pi, pi]) with gravity (0, 0, -9.81).
"""

from __future__ import annotations

import ctypes
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import dqgravity as dqg

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import cpu_name

CC = shutil.which("cc") or "cc"
POSES = 1000
CALLS = 1_000_000

TIMING_MAIN = r"""
#include <stdio.h>
#include <time.h>
void gravity_torques(const REAL *q, const REAL *gravity, REAL *tau);
static REAL qs[POSES][N > 0 ? N : 1];
int main(void)
{
    REAL g[3] = {0, 0, (REAL)-9.81}, tau[N > 0 ? N : 1], sink = 0;
    unsigned s = 12345u;
    for (int k = 0; k < POSES; k++)
        for (int i = 0; i < N; i++) {
            s = s * 1103515245u + 12345u;
            qs[k][i] = (REAL)((s >> 8) * (6.0 / 16777216.0) - 3.0);
        }
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long c = 0; c < CALLS; c++) {
        gravity_torques(qs[c % POSES], g, tau);
        sink += tau[c % (N > 0 ? N : 1)];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double ns = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / CALLS;
    printf("%.2f %g\n", ns, (double)sink);
    return 0;
}
"""


def run(*args: str) -> None:
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", *args], check=True)


def time_per_call(c_file: Path, n: int, real: str, work: Path) -> float:
    main = work / f"main_{real}.c"
    main.write_text(TIMING_MAIN)
    exe = work / f"bench_{real}"
    run(
        "-O2",
        f"-DREAL={real}",
        f"-DN={n}",
        f"-DPOSES={POSES}",
        f"-DCALLS={CALLS}",
        "-D_POSIX_C_SOURCE=199309L",
        str(main),
        str(c_file),
        "-o",
        str(exe),
        "-lm",
    )
    # the best of five runs: the machine is shared, and interference only adds time
    best = float("inf")
    for _ in range(5):
        out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
        best = min(best, float(out.split()[0]))
    return best


def float_error(robot: dqg.Model, c_file: Path, work: Path) -> float:
    lib_path = work / "libfloat.so"
    run("-O2", "-shared", "-fPIC", str(c_file), "-o", str(lib_path), "-lm")
    fn = ctypes.CDLL(str(lib_path)).gravity_torques
    ptr = ctypes.POINTER(ctypes.c_float)
    fn.argtypes, fn.restype = [ptr, ptr, ptr], None
    lower = np.where(np.isfinite(robot.joint_lower), robot.joint_lower, -np.pi)
    upper = np.where(np.isfinite(robot.joint_upper), robot.joint_upper, np.pi)
    qs = np.random.default_rng(0).uniform(lower, upper, (10_000, robot.n))
    expected = robot.gravity_torques(qs)
    g = np.array([0, 0, -9.81], dtype=np.float32)
    tau = np.zeros(robot.n, dtype=np.float32)
    worst = 0.0
    for q, e in zip(qs.astype(np.float32), expected, strict=True):
        fn(q.ctypes.data_as(ptr), g.ctypes.data_as(ptr), tau.ctypes.data_as(ptr))
        scale = np.abs(e).max()
        if scale > 0:
            worst = max(worst, float(np.abs(tau - e).max() / scale))
    return worst


def bench(label: str, robot: dqg.Model, work: Path) -> list[str]:
    row = [label, str(robot.n)]
    files = {}
    for real, float32 in (("double", False), ("float", True)):
        c_file = work / f"{real}.c"
        c_file.write_text(dqg.generate_c(robot, float32=float32))
        obj = work / f"{real}.o"
        run("-Os", "-c", str(c_file), "-o", str(obj))
        files[real] = c_file
        row += [f"{c_file.stat().st_size:,}", f"{obj.stat().st_size:,}", _text_size(obj)]
        row.append(f"{time_per_call(c_file, robot.n, real, work):.0f}")
    row.append(f"{float_error(robot, files['float'], work):.1e}")
    return row


def main(paths: list[str]) -> None:
    robots = [("ur5", dqg.load("ur5"))] + [(Path(p).stem, dqg.load(p)) for p in paths]
    header = [
        "model",
        "n",
        ".c double [B]",
        ".o -Os [B]",
        ".text",
        "ns/call",
        ".c float [B]",
        ".o -Os [B]",
        ".text",
        "ns/call",
        "float rel. error",
    ]
    rows = [header]
    for label, robot in robots:
        with tempfile.TemporaryDirectory() as tmp:
            rows.append(bench(label, robot, Path(tmp)))
    widths = [max(len(r[k]) for r in rows) for k in range(len(header))]
    for r in rows:
        print("  ".join(cell.rjust(w) for cell, w in zip(r, widths, strict=True)))
    cc = subprocess.run([CC, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    print(f"\nmachine: {platform.machine()}, {cpu_name()}; compiler: {cc}")


def _text_size(obj: Path) -> str:
    """Machine code bytes (the .text section), from binutils' size; '-' without it."""
    size = shutil.which("size")
    if size is None:
        return "-"
    out = subprocess.run([size, "-A", str(obj)], capture_output=True, text=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if parts and parts[0] == ".text":
            return f"{int(parts[1]):,}"
    return "-"


if __name__ == "__main__":
    main(sys.argv[1:])
