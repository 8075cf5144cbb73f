"""Without the compiled core (no C compiler at install time), every call runs the NumPy
reference, gives the same results and warns once."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

import dqgravity as dqg

_PROBE = """
import json, warnings, numpy as np, dqgravity as dqg
warnings.simplefilter("default")
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    robot = dqg.load("ur5")
    q = np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [0.6, 0.5, 0.4, 0.3, 0.2, 0.1]])
    payload = {"flange": dqg.Centroid(1.5, (0, 0, 0.05))}
    tau = robot.gravity_torques(q, payload=payload, gravity=(0.0, 1.0, -9.0))
    a = robot.centroids(q[0])
    kernel = robot.compile(payload=payload, gravity=(0.0, 1.0, -9.0))
    out = np.empty(6)
    kernel(q[1], out)
    for _ in range(3):
        robot.gravity_torques(q)
    try:
        kernel(np.array([0, 0, np.nan, 0, 0, 0.0]), out)
        error = ""
    except dqg.InputError as exc:
        error = str(exc)
print(json.dumps({
    "available": dqg.fast_path_available(),
    "tau": tau.tolist(), "a": a.tolist(), "out": out.tolist(), "error": error,
    "warnings": [(w.category.__name__, str(w.message)) for w in caught],
}))
"""


def test_without_the_core_the_reference_runs_and_warns_once() -> None:
    env = dict(os.environ, DQGRAVITY_NO_EXTENSION="1")
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120, env=env
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    assert doc["available"] is False
    robot = dqg.load("ur5")
    q = np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [0.6, 0.5, 0.4, 0.3, 0.2, 0.1]])
    payload = {"flange": dqg.Centroid(1.5, (0, 0, 0.05))}
    pose = {"payload": payload, "gravity": (0.0, 1.0, -9.0)}
    np.testing.assert_allclose(doc["tau"], robot.gravity_torques(q, **pose), atol=1e-12)
    np.testing.assert_allclose(doc["a"], robot.centroids(q[0]), atol=1e-12)
    np.testing.assert_allclose(doc["out"], robot.gravity_torques(q[1], **pose), atol=1e-12)
    assert "q[2] is nan" in doc["error"]
    fast = [w for w in doc["warnings"] if w[0] == "FastPathWarning"]
    assert len(fast) == 1, doc["warnings"]
    assert "install a C compiler" in fast[0][1] and "DQGRAVITY_NO_EXTENSION" in fast[0][1]


def test_the_core_is_used_here() -> None:
    """The test environment builds the core: the suite tests the C path, not the fallback."""
    if os.environ.get("DQGRAVITY_NO_EXTENSION", "") not in ("", "0"):
        return
    assert dqg.fast_path_available()
