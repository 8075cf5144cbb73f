"""Velocities and accelerations of a log: exact derivatives of known motions as the oracle."""

from __future__ import annotations

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.identification.logs import default_cutoff, differentiate_log


def _motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two joints: sums of sinusoids below 2 Hz, and their exact derivatives."""
    w = 2 * np.pi * np.array([[0.3, 1.1], [0.7, 1.9]])
    a = np.array([[0.8, 0.2], [0.5, 0.1]])
    q = np.stack([(a[j] * np.sin(w[j] * t[:, None])).sum(1) for j in range(2)], 1)
    qd = np.stack([(a[j] * w[j] * np.cos(w[j] * t[:, None])).sum(1) for j in range(2)], 1)
    qdd = np.stack([-(a[j] * w[j] ** 2 * np.sin(w[j] * t[:, None])).sum(1) for j in range(2)], 1)
    return q, qd, qdd


@pytest.mark.parametrize("rate", [100.0, 1000.0])
def test_derivatives_of_a_smooth_motion(rate: float) -> None:
    t = np.arange(0.0, 10.0, 1.0 / rate)
    q, qd, qdd = _motion(t)
    log = differentiate_log(t, q)
    assert log.cutoff_hz == pytest.approx(default_cutoff(rate))
    fq, fqd, fqdd = log
    k = log.keep
    assert 0.8 * len(t) < k.sum() < len(t)
    np.testing.assert_allclose(fq, q[k], atol=2e-4 * np.abs(q).max())
    np.testing.assert_allclose(fqd, qd[k], atol=2e-3 * np.abs(qd).max())
    np.testing.assert_allclose(fqdd, qdd[k], atol=1e-2 * np.abs(qdd).max())


def test_no_phase_lag() -> None:
    """A filter run once would delay the motion; forwards and backwards, the peak of the
    cross-correlation with the exact velocity is at lag 0."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 20.0, 0.002)
    q, qd, _ = _motion(t)
    log = differentiate_log(t, q + 1e-4 * rng.normal(size=q.shape), cutoff_hz=5.0)
    est, exact = log[1][:, 0], qd[log.keep, 0]
    lags = np.arange(-20, 21)
    corr = [np.dot(np.roll(est, lag)[50:-50], exact[50:-50]) for lag in lags]
    assert lags[int(np.argmax(corr))] == 0


def test_noise_is_filtered() -> None:
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 10.0, 0.001)
    q, _, qdd = _motion(t)
    noisy = q + 2e-5 * rng.normal(size=q.shape)  # an encoder's resolution
    naive = np.gradient(np.gradient(noisy, t, axis=0), t, axis=0)
    log = differentiate_log(t, noisy, cutoff_hz=5.0)
    err = np.sqrt(np.mean((log[2] - qdd[log.keep]) ** 2))
    assert err < 0.01 * np.sqrt(np.mean((naive - qdd) ** 2))
    assert err < 0.02 * np.abs(qdd).max()


def test_gaps_and_steps_back_cut_the_log() -> None:
    t = np.arange(0.0, 6.0, 0.001)
    q, _, qdd = _motion(t)
    # a gap of 0.1 s, and a step back in time (a logger restarted)
    t2 = np.concatenate([t[:2000], t[2100:4000], t[3990:]])
    q2 = np.concatenate([q[:2000], q[2100:4000], q[3990:]])
    qdd2 = np.concatenate([qdd[:2000], qdd[2100:4000], qdd[3990:]])
    log = differentiate_log(t2, q2)
    assert any("gap" in note for note in log.notes)
    assert any("stops increasing" in note for note in log.notes)
    # rows next to each cut are dropped, and every row kept is right
    cut = 2000
    assert not log.keep[cut - 5 : cut + 5].any()
    np.testing.assert_allclose(log[2], qdd2[log.keep], atol=1e-2 * np.abs(qdd).max())


def test_bad_input_is_named() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    q = np.zeros((100, 2))
    with pytest.raises(dqg.InputError, match="cutoff_hz"):
        differentiate_log(t, q, cutoff_hz=60.0)
    with pytest.raises(dqg.InputError, match=r"non-finite.*row 3"):
        differentiate_log(t, np.where(np.arange(100)[:, None] == 3, np.nan, q))
    with pytest.raises(dqg.InputError, match="shape"):
        differentiate_log(t, np.zeros((99, 2)))
    with pytest.raises(dqg.InputError, match="never increases"):
        differentiate_log(np.zeros(100), q)
    with pytest.raises(dqg.InputError, match="no row"):
        differentiate_log(t[:20], q[:20], cutoff_hz=1.0)
