"""``dqgravity identify-payload`` and ``dqgravity suggest-poses``."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import main

from ..conftest import UR5_URDF, example_robot

ROBOT = dqg.load("ur5")
MASS, COM = 1.5, np.array([0.01, 0.02, 0.05])


def samples(k: int = 30, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (k, ROBOT.n))
    tau = ROBOT.gravity_torques(q, payload={"flange": dqg.Centroid(MASS, COM)})
    return q, tau + rng.normal(0, 0.02, q.shape)


def write_header_file(path: Path, q: np.ndarray, tau: np.ndarray) -> Path:
    """Columns tau first, then q: the header decides, not the position."""
    names = [f"tau_{j}" for j in ROBOT.joint_names] + [f"q_{j}" for j in ROBOT.joint_names]
    lines = ["# efforts logged at rest", ",".join(names), ""]
    lines += [
        ",".join(repr(float(v)) for v in np.concatenate([t, p]))
        for p, t in zip(q, tau, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


def test_identify_payload_from_a_file_with_a_header(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    q, tau = samples()
    path = write_header_file(tmp_path / "data.csv", q, tau)
    status, out, err = run(["identify-payload", "ur5", str(path), "--link", "flange"], capsys)
    assert status == 0, err
    est = dqg.identify_payload(ROBOT, q, tau, link="flange")
    assert f"{est.centroid.mass:.4f} ± {est.mass_std:.4f} kg" in out
    assert "com z (link frame)" in out and "condition number" in out
    assert abs(est.centroid.mass - MASS) < 0.01


def test_identify_payload_json_from_positional_columns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    q, tau = samples(seed=1)
    path = tmp_path / "plain.csv"
    path.write_text("\n".join(", ".join(map(repr, map(float, r))) for r in np.hstack([q, tau])))
    status, out, err = run(
        ["identify-payload", "ur5", str(path), "--link", "flange", "--json"], capsys
    )
    assert status == 0, err
    doc = json.loads(out)
    assert set(doc) >= {"mass", "mass_std", "com", "com_std", "covariance", "residual_rms"}
    assert doc["n_samples"] == 30 and doc["link"] == "flange"
    assert abs(doc["mass"] - MASS) < 0.01
    assert np.linalg.norm(np.array(doc["com"]) - COM) < 3e-3
    assert np.array(doc["covariance"]).shape == (4, 4)


def test_identify_payload_uses_gravity_and_base_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rng = np.random.default_rng(2)
    q = rng.uniform(-np.pi, np.pi, (30, 6))
    kw = {"gravity": (0.0, 9.81, 0.0), "base_orientation": (0.6, 0.8, 0.0, 0.0)}
    tau = ROBOT.gravity_torques(q, payload={"flange": dqg.Centroid(MASS, COM)}, **kw)
    path = write_header_file(tmp_path / "wall.csv", q, tau)
    argv = ["identify-payload", "ur5", str(path), "--link", "flange", "--json"]
    argv += ["--gravity", "0", "9.81", "0", "--base-quat", "0.6", "0.8", "0", "0"]
    status, out, err = run(argv, capsys)
    assert status == 0, err
    assert json.loads(out)["mass"] == pytest.approx(MASS, rel=1e-9)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("1,2,3\n", r"bad\.csv:1: row has 3 columns, expected 12"),
        ("# c\n" + ",".join(["0"] * 12) + "\n\n" + ",".join(["0"] * 11) + "\n", r":4: row has 11"),
        (",".join(["0"] * 11 + ["x1"]) + "\n", r":1: column 12 \(tau_joint6\): 'x1' is not"),
        (",".join(["0"] * 5 + ["nan"] + ["0"] * 6) + "\n", r"column 6 \(q_joint6\): 'nan'"),
        (",".join(["0"] * 11 + ["５"]) + "\n", r":1: column 12 \(tau_joint6\): '５' is not"),
        (",".join(["1_0"] + ["0"] * 11) + "\n", r":1: column 1 \(q_joint1\): '1_0' is not"),
        ("q_joint1,speed\n", r"bad\.csv:1: column 2: unknown column 'speed'"),
        ("q_joint1,q_joint1\n", r"column 'q_joint1' appears twice"),
        ("q_joint1,tau_joint1\n1,2\n", r"the header has no column 'q_joint2'"),
        ("# nothing\n\n", r"bad\.csv: no data rows"),
    ],
)
def test_malformed_files_name_file_line_and_column(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, message: str
) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(content)
    status, out, err = run(["identify-payload", "ur5", str(path), "--link", "flange"], capsys)
    assert status == 2 and out == ""
    assert err.startswith("dqgravity: error: ") and err.count("\n") == 1
    assert re.search(message, err), err


def test_identify_payload_errors_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, _, err = run(
        ["identify-payload", "ur5", str(tmp_path / "no.csv"), "--link", "flange"], capsys
    )
    assert status == 2 and "no.csv" in err and err.count("\n") == 1
    q, tau = samples()
    path = write_header_file(tmp_path / "data.csv", q, tau)
    status, _, err = run(["identify-payload", "ur5", str(path), "--link", "tool"], capsys)
    assert status == 2 and "unknown link 'tool'" in err
    # the same pose over and over: the com along gravity is not determined
    path = write_header_file(
        tmp_path / "same.csv", np.tile(q[:1], (8, 1)), np.tile(tau[:1], (8, 1))
    )
    status, _, err = run(["identify-payload", "ur5", str(path), "--link", "flange"], capsys)
    assert status == 2 and "not determined" in err and err.count("\n") == 1


def test_suggest_poses_prints_a_sample_file_header(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, out, err = run(
        ["suggest-poses", "ur5", "-k", "20", "--link", "flange", "--seed", "3"], capsys
    )
    assert status == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("#")
    assert lines[1] == ",".join(f"q_{j}" for j in ROBOT.joint_names)
    poses = np.array([[float(v) for v in line.split(",")] for line in lines[2:]])
    np.testing.assert_array_equal(poses, dqg.suggest_poses(ROBOT, 20, link="flange", seed=3))
    # measured efforts appended as tau_ columns make an input file for identify-payload
    tau = ROBOT.gravity_torques(poses, payload={"flange": dqg.Centroid(MASS, COM)})
    rows = [lines[1] + "," + ",".join(f"tau_{j}" for j in ROBOT.joint_names)]
    rows += [
        f"{a},{','.join(repr(float(v)) for v in t)}" for a, t in zip(lines[2:], tau, strict=True)
    ]
    (tmp_path / "run.csv").write_text("\n".join(rows))
    status, out, err = run(
        ["identify-payload", "ur5", str(tmp_path / "run.csv"), "--link", "flange", "--json"],
        capsys,
    )
    assert status == 0, err
    assert json.loads(out)["mass"] == pytest.approx(MASS, rel=1e-9)


def test_identify_payload_on_the_ur5_urdf(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = example_robot(UR5_URDF)
    robot = dqg.load(urdf)
    rng = np.random.default_rng(4)
    q = rng.uniform(-np.pi, np.pi, (40, robot.n))
    tau = robot.gravity_torques(q, payload={"tool0": dqg.Centroid(MASS, COM)})
    tau = tau + rng.normal(0, 0.02, q.shape)
    names = [f"q_{j}" for j in robot.joint_names] + [f"tau_{j}" for j in robot.joint_names]
    rows = [",".join(names)] + [",".join(map(repr, map(float, r))) for r in np.hstack([q, tau])]
    (tmp_path / "ur5.csv").write_text("\n".join(rows))
    argv = ["identify-payload", str(urdf), str(tmp_path / "ur5.csv"), "--link", "tool0", "--json"]
    status, out, err = run(argv, capsys)
    assert status == 0, err
    doc = json.loads(out)
    assert abs(doc["mass"] - MASS) < 0.01 * MASS
    assert np.linalg.norm(np.array(doc["com"]) - COM) < 3e-3


def test_suggest_poses_json_and_errors(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = run(["suggest-poses", "ur5", "-k", "5", "--seed", "1", "--json"], capsys)
    assert status == 0, err
    doc = json.loads(out)
    assert doc["joint_names"] == list(ROBOT.joint_names) and doc["link"] is None
    assert np.array(doc["poses"]).shape == (5, 6)
    status, _, err = run(["suggest-poses", "ur5", "-k", "0"], capsys)
    assert status == 2 and "positive integer" in err
    status, _, err = run(["suggest-poses", "ur5", "--link", "nope"], capsys)
    assert status == 2 and "unknown link 'nope'" in err
