"""Velocities and accelerations from a logged trajectory, without phase lag.

A robot's log holds positions sampled in time; calibrating against the efforts of a moving
robot needs ``qd`` and ``qdd`` too. :func:`differentiate_log` puts the positions on a
uniform time grid at the log's median sampling period (linear interpolation: loggers
jitter), low-pass filters them forwards and backwards (a Butterworth filter run by SciPy's
``sosfiltfilt``: the two passes cancel each other's phase, so no row is shifted in time),
differentiates them by central differences on the grid and reads all three back at the
logged times.

Rows whose estimate cannot be trusted are marked, not guessed: the time axis is cut into
segments wherever it stops increasing or jumps (a gap longer than :data:`GAP_FACTOR`
sampling periods and longer than :data:`GAP_CUTOFF_FRACTION` of the cut-off's period), and
the first and last :data:`EDGE_PERIODS` periods of the cut-off frequency of each segment
(where the filter's start-up shows) are left out, as are segments too short to filter.
:attr:`Differentiated.keep` says which rows remain.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError
from .._typing import Array

__all__ = [
    "DEFAULT_CUTOFF_FRACTION",
    "DEFAULT_CUTOFF_HZ",
    "EDGE_PERIODS",
    "FILTER_ORDER",
    "GAP_CUTOFF_FRACTION",
    "GAP_FACTOR",
    "Differentiated",
    "default_cutoff",
    "differentiate_log",
]

#: The default cut-off is ``min(DEFAULT_CUTOFF_HZ, DEFAULT_CUTOFF_FRACTION * rate)``: robot
#: excitation trajectories move below a few hertz, and a tenth of the sampling rate keeps
#: the central differences accurate to about 1 % at the cut-off.
DEFAULT_CUTOFF_HZ = 10.0
DEFAULT_CUTOFF_FRACTION = 0.1
#: The Butterworth filter's order (run twice, forwards and backwards: order 8 in effect).
FILTER_ORDER = 4
#: A step in time longer than this many median sampling periods, and longer than this
#: fraction of the cut-off's period, starts a new segment.
GAP_FACTOR = 5.0
GAP_CUTOFF_FRACTION = 0.1
#: Rows within this many periods of the cut-off frequency of a segment's ends are dropped.
EDGE_PERIODS = 2.0


class Differentiated(tuple[Array, Array, Array]):
    """``(q, qd, qdd)`` of the rows kept, each (rows kept, n); unpacks as a 3-tuple.

    ``keep`` (rows,) marks the rows of the log kept (apply it to the other columns, the
    efforts above all); ``cutoff_hz`` is the filter's cut-off; ``rate_hz`` the median
    sampling rate; ``notes`` says what was dropped and why.
    """

    keep: Array
    cutoff_hz: float
    rate_hz: float
    notes: tuple[str, ...]

    def __new__(
        cls,
        values: tuple[Array, Array, Array],
        keep: Array,
        cutoff_hz: float,
        rate_hz: float,
        notes: tuple[str, ...],
    ) -> Differentiated:
        out = super().__new__(cls, values)
        out.keep, out.cutoff_hz, out.rate_hz, out.notes = keep, cutoff_hz, rate_hz, notes
        return out


def default_cutoff(rate_hz: float) -> float:
    """The cut-off [Hz] used when none is given: ``min(10 Hz, rate / 10)``."""
    return min(DEFAULT_CUTOFF_HZ, DEFAULT_CUTOFF_FRACTION * rate_hz)


def _checked(t: ArrayLike, q: ArrayLike) -> tuple[Array, Array]:
    try:
        ta = np.asarray(t, dtype=float)
        qa = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise InputError("t and q must be arrays of numbers") from None
    if ta.ndim != 1:
        raise InputError(f"t must have shape (rows,), got shape {ta.shape}")
    if qa.ndim == 1:
        qa = qa[:, None]
    if qa.ndim != 2 or qa.shape[0] != ta.shape[0]:
        raise InputError(f"q must have shape ({ta.shape[0]}, n) to match t, got {qa.shape}")
    for name, a in (("t", ta), ("q", qa)):
        bad = np.argwhere(~np.isfinite(a))
        if len(bad):
            raise InputError(f"{name} holds a non-finite value at row {int(bad[0][0])}")
    return ta, qa


def _period(t: Array) -> float:
    """The median step of the increasing steps of ``t`` [s]."""
    forward = np.diff(t)
    forward = forward[forward > 0]
    if len(forward) == 0:
        raise InputError("t never increases: a log needs times in increasing order")
    return float(np.median(forward))


def _segments(t: Array, gap: float) -> tuple[list[tuple[int, int]], list[str]]:
    """Runs ``[start, stop)`` of increasing time without a step over ``gap``, and notes."""
    dt = np.diff(t)
    back, jump = dt <= 0, dt > gap
    notes = []
    if back.any():
        notes.append(f"time stops increasing at {int(back.sum())} row(s); the log is cut there")
    if jump.any():
        notes.append(
            f"{int(jump.sum())} gap(s) longer than {gap * 1e3:.3g} ms; the log is cut there"
        )
    bounds = [0, *(np.flatnonzero(back | jump) + 1).tolist(), len(t)]
    return list(itertools.pairwise(bounds)), notes


def _segment_derivatives(
    sos: Any, t: Array, q: Array, period: float, edge: int
) -> tuple[Array, Array, Array]:
    """``(q, qd, qdd)`` at the times ``t`` of one segment: on a uniform grid of step
    ``period``, filtered forwards and backwards (padded at each end by the odd extension
    over a few edge lengths: SciPy's default pad is too short for a low cut-off), central
    differences, and read back at ``t`` by linear interpolation."""
    from scipy.signal import sosfiltfilt  # type: ignore[import-untyped]

    steps = max(round((t[-1] - t[0]) / period), 2)
    grid = np.linspace(t[0], t[-1], steps + 1)
    h = grid[1] - grid[0]
    on_grid = np.stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])], axis=1)
    filtered = sosfiltfilt(sos, on_grid, axis=0, padlen=min(len(grid) - 1, 3 * edge))
    velocity = np.gradient(filtered, h, axis=0)
    acceleration = np.gradient(velocity, h, axis=0)

    def back(values: Array) -> Array:
        return np.stack([np.interp(t, grid, values[:, j]) for j in range(q.shape[1])], axis=1)

    return back(filtered), back(velocity), back(acceleration)


def differentiate_log(
    t: ArrayLike, q: ArrayLike, *, cutoff_hz: float | None = None
) -> Differentiated:
    """Positions, velocities and accelerations of a logged trajectory, without phase lag.

    ``t`` (rows,) are the sample times [s], ``q`` (rows, n) the logged positions. The
    positions are low-pass filtered forwards and backwards (Butterworth of order
    :data:`FILTER_ORDER`, SciPy's ``sosfiltfilt``) at ``cutoff_hz`` (default
    :func:`default_cutoff` of the median sampling rate), then differentiated twice by
    central differences (module docstring: on a uniform grid at the median period, read
    back at the logged times). Returns a :class:`Differentiated` ``(q, qd, qdd)`` of the rows kept
    (filtered positions, [rad or m], [/s], [/s^2]); its ``keep`` marks them among the rows
    of the log, and ``notes`` says what was dropped: the filter's edges, rows around a gap
    or a step back in time, segments too short to filter.

    >>> t = np.arange(0.0, 4.0, 0.001)
    >>> log = differentiate_log(t, np.sin(t)[:, None])
    >>> q, qd, qdd = log
    >>> bool(np.allclose(qdd[:, 0], -np.sin(t[log.keep]), atol=1e-3))
    True
    """
    from scipy.signal import butter

    ta, qa = _checked(t, q)
    period = _period(ta)
    rate = 1.0 / period
    cutoff = default_cutoff(rate) if cutoff_hz is None else cutoff_hz
    if not (isinstance(cutoff, (int, float)) and 0.0 < float(cutoff) < 0.5 * rate):
        raise InputError(
            f"cutoff_hz must be a frequency between 0 and half the sampling rate "
            f"({0.5 * rate:g} Hz), got {cutoff_hz!r}"
        )
    cutoff = float(cutoff)
    segments, notes = _segments(ta, max(GAP_FACTOR * period, GAP_CUTOFF_FRACTION / cutoff))
    sos = butter(FILTER_ORDER, cutoff, fs=rate, output="sos")
    edge = math.ceil(EDGE_PERIODS * rate / cutoff)
    keep = np.zeros(len(ta), dtype=bool)
    qf, qd, qdd = (np.zeros_like(qa) for _ in range(3))
    short = 0
    for start, stop in segments:
        span = ta[stop - 1] - ta[start]
        if span <= max(2 * EDGE_PERIODS / cutoff, 3 * (2 * FILTER_ORDER + 1) * period):
            short += stop - start
            continue
        rows = slice(start, stop)
        qf[rows], qd[rows], qdd[rows] = _segment_derivatives(sos, ta[rows], qa[rows], period, edge)
        inner = (ta[rows] >= ta[start] + EDGE_PERIODS / cutoff) & (
            ta[rows] <= ta[stop - 1] - EDGE_PERIODS / cutoff
        )
        keep[rows] = inner
    if short:
        notes.append(f"{short} row(s) in segments too short to filter dropped")
    dropped = len(ta) - int(keep.sum()) - short
    if dropped:
        notes.append(
            f"{dropped} row(s) within {EDGE_PERIODS:g} cut-off periods of a segment's ends "
            "dropped (the filter's edges)"
        )
    if not keep.any():
        raise InputError(
            f"no row of the log can be differentiated: {len(ta)} rows at {rate:g} Hz, "
            f"cut-off {float(cutoff):g} Hz needs more than {2 * edge} rows in a segment"
        )
    return Differentiated((qf[keep], qd[keep], qdd[keep]), keep, float(cutoff), rate, tuple(notes))
