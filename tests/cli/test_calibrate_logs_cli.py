"""Calibration of a moving robot: the prior's motion efforts taken off, logs with a ``t``
column differentiated, and the columns other commands write accepted everywhere.

The oracle is a simulated robot whose masses and centres of mass differ from its file's,
moving along sums of sinusoids (exact q, qd, qdd), its efforts its own inverse dynamics
plus friction: a fit that ignores the motion is biased by it; one that takes the prior's
motion efforts off recovers the gravity of the real robot.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import main
from tests.cli.test_calibrate_cli import _write_csv
from tests.conftest import UR5_URDF, example_robot
from tests.identification._real_robot import perturbed

COULOMB = np.array([2.0, 2.5, 1.5, 0.6, 0.5, 0.4])
VISCOUS = np.array([3.0, 3.0, 2.0, 0.8, 0.6, 0.5])


def _trajectory(model: dqg.Model, t: np.ndarray, seed: int) -> tuple[np.ndarray, ...]:
    """Sums of three sinusoids per joint (0.1 - 0.6 Hz) and their exact derivatives."""
    rng = np.random.default_rng(seed)
    n = model.n
    w = 2 * np.pi * rng.uniform(0.1, 0.6, (3, n))
    a = rng.uniform(0.2, 0.5, (3, n)) / 3
    phase = rng.uniform(0, 2 * np.pi, (3, n))
    arg = w[None] * t[:, None, None] + phase[None]
    q = (a * np.sin(arg)).sum(1)
    qd = (a * w * np.cos(arg)).sum(1)
    qdd = -(a * w**2 * np.sin(arg)).sum(1)
    return q, qd, qdd


@pytest.fixture(scope="module")
def moving() -> dict[str, object]:
    prior = dqg.load(example_robot(UR5_URDF))
    real = perturbed(prior, np.random.default_rng(4), 0.15, 0.01)
    t = np.arange(0.0, 40.0, 0.004)  # 250 Hz, 40 s
    q, qd, qdd = _trajectory(prior, t, 9)
    tau = real.inverse_dynamics(q, qd, qdd) + COULOMB * np.sign(qd) + VISCOUS * qd
    return {"prior": prior, "real": real, "t": t, "q": q, "qd": qd, "qdd": qdd, "tau": tau}


def _held_out(cal: dqg.Calibration, real: dqg.Model) -> float:
    """The corrected model's gravity against the real robot's at other poses, relative."""
    q = np.random.default_rng(1).uniform(-1.0, 1.0, (200, real.n))
    truth = real.gravity_torques(q)
    return float(np.sqrt(np.mean((cal.model.gravity_torques(q) - truth) ** 2)) / np.std(truth))


def test_the_prior_motion_removed_recovers_gravity(moving: dict[str, object]) -> None:
    prior, real = moving["prior"], moving["real"]
    assert isinstance(prior, dqg.Model) and isinstance(real, dqg.Model)
    q, qd, qdd, tau = (np.asarray(moving[k]) for k in ("q", "qd", "qdd", "tau"))
    args = {"qd": qd, "gains": False, "offsets": False}
    still = dqg.calibrate(prior, q, tau, **args)
    moved = dqg.calibrate(prior, q, tau, qdd=qdd, **args)
    assert still.dynamics == "none" and moved.dynamics == "prior"
    # the real robot's inertias are the prior's about each centre of mass, so taking the
    # prior's motion off leaves only what the centroids change (small): near exact
    assert _held_out(moved, real) < 0.02 < _held_out(still, real)
    np.testing.assert_allclose(moved.coulomb, COULOMB, rtol=0.05)
    # the corrected model predicts the moving robot's efforts
    predicted = moved.signal(q, qd, qdd)
    assert np.sqrt(np.mean((predicted - tau) ** 2)) < 0.02 * np.std(tau)
    # and the torque of a signal with the motion and friction taken off is its gravity
    np.testing.assert_allclose(
        moved.torque(tau[:50], qd[:50], qdd[:50], q=q[:50]),
        moved.model.gravity_torques(q[:50]),
        atol=0.05 * np.abs(tau).max(),
    )


def test_dynamics_arguments_are_checked(moving: dict[str, object]) -> None:
    prior = moving["prior"]
    assert isinstance(prior, dqg.Model)
    q, tau = np.asarray(moving["q"])[:50], np.asarray(moving["tau"])[:50]
    with pytest.raises(dqg.InputError, match="qd and qdd not given"):
        dqg.calibrate(prior, q, tau, dynamics="prior")
    with pytest.raises(dqg.InputError, match="dynamics must be one of"):
        dqg.calibrate(prior, q, tau, dynamics="inertia")
    with pytest.raises(dqg.InputError, match="qdd"):
        dqg.calibrate(prior, q, tau, qd=q, qdd=q[:10])


def test_a_log_with_times_is_differentiated_on_the_command_line(
    moving: dict[str, object], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    prior = moving["prior"]
    assert isinstance(prior, dqg.Model)
    t, q, tau = (np.asarray(moving[k]) for k in ("t", "q", "tau"))
    data = tmp_path / "log.csv"
    _write_csv(data, prior, {"t": t, "q": q, "tau": tau})
    urdf = str(example_robot(UR5_URDF))
    status = main(["calibrate", urdf, str(data), "--no-gains", "--json"])
    captured = capsys.readouterr()
    assert status in (0, 1), captured.err
    assert "derived from column 't'" in captured.err and "rows kept" in captured.err
    doc = json.loads(captured.out)
    with_exact = dqg.calibrate(
        prior,
        q,
        tau,
        qd=np.asarray(moving["qd"]),
        qdd=np.asarray(moving["qdd"]),
        gains=False,
    )
    # the derived rates give the friction the exact ones give
    for j, name in enumerate(prior.joint_names):
        assert doc["coulomb"][name] == pytest.approx(with_exact.coulomb[j], rel=0.05, abs=0.05)
    # --dynamics none on the same log: a robot at rest, and --cutoff without t is refused
    assert main(["calibrate", urdf, str(data), "--no-gains", "--dynamics", "none"]) in (0, 1)
    still = tmp_path / "still.csv"
    _write_csv(still, prior, {"q": q[:100], "tau": tau[:100]})
    assert main(["calibrate", urdf, str(still), "--no-gains", "--cutoff", "5"]) == 2
    assert "no 't' column" in capsys.readouterr().err


def test_columns_of_other_commands_are_accepted_with_a_note(
    moving: dict[str, object], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    prior = moving["prior"]
    assert isinstance(prior, dqg.Model)
    rng = np.random.default_rng(2)
    q = rng.uniform(-1, 1, (60, prior.n))
    tau = prior.gravity_torques(q, payload={"tool0": dqg.Centroid(1.5, (0.0, 0.02, 0.05))})
    direction = np.tile([1.0, -1.0], 30)
    data = tmp_path / "poses.csv"
    _write_csv(data, prior, {"q": q, "tau": tau, "qd": 0.1 * q, "direction": direction})
    urdf = str(example_robot(UR5_URDF))
    assert main(["identify-payload", urdf, str(data), "--link", "tool0", "--json"]) == 0
    captured = capsys.readouterr()
    assert "'qd_', 'direction' read but not used" in captured.err
    assert json.loads(captured.out)["mass"] == pytest.approx(1.5, rel=1e-6)
    assert main(["calibrate", urdf, str(data), "--no-gains"]) in (0, 1)
    assert "'direction' read but not used" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    _write_csv(bad, prior, {"q": q, "tau": tau, "direction": 0.5 * direction})
    assert main(["identify-payload", urdf, str(bad), "--link", "tool0"]) == 2
    assert "-1 or 1" in capsys.readouterr().err
