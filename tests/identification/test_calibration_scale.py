"""Calibration at scale: the fit in chunks against a direct least-squares solve, sizes
refused or out of memory as the library's errors, and memory that does not grow with the
number of poses."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.identification import reduced
from tests.conftest import UR5_URDF, example_robot

from ._real_robot import RealRobot, calibrate_simulated, simulate

FIELDS = ("gains", "gains_std", "offsets", "offsets_std", "coulomb", "viscous", "residual_rms")


def _calibrate(sim: RealRobot, weights: np.ndarray | None) -> dqg.Calibration:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dqg.PlausibilityWarning)
        return calibrate_simulated(sim, weights=weights)


def _direct_step(sim: RealRobot, cal: dqg.Calibration, w: np.ndarray) -> tuple[np.ndarray, ...]:
    """One Gauss-Newton step of the signal residuals from ``cal``, on the whole (K n) rows at
    once, built from the public regressor: ``(step, std, cost before, cost after)`` for the
    unknowns (beta, 1/gain, coulomb/gain, viscous/gain, offset) that ``cal`` fitted."""
    robot, k, n = sim.prior, *sim.q.shape
    y = robot.gravity_regressor(sim.q)  # (K, n, 4 L)
    y1 = y @ np.linalg.pinv(cal.base_matrix)  # Y = Y_1 B
    y_p = np.where(
        sim.mounted[:, None],
        robot.gravity_torques(sim.q, payload=sim.payload) - robot.gravity_torques(sim.q),
        0.0,
    )
    fitted = {
        "gain": ~np.isnan(cal.gains_std),
        "coulomb": ~np.isnan(cal.coulomb_std),
        "viscous": ~np.isnan(cal.viscous_std),
        "offset": ~np.isnan(cal.offsets_std),
    }
    kappa = 1.0 / cal.gains

    def parts(beta: np.ndarray, kap: np.ndarray, c: np.ndarray, v: np.ndarray, o: np.ndarray):
        effort = y1 @ beta + y_p
        residual = sim.signal - (kap * effort + c * np.sign(sim.qd) + v * sim.qd + o)
        return effort, residual

    c1, v1 = cal.coulomb * kappa, cal.viscous * kappa
    x0 = (cal.base_parameters, kappa, c1, v1, cal.offsets)
    effort, residual = parts(*x0)
    eye = np.eye(n)
    jac = np.concatenate(
        [
            kappa[None, :, None] * y1,
            effort[..., None] * eye[:, fitted["gain"]],
            np.sign(sim.qd)[..., None] * eye[:, fitted["coulomb"]],
            sim.qd[..., None] * eye[:, fitted["viscous"]],
            np.broadcast_to(eye[:, fitted["offset"]], (k, n, int(fitted["offset"].sum()))),
        ],
        axis=-1,
    ).reshape(k * n, -1)
    sw = np.sqrt(w.reshape(-1))
    step = np.linalg.lstsq(jac * sw[:, None], residual.reshape(-1) * sw, rcond=None)[0]
    cost = float(np.sum((residual.reshape(-1) * sw) ** 2))
    s2 = cost / (k * n - jac.shape[1])
    std = np.sqrt(np.diag(np.linalg.inv((jac * sw[:, None]).T @ (jac * sw[:, None])) * s2))
    r = len(x0[0])
    x1 = [x.copy() for x in x0]
    x1[0] = x1[0] + step[:r]
    at = r
    for i, kind in enumerate(("gain", "coulomb", "viscous", "offset"), start=1):
        m = int(fitted[kind].sum())
        x1[i][fitted[kind]] += step[at : at + m]
        at += m
    after = float(np.sum((parts(*x1)[1].reshape(-1) * sw) ** 2))
    return step, std, np.array(cost), np.array(after)


def test_the_fit_in_chunks_is_the_direct_least_squares_solution(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    sim = simulate(dqg.load(example_robot(UR5_URDF)), "tool0", k=600, seed=8)
    w = np.random.default_rng(3).uniform(0.5, 2.0, sim.q.shape)
    monkeypatch.setattr(reduced, "CHUNK_ROWS", 10**6)
    whole = _calibrate(sim, w)
    monkeypatch.setattr(reduced, "CHUNK_ROWS", 37)  # 17 chunks
    chunked = _calibrate(sim, w)
    for field in (*FIELDS, "base_parameters", "base_std"):
        a, b = getattr(whole, field), getattr(chunked, field)
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12, err_msg=field)
    assert chunked.warnings == whole.warnings and chunked.undetermined == whole.undetermined
    # the direct solve of all 3600 rows at once finds nothing left to fit ...
    step, std, before, after = _direct_step(sim, chunked, w)
    assert np.all(np.abs(step) < 1e-3 * std)
    assert before - after <= 1e-9 * before
    # ... and the same uncertainty: beta, then 1/gain (std of g = g^2 std of 1/g)
    r = len(chunked.base_parameters)
    np.testing.assert_allclose(chunked.base_std, std[:r], rtol=1e-4)
    fitted = ~np.isnan(chunked.gains_std)
    g = chunked.gains[fitted]
    np.testing.assert_allclose(chunked.gains_std[fitted], g**2 * std[r : r + len(g)], rtol=1e-4)
    np.testing.assert_allclose(chunked.offsets_std, std[-6:], rtol=1e-4)


def test_out_of_memory_and_sizes_over_the_cap_are_input_errors(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    sim = simulate(dqg.load(example_robot(UR5_URDF)), "tool0", k=60, seed=1)

    def full(*args: object) -> None:
        raise MemoryError("Unable to allocate 7.4 GiB for an array with shape (1000000, 6, 41, 4)")

    monkeypatch.setattr(reduced, "link_columns", full)
    with pytest.raises(dqg.InputError, match=r"out of memory .* \(60, 6\).*7\.4 GiB"):
        _calibrate(sim, None)
    monkeypatch.undo()
    monkeypatch.setattr(reduced, "MAX_REDUCED_BYTES", 1000)
    with pytest.raises(dqg.InputError, match=r"6 joints and \d+ links needs about .* MB"):
        _calibrate(sim, None)


# the peak of the child alone: VmHWM starts afresh at exec (as in tests/io/test_urdf.py)
_CHILD = """
import sys
from dqgravity.cli import main
status = main(sys.argv[1:])
peak = int(open("/proc/self/status").read().split("VmHWM:")[1].split()[0])
print(status, peak, file=sys.stderr)
"""


@pytest.mark.slow
def test_calibration_of_200000_rows_stays_small(tmp_path: Path) -> None:
    if not Path("/proc/self/status").exists():
        pytest.skip("no /proc here")
    urdf = example_robot(UR5_URDF)
    prior = dqg.load(urdf)
    sim = simulate(prior, "tool0", k=200_000, seed=4)
    names = [f"{kind}_{j}" for kind in ("q", "tau", "qd") for j in prior.joint_names]
    data = tmp_path / "samples.csv"
    with open(data, "w") as f:
        f.write(",".join([*names, "payload"]) + "\n")
        np.savetxt(
            f, np.column_stack([sim.q, sim.signal, sim.qd, sim.mounted]), fmt="%.9g", delimiter=","
        )
    payload = ["--known-payload", "tool0", "2.0", "0.10", "0.05", "0.08"]
    run = subprocess.run(
        [sys.executable, "-c", _CHILD, "calibrate", str(urdf), str(data), *payload, "--json"],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    status, peak_kib = map(int, run.stderr.split()[-2:])
    assert status == 0, run.stderr
    assert json.loads(run.stdout)["n_samples"] == 200_000
    # the whole process, interpreter, NumPy and SciPy included; the numbers read are 30 MB.
    # Before the fit was reduced in chunks, 200,000 poses took 1.5 GB.
    assert peak_kib < 400 * 1024, peak_kib
