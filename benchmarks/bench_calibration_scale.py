"""Calibration at scale: ``dqgravity calibrate`` of a million-row sample file.

    python benchmarks/bench_calibration_scale.py [--rows 10000 100000 1000000]

For each size, a simulated real UR5 (example-robot-data's URDF, as in
``bench_calibration.py``: link masses scaled by U(0.85, 1.15), centres moved by U(-1, 1) cm,
gains U(8, 14) N m/A, offsets, Coulomb and viscous friction, signal noise 0.005 A, a known
2 kg payload on every other row) writes a CSV file of ``q``, signal, ``qd`` and ``payload``
columns; ``dqgravity calibrate URDF data.csv --known-payload ... --json`` then runs in a
child process. Columns: rows, file size, the child's wall time (interpreter start and
import included), its peak memory (VmHWM of /proc/self/status, which starts afresh at exec)
and the largest error of a determined gain (targets for a million rows: under 60 s and
1 GB).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import numpy as np

import dqgravity as dqg

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_name

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
UR5 = ROBOTS / "ur_description/urdf/ur5_robot.urdf"
LINK, PAYLOAD = "tool0", (2.0, 0.10, 0.05, 0.08)

_CHILD = """
import contextlib, io, json, sys
from dqgravity.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    status = main(sys.argv[1:])
try:
    peak = int(open("/proc/self/status").read().split("VmHWM:")[1].split()[0])
except (OSError, IndexError, ValueError):
    import resource
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"status": status, "peak_kib": peak, "doc": json.loads(out.getvalue())}))
"""


def write_recording(path: Path, prior: dqg.Model, k: int, seed: int) -> np.ndarray:
    """A simulated real robot's samples at ``path``; returns its true gains (n,)."""
    rng = np.random.default_rng(seed)
    theta = np.array(prior.link_centroid)
    m = theta[:, 0]
    c = np.divide(theta[:, 1:], m[:, None], out=np.zeros((len(m), 3)), where=m[:, None] > 0)
    m2 = m * rng.uniform(0.85, 1.15, m.shape)
    c2 = c + np.where(m[:, None] > 0, rng.uniform(-0.01, 0.01, c.shape), 0.0)
    real = dataclasses.replace(prior, link_centroid=np.column_stack([m2, m2[:, None] * c2]))
    n = prior.n
    gains = rng.uniform(8.0, 14.0, n)
    offsets = rng.uniform(-0.05, 0.05, n)
    coulomb = rng.uniform(0.3, 1.5, n)
    viscous = rng.uniform(0.5, 2.0, n)
    payload = {LINK: dqg.Centroid(PAYLOAD[0], PAYLOAD[1:])}
    lo = np.where(np.isfinite(prior.joint_lower), prior.joint_lower, -np.pi)
    hi = np.where(np.isfinite(prior.joint_upper), prior.joint_upper, np.pi)
    names = prior.joint_names
    header = [f"{kind}_{j}" for kind in ("q", "tau", "qd") for j in names] + ["payload"]
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for start in range(0, k, 100_000):  # in blocks, so that the writer stays small
            size = min(100_000, k - start)
            q = rng.uniform(lo, hi, (size, n))
            qd = rng.choice([-1.0, 1.0], (size, n)) * rng.uniform(0.02, 0.2, (size, n))
            mounted = (start + np.arange(size)) % 2 == 0
            tau = np.where(
                mounted[:, None], real.gravity_torques(q, payload=payload), real.gravity_torques(q)
            )
            signal = (tau + coulomb * np.sign(qd) + viscous * qd) / gains + offsets
            signal = signal + rng.normal(0.0, 0.005, signal.shape)
            np.savetxt(f, np.column_stack([q, signal, qd, mounted]), fmt="%.10g", delimiter=",")
    return gains


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    args = parser.parse_args()
    if not UR5.exists():
        print(f"example-robot-data's UR5 is missing ({UR5})")
        return 1
    prior = dqg.load(UR5)
    print(f"CPU: {cpu_name()}; dqgravity {dqg.__version__}; UR5 ({prior.n} joints)\n")
    print("| rows | file | wall time | peak memory | gain error | exit |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for k in args.rows:
            data = Path(tmp) / f"samples_{k}.csv"
            gains = write_recording(data, prior, k, seed=k)
            argv = ["calibrate", str(UR5), str(data), "--known-payload", LINK]
            argv += [str(v) for v in PAYLOAD] + ["--json"]
            start = time.perf_counter()
            run = subprocess.run(
                [sys.executable, "-c", _CHILD, *argv], capture_output=True, text=True, check=False
            )
            seconds = time.perf_counter() - start
            if run.returncode != 0:
                print(f"| {k:,} | failed: {run.stderr.strip()[-300:]} | | | | |")
                continue
            result = json.loads(run.stdout)
            fitted = result["doc"]["gains"]
            errors = [
                abs(fitted[j] / g - 1.0)
                for j, g in zip(prior.joint_names, gains, strict=True)
                if fitted[j] is not None
            ]
            print(
                f"| {k:,} | {data.stat().st_size / 1e6:,.0f} MB | {seconds:.1f} s "
                f"| {result['peak_kib'] / 1024:,.0f} MB | {100 * max(errors):.3f} % "
                f"| {result['status']} |"
            )
            data.unlink()
    return 0


if __name__ == "__main__":
    sys.exit(main())
