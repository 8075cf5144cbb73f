"""Time and peak memory of loading N-joint chain URDFs, one fresh process per size.

    python benchmarks/bench_urdf_load.py [N ...]      # default: 1000 10000 100000

Prints one row per size: file size, wall and CPU time of ``dqgravity.load`` and the peak
resident memory of the whole process (``ru_maxrss``: interpreter and NumPy included).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from make_chain_urdf import write_chain_urdf

_MEASURE = """
import json, resource, sys, time
import dqgravity as dqg
before = resource.getrusage(resource.RUSAGE_SELF)
wall = time.perf_counter()
robot = dqg.load(sys.argv[1])
wall = time.perf_counter() - wall
after = resource.getrusage(resource.RUSAGE_SELF)
cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
print(json.dumps({"n": robot.n, "wall": wall, "cpu": cpu, "peak_mib": after.ru_maxrss / 1024,
                  "base_mib": before.ru_maxrss / 1024}))
"""


def main(sizes: list[int]) -> int:
    header = ("joints", "file MB", "load s", "CPU s", "peak MiB", "import MiB")
    print(" ".join(f"{h:>{w}}" for h, w in zip(header, (8, 8, 8, 7, 9, 10), strict=True)))
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            path = os.path.join(tmp, f"chain{n}.urdf")
            write_chain_urdf(path, n)
            run = subprocess.run(
                [sys.executable, "-c", _MEASURE, path], capture_output=True, text=True, check=True
            )
            r = json.loads(run.stdout)
            assert r["n"] == n
            size = os.path.getsize(path) / 1e6
            print(
                f"{n:>8} {size:>8.1f} {r['wall']:>8.2f} {r['cpu']:>7.2f} {r['peak_mib']:>9.0f} "
                f"{r['base_mib']:>10.0f}"
            )
            os.remove(path)
    return 0


if __name__ == "__main__":
    sys.exit(main([int(a) for a in sys.argv[1:]] or [1000, 10_000, 100_000]))
