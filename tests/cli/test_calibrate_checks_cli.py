"""dqgravity calibrate's exit rule (1 for distrust, 0 with notes), --signal torque,
--motors as the gains' priors, and no corrected masses for signals of unknown unit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import main
from tests.cli.test_calibrate_cli import PAYLOAD, _write_csv
from tests.conftest import UR5_URDF, example_robot
from tests.identification._real_robot import simulate


@pytest.fixture(scope="module")
def ur5() -> tuple[Path, dqg.Model]:
    urdf = example_robot(UR5_URDF)
    return urdf, dqg.load(urdf)


def _data_csv(tmp_path: Path, robot: dqg.Model, columns: dict[str, np.ndarray]) -> Path:
    """The columns written to ``tmp_path / "data.csv"``, the command's input (rewritten in place
    when a test calls it again)."""
    data = tmp_path / "data.csv"
    _write_csv(data, robot, columns)
    return data


def test_a_barely_determined_gain_exits_0_with_a_note(
    ur5: tuple[Path, dqg.Model], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # no velocities: friction left in the signals makes the wrist gains uncertain
    urdf, robot = ur5
    sim = simulate(robot, "tool0", k=80, noise=0.0, seed=6)
    data = _data_csv(tmp_path, robot, {"q": sim.q, "tau": sim.signal, "payload": sim.mounted * 1.0})
    out = tmp_path / "corrected.urdf"
    status = main(["calibrate", str(urdf), str(data), *PAYLOAD, "-o", str(out), "--json"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    doc = json.loads(captured.out)
    assert doc["warnings"] == []
    assert any("barely determine" in note for note in doc["notes"])
    assert dqg.load(out).n == robot.n  # the result is written


def test_a_flipped_column_exits_1_and_names_the_joint(
    ur5: tuple[Path, dqg.Model], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf, robot = ur5
    sim = simulate(robot, "tool0", k=150, seed=4)
    tau = sim.real.gravity_torques(sim.q) + np.random.default_rng(4).normal(0, 0.01, sim.q.shape)
    tau[:, 1] *= -1.0
    data = _data_csv(tmp_path, robot, {"q": sim.q, "tau": tau, "qd": sim.qd})
    for option in (["--no-gains"], ["--signal", "torque"]):
        assert main(["calibrate", str(urdf), str(data), *option]) == 1
        err = capsys.readouterr().err
        assert "'shoulder_lift_joint'" in err and "sign flipped" in err


def test_signals_of_unknown_unit_write_no_masses(
    ur5: tuple[Path, dqg.Model], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf, robot = ur5
    sim = simulate(robot, "tool0", k=120, seed=5)
    data = _data_csv(tmp_path, robot, {"q": sim.q, "tau": sim.signal, "qd": sim.qd})
    out = tmp_path / "corrected.urdf"
    assert main(["calibrate", str(urdf), str(data), "-o", str(out)]) == 2
    captured = capsys.readouterr()
    assert not out.exists()
    assert "not written" in captured.err and "--signal torque" in captured.err
    assert "corrected masses withheld" in captured.out  # the report says why
    # without --output the report is given (exit 1 here: drives of different gains fitted
    # as one unit leave a residual that the warnings report)
    assert main(["calibrate", str(urdf), str(data), "--json"]) in (0, 1)
    doc = json.loads(capsys.readouterr().out)
    assert "--motors" in doc["masses_withheld"]
    assert all(not link["changed"] for link in doc["links"].values())


def test_motors_give_the_gains_priors(
    ur5: tuple[Path, dqg.Model], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf, robot = ur5
    sim = simulate(robot, "tool0", k=200, seed=2)
    columns = {"q": sim.q, "tau": sim.signal, "qd": sim.qd, "payload": sim.mounted * 1.0}
    data = _data_csv(tmp_path, robot, columns)
    right = tmp_path / "right.json"
    right.write_text(
        json.dumps(
            {j: {"gain": float(g)} for j, g in zip(robot.joint_names, sim.gains, strict=True)}
        )
    )
    out = tmp_path / "corrected.urdf"
    args = ["calibrate", str(urdf), str(data), *PAYLOAD, "--json"]
    assert main([*args, "--motors", str(right), "-o", str(out)]) == 0, capsys.readouterr().err
    doc = json.loads(capsys.readouterr().out)
    assert doc["warnings"] == []
    assert out.exists()
    # a drive whose gain the file gives half the real one: named, exit 1
    wrong = {j: {"gain": float(g)} for j, g in zip(robot.joint_names, sim.gains, strict=True)}
    wrong["elbow_joint"]["gain"] /= 2.0
    path = tmp_path / "wrong.json"
    path.write_text(json.dumps(wrong))
    assert main([*args, "--motors", str(path)]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert any("'elbow_joint'" in w and "prior" in w for w in doc["warnings"])
    # without a payload, the motors fix the unit: the masses are corrected
    data = _data_csv(tmp_path, robot, {"q": sim.q, "tau": sim.signal, "qd": sim.qd})
    assert main(["calibrate", str(urdf), str(data), "--motors", str(right), "--json"]) in (0, 1)
    assert json.loads(capsys.readouterr().out)["masses_withheld"] is None
    # efforts and motors contradict each other
    status = main(["calibrate", str(urdf), str(data), "--signal", "torque", "--motors", str(right)])
    assert status == 2 and "give one of them" in capsys.readouterr().err
