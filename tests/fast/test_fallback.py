"""Without the compiled core (no C compiler at install time), every call runs the NumPy
reference, gives the same results and warns once."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import dqgravity as dqg

from .._urdf_helpers import random_tree_urdf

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


_PROBE_PATHS = """
import json, sys, warnings, numpy as np, dqgravity as dqg
from dqgravity.fast import fallback
from dqgravity.reference import gravity as reference
warnings.simplefilter("ignore")

def refused(*args, **kwargs):
    raise AssertionError("the NumPy reference ran")

runs = []
run = fallback._run
fallback._run = lambda *args: runs.append(1) or run(*args)
for name in ("joint_transforms", "accumulate_centroids", "propagate_gravity", "passes"):
    setattr(reference, name, refused)
models = {"ur5": dqg.load("ur5"), "tree": dqg.load(sys.argv[1])}
doc = {}
for key, robot in models.items():
    q = np.array(json.loads(sys.argv[2])[key])
    pose = json.loads(sys.argv[3])[key]
    pose["payload"] = {k: [dqg.Centroid(m, c) for m, c in v] for k, v in pose["payload"].items()}
    kernel = robot.compile(**pose)
    out = np.empty(robot.n)
    kernel(q[0], out)
    before = len(runs)
    doc[key] = {
        "single": robot.gravity_torques(q[0]).tolist(),
        "single_pose": robot.gravity_torques(q[0], **pose).tolist(),
        "batch": robot.gravity_torques(q, **pose).tolist(),
        "centroids": robot.centroids(q[0], **pose).tolist(),
        "local_gravity": robot.local_gravity(q[0], **pose).tolist(),
        "kernel": out.tolist(),
        "kernel_batch": kernel(q).tolist(),
        "runs": len(runs) - before,
    }
    kernel.set(payload=None, gravity=(0.0, 0.0, -1.0))
    doc[key]["kernel_set"] = kernel(q[1]).tolist()
print(json.dumps({"available": dqg.fast_path_available(), **doc}))
"""


def test_without_the_core_the_public_calls_run_the_fallback(tmp_path: Path) -> None:
    """With the core hidden, the public calls and a compiled kernel run the plain-Python
    passes (the NumPy reference is disabled in the child) and agree with the C core here."""
    rng = np.random.default_rng(21)
    path = tmp_path / "tree.urdf"
    path.write_text(random_tree_urdf(rng, 14))
    models = {"ur5": dqg.load("ur5"), "tree": dqg.load(path)}
    qs, poses = {}, {}
    for key, robot in models.items():
        qs[key] = rng.uniform(-3, 3, (3, robot.n)).tolist()
        quat = rng.normal(size=4)
        link = robot.link_names[-1]
        poses[key] = {
            "gravity": rng.normal(size=3).tolist(),
            "base_orientation": (quat / np.linalg.norm(quat)).tolist(),
            "payload": {link: [[1.5, [0.0, 0.1, 0.05]], [0.5, [0.2, 0.0, 0.0]]]},
        }
    env = dict(os.environ, DQGRAVITY_NO_EXTENSION="1")
    args = [str(path), json.dumps(qs), json.dumps(poses)]
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE_PATHS, *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    assert doc["available"] is False
    for key, robot in models.items():
        found = doc[key]
        q = np.array(qs[key])
        pose = dict(poses[key])
        pose["payload"] = {
            k: [dqg.Centroid(m, c) for m, c in v] for k, v in poses[key]["payload"].items()
        }
        expected = {
            "single": robot.gravity_torques(q[0]),
            "single_pose": robot.gravity_torques(q[0], **pose),
            "batch": robot.gravity_torques(q, **pose),
            "centroids": robot.centroids(q[0], **pose),
            "local_gravity": robot.local_gravity(q[0], **pose),
            "kernel": robot.gravity_torques(q[0], **pose),
            "kernel_batch": robot.gravity_torques(q, **pose),
            "kernel_set": robot.gravity_torques(
                q[1], gravity=(0.0, 0.0, -1.0), base_orientation=pose["base_orientation"]
            ),
        }
        for name, value in expected.items():
            scale = max(1.0, float(np.max(np.abs(value))))
            np.testing.assert_allclose(found[name], value, rtol=0, atol=1e-12 * scale)
        assert found["runs"] >= 7, found["runs"]
