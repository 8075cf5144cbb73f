"""``--motors FILE`` on ``torques``, ``envelope`` and ``codegen``, against the library's
efforts converted by equations (M1)-(M5) written out here."""

from __future__ import annotations

import ctypes
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import main
from dqgravity.model.motors import Motor
from dqgravity.reference import gravity as reference

from ..fast.test_codegen import compile_shared, every_kind_tree

Q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
SEARCH = ["--samples", "300", "--seed", "5"]


def _write(path: Path, doc: dict[str, dict[str, float]]) -> str:
    path.write_text(json.dumps(doc))
    return str(path)


def _current(tau: float, n: float, kt: float, eta: float, d: int, offset: float) -> float:
    """(M1) by hand."""
    return d * tau / (n * kt * eta) + offset


def test_torques_has_a_current_column(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    robot = dqg.load("ur5")
    tau = robot.gravity_torques(Q)
    motors = _write(
        tmp_path / "m.json",
        {
            "joint2": {"gear_ratio": 100, "torque_constant": 0.1, "efficiency": 0.9},
            "joint3": {"gear_ratio": 80, "torque_constant": 0.05, "direction": -1, "offset": 0.1},
        },
    )
    assert main(["torques", "ur5", "--q", *map(str, Q), "--motors", motors]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[-1] == "current"
    i2 = _current(tau[1], 100, 0.1, 0.9, 1, 0.0)
    i3 = _current(tau[2], 80, 0.05, 1.0, -1, 0.1)
    assert lines[2].endswith(f"{i2:.6g} A") and lines[3].endswith(f"{i3:.6g} A")
    assert lines[1].endswith("no motor") and lines[6].endswith("no motor")
    assert main(["torques", "ur5", "--q", *map(str, Q), "--motors", motors, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["currents"][0] is None and doc["currents"][3:] == [None] * 3
    np.testing.assert_allclose(doc["currents"][1:3], [i2, i3], rtol=1e-13)
    assert doc["commands"][1:3] == doc["currents"][1:3]  # units_per_amp 1: the same


def test_torques_shows_a_command_column_for_a_scaled_driver(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    robot = dqg.load("ur5")
    tau = robot.gravity_torques(Q)
    doc = {"joint2": {"gear_ratio": 100, "torque_constant": 0.1, "units_per_amp": 1000}}
    motors = _write(tmp_path / "m.json", doc)
    assert main(["torques", "ur5", "--q", *map(str, Q), "--motors", motors]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[-2:] == ["current", "command"]
    amps = _current(tau[1], 100, 0.1, 1.0, 1, 0.0)
    assert lines[2].split()[-3:] == [f"{amps:.6g}", "A", f"{1000 * amps:.6g}"]


def _envelope(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    status = main(["envelope", "ur5", *SEARCH, *args])
    return status, capsys.readouterr().out


@pytest.fixture(scope="module")
def peaks() -> np.ndarray:
    """The oracle: the library's envelope with the same samples and seed as ``SEARCH``."""
    return dqg.load("ur5").torque_envelope(n_samples=300, seed=5).max_abs


def _motors_doc(peaks: np.ndarray, current_limit: float) -> dict[str, dict[str, float]]:
    """joint2 limited by its current, joint3 by its torque_limit (1.25 times its peak),
    joint4 without a limit."""
    return {
        "joint2": {
            "gear_ratio": 100,
            "torque_constant": 0.1,
            "efficiency": 0.9,
            "current_limit": current_limit,
        },
        "joint3": {"gear_ratio": 100, "torque_constant": 0.1, "torque_limit": 1.25 * peaks[2]},
        "joint4": {"gear_ratio": 50, "torque_constant": 0.1},
    }


def test_envelope_fails_a_motor_too_weak(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], peaks: np.ndarray
) -> None:
    # joint2: 4 A x 100 x 0.1 N m/A x 0.9 = 36 N m, below its peak of about 55 N m
    weak_limit = 4.0 * 100 * 0.1 * 0.9
    assert peaks[1] > weak_limit
    motors = _write(tmp_path / "m.json", _motors_doc(peaks, 4.0))
    status, text = _envelope(["--motors", motors], capsys)
    assert status == 1
    fail = [line for line in text.splitlines() if line.startswith("FAIL")]
    assert len(fail) == 2 and fail[0].startswith("FAIL joint2: needs")
    assert f"holds at most {weak_limit:.6g} N m" in fail[0]
    assert f"short by {peaks[1] - weak_limit:.6g} N m" in fail[0]
    assert fail[1] == "FAIL: 1 of 2 motors cannot hold the arm: joint2"
    rows = {line.split()[0]: line for line in text.splitlines()[1:7]}
    assert (
        "PASS" in rows["joint3"] and "no limit" in rows["joint4"] and "no motor" in rows["joint1"]
    )
    assert "FAIL" in rows["joint2"]

    status, text = _envelope(["--motors", motors, "--json"], capsys)
    assert status == 1
    out = json.loads(text)
    np.testing.assert_allclose(out["max_abs"], peaks, rtol=0, atol=0)  # the same search
    entries = out["motors"]
    assert out["fail"] == ["joint2"] and entries[0] is None and entries[4] is None
    assert [m["result"] for m in entries[1:4]] == ["FAIL", "PASS", "no limit"]
    np.testing.assert_allclose(entries[1]["limit"], weak_limit, rtol=1e-15)
    np.testing.assert_allclose(entries[1]["margin"], weak_limit - peaks[1], rtol=1e-12)
    np.testing.assert_allclose(entries[2]["margin"], 0.25 * peaks[2], rtol=1e-12)
    np.testing.assert_allclose(entries[1]["peak_current"], peaks[1] / 9.0, rtol=1e-12)
    assert entries[3]["limit"] is None and entries[3]["margin"] is None


def test_envelope_passes_a_strong_motor(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], peaks: np.ndarray
) -> None:
    # joint2: 16 A x 9 N m/A = 144 N m holds it everywhere: exit status 0 and a PASS line
    motors = _write(tmp_path / "m.json", _motors_doc(peaks, 16.0))
    status, text = _envelope(["--motors", motors], capsys)
    assert status == 0
    assert not any(line.startswith("FAIL") for line in text.splitlines())
    last = text.splitlines()[-1]
    assert last.startswith("PASS: all 2 motors with a limit hold the arm")
    least = min(1 - peaks[1] / 144.0, 0.25 / 1.25)
    assert f"least margin is {100 * least:.0f} % of its limit (joint3)" in last
    row = next(line for line in text.splitlines() if line.startswith("joint2"))
    assert f"{144.0 - peaks[1]:+.6g} N m ({100 * peaks[1] / 144.0:.0f} % used)" in row


def test_bad_motors_files_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "m.toml"
    bad.write_text("[jiont2]\ngear_ratio = 1\ntorque_constant = 1\n")
    for command in (["torques", "ur5", "--q", *map(str, Q)], ["envelope", "ur5", *SEARCH]):
        assert main([*command, "--motors", str(bad)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1
        assert f"{bad}: unknown joint 'jiont2' in model 'ur5' (did you mean 'joint2'?)" in err
    assert main(["codegen", "ur5", "--motors", str(tmp_path / "none.json")]) == 2
    assert "none.json: cannot read it" in capsys.readouterr().err


CC = shutil.which("cc")


def _call(lib: ctypes.CDLL, name: str, q: np.ndarray, g: np.ndarray) -> np.ndarray:
    fn = getattr(lib, name)
    fn.restype = None
    fn.argtypes = [ctypes.POINTER(ctypes.c_double)] * 3
    out = np.zeros(len(q))
    fn(
        *(
            np.ascontiguousarray(a).ctypes.data_as(ctypes.POINTER(ctypes.c_double))
            for a in (q, g, out)
        )
    )
    return out


@pytest.mark.skipif(CC is None, reason="no C compiler on PATH")
def test_codegen_currents_equal_the_motor_conversion(tmp_path: Path) -> None:
    """The generated motor_currents and motor_commands, compiled, equal the conversions
    (M1) and (M3) of the reference efforts to 1e-12; NAN where a joint has no motor."""
    robot = every_kind_tree()  # revolute, continuous, prismatic and helical joints
    rng = np.random.default_rng(4)
    motors: list[Motor | None] = []
    for j in range(robot.n):
        if j % 4 == 3:
            motors.append(None)
            continue
        motors.append(
            Motor(
                rng.uniform(1, 200),
                rng.uniform(0.01, 0.5),
                rng.uniform(0.5, 1.0),
                int(rng.choice([-1, 1])),
                rng.normal() * 0.1 if j % 2 else 0.0,
                units_per_amp=rng.uniform(1, 5000) if j % 3 else 1.0,
            )
        )
    lib = compile_shared(dqg.generate_c(robot, prefix="arm_", motors=motors), tmp_path, "arm")
    none = np.array([m is None for m in motors])
    assert none.any() and not none.all()
    lower = np.where(np.isfinite(robot.joint_lower), robot.joint_lower, -np.pi)
    upper = np.where(np.isfinite(robot.joint_upper), robot.joint_upper, np.pi)
    for _ in range(20):
        q = rng.uniform(lower, upper)
        g = rng.normal(size=3) * 5
        tau = reference.gravity_torques(robot, q, gravity=g)
        for name, convert in (("currents", Motor.current), ("commands", Motor.command)):
            expected = np.array(
                [np.nan if m is None else convert(m, t) for m, t in zip(motors, tau, strict=True)]
            )
            got = _call(lib, f"arm_motor_{name}", q, g)
            assert np.all(np.isnan(got[none]))
            scale = max(1.0, float(np.abs(expected[~none]).max()))
            np.testing.assert_allclose(got[~none], expected[~none], rtol=0, atol=1e-12 * scale)


@pytest.mark.skipif(CC is None, reason="no C compiler on PATH")
def test_codegen_cli_writes_the_motor_functions(tmp_path: Path) -> None:
    doc = {
        "joint2": {"gear_ratio": 100, "torque_constant": 0.1, "efficiency": 0.9},
        "joint3": {"gain": -12.5, "offset": 0.1, "units_per_amp": 1000},
    }
    out = tmp_path / "ur5.c"
    motors = _write(tmp_path / "m.json", doc)
    assert main(["codegen", "ur5", "--prefix", "ur5_", "--motors", motors, "-o", str(out)]) == 0
    header = (tmp_path / "ur5.h").read_text()
    assert "void ur5_motor_currents(const double *q, const double *gravity, double *currents);" in (
        header
    )
    assert "void ur5_motor_commands(" in header
    lib = compile_shared(out.read_text(), tmp_path, "ur5cli")
    robot = dqg.load("ur5")
    g = np.array([0.0, 0.0, -9.81])
    q = np.array(Q)
    tau = reference.gravity_torques(robot, q)
    currents = _call(lib, "ur5_motor_currents", q, g)
    commands = _call(lib, "ur5_motor_commands", q, g)
    i2, i3 = _current(tau[1], 100, 0.1, 0.9, 1, 0.0), _current(tau[2], 1, 12.5, 1, -1, 0.1)
    np.testing.assert_allclose(currents[1:3], [i2, i3], rtol=1e-13)
    np.testing.assert_allclose(commands[1:3], [i2, 1000 * i3], rtol=1e-13)
    assert np.all(np.isnan(currents[[0, 3, 4, 5]]))
    # single precision throughout, motor functions included
    assert main(["codegen", "ur5", "--motors", motors, "--float", "-o", str(out)]) == 0
    single = out.read_text()
    assert "void motor_currents(const float *q, const float *gravity, float *currents);" in single
    assert "double" not in single
    compile_shared(single, tmp_path, "ur5float")
    # without --motors the file has no motor functions
    assert main(["codegen", "ur5", "-o", str(out)]) == 0
    assert "motor_currents" not in out.read_text()
