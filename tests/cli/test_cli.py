"""The command line, in-process through ``main`` and once as a real console script."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import main

from .._urdf_helpers import random_tree_urdf

Q = ["0.1", "0.2", "0.3", "0.4", "0.5", "0.6"]


def test_torques_table_is_table_iv(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["torques", "ur5", "--q", *Q]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[0] == "joint"
    assert "joint2  13.35 + eps(0.473, 5.565, 1.328)" in out
    assert "(-1.95, -9.61, 0.00)" in out
    assert "-6.29883 N m" in out
    assert "0.089465 N m" in out
    assert len(lines) == 7


def test_torques_json(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["torques", "ur5", "--q", *Q, "--json", "--gravity", "0", "-9.81", "0"]
    args += ["--base-quat", "0.7071067811865476", "0.7071067811865476", "0", "0"]
    args += [
        "--payload",
        "flange",
        "1.5",
        "0",
        "0",
        "0.05",
        "--payload",
        "link3",
        "1",
        "0",
        "0",
        "0",
    ]
    assert main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"joint_names", "torques", "centroids", "gravity"} <= doc.keys()
    robot = dqg.load("ur5")
    payload = {
        "flange": dqg.Centroid(1.5, (0, 0, 0.05)),
        "link3": dqg.Centroid(1.0, (0, 0, 0)),
    }
    kwargs = {
        "gravity": (0, -9.81, 0),
        "base_orientation": (0.7071067811865476, 0.7071067811865476, 0, 0),
        "payload": payload,
    }
    q = [float(x) for x in Q]
    np.testing.assert_allclose(doc["torques"], robot.gravity_torques(q, **kwargs), atol=1e-12)
    np.testing.assert_allclose(doc["centroids"], robot.centroids(q, **kwargs), atol=1e-12)
    np.testing.assert_allclose(doc["gravity"], robot.local_gravity(q, **kwargs), atol=1e-12)
    assert doc["joint_names"] == list(robot.joint_names)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["torques", "ur5", "--q", "0.1"], "q has shape (1,), expected (..., 6)"),
        (["torques", "nope", "--q", "0"], "unknown model 'nope'"),
        (["torques", "ur5", "--q", *Q, "--base-quat", "1", "1", "0", "0"], "not a unit quaternion"),
        (
            ["torques", "ur5", "--q", *Q, "--payload", "hand", "1", "0", "0", "0"],
            "unknown link 'hand'",
        ),
        (
            ["torques", "ur5", "--q", *Q, "--payload", "flange", "-1", "0", "0", "0"],
            "mass must be >= 0",
        ),
        (
            ["torques", "ur5", "--q", *Q, "--payload", "flange", "x", "0", "0", "0"],
            "must be numbers",
        ),
        (["torques", "ur5", "--q", "a"], "'a' is not a number in ASCII decimal notation"),
        (["torques", "ur5"], "the following arguments are required: --q"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
    ],
)
def test_errors_are_one_line_with_status_2(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) if _is_usage_error(args) else _no_raise():
        status = main(args)
        assert status == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert message in err
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert captured.out == ""


def _is_usage_error(args: list[str]) -> bool:
    return args in (["torques", "ur5", "--q", "a"], ["torques", "ur5"], ["frobnicate"])


class _no_raise:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> bool:
        return False


def test_usage_errors_exit_with_status_2() -> None:
    with pytest.raises(SystemExit) as info:
        main(["torques", "ur5"])
    assert info.value.code == 2


def test_help_describes_the_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["torques", "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for option in ("--q", "--gravity", "--base-quat", "--payload", "--json"):
        assert option in out


def test_console_script_runs() -> None:
    exe = shutil.which("dqgravity")
    assert exe is not None, "the dqgravity console script is not installed"
    proc = subprocess.run(
        [exe, "torques", "ur5", "--q", *Q], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert "-6.29883 N m" in proc.stdout
    bad = subprocess.run(
        [exe, "torques", "ur5", "--q", "1"], capture_output=True, text=True, timeout=60, check=False
    )
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("dqgravity") is None, reason="console script not installed")
def test_closed_pipe_is_not_an_error() -> None:
    """``dqgravity sweep ... | head -1``: the reader leaves early; no error, no traceback."""
    proc = subprocess.Popen(
        ["dqgravity", "sweep", "ur5", "--joint", "joint2", "--points", "20000", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.read(100)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 0, err
    assert err == ""


@pytest.mark.parametrize("n", [12, 400], ids=["small", "large"])
def test_torques_json_agrees_with_the_library(
    n: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The command prints what the library computes, for small and large models."""
    rng = np.random.default_rng(n)
    path = tmp_path / "tree.urdf"
    path.write_text(random_tree_urdf(rng, n + 1))
    robot = dqg.load(path)
    q = rng.uniform(-3, 3, robot.n)
    assert main(["torques", str(path), "--q", *[repr(float(x)) for x in q], "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(doc["torques"], robot.gravity_torques(q), rtol=0, atol=1e-10)
    np.testing.assert_allclose(doc["centroids"], robot.centroids(q), rtol=0, atol=1e-10)
    np.testing.assert_allclose(doc["gravity"], robot.local_gravity(q), rtol=0, atol=1e-10)


@pytest.mark.parametrize("value", ["０.3", "1_0", "\u00a00.3", "٠.٣"], ids=ascii)
def test_numbers_on_the_command_line_are_ascii(
    value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["torques", "ur5", "--q", "0.1", "0.2", value, "0.4", "0.5", "0.6"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "not a number in ASCII decimal notation" in err and err.count("\n") == 1
