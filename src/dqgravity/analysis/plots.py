"""Plots of envelopes and sweeps with matplotlib (the optional extra ``plot``), imported
only when a plot is drawn; no pyplot global state."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    pass

from .._bounds import without_noise
from .._errors import InputError
from .._files import write_file
from .._typing import Array
from .envelope import TorqueEnvelope
from .sweep import TorqueSweep

__all__ = ["plot_envelope", "plot_sweep"]


def _figure(width: float = 7.0) -> Any:
    """A matplotlib Figure with the Agg canvas, without pyplot's global state."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise ImportError("plotting needs matplotlib: pip install 'dqgravity[plot]'") from None
    fig = Figure(figsize=(width, 4.2), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: str | os.PathLike[str]) -> None:
    """Save ``fig`` in the format of ``path``'s suffix (matplotlib's default without one),
    complete or not at all (:mod:`dqgravity._files`)."""
    suffix = os.path.splitext(os.fspath(path))[1].lstrip(".").lower()
    write_file(path, lambda f: fig.savefig(f, format=suffix or None))


def _unit_label(units: tuple[str, ...]) -> str:
    kinds = sorted(set(units), key=units.index)
    return " / ".join(f"[{u}]" for u in kinds)


#: The ``gid`` of the marks of the motors' holding limits on an envelope plot.
LIMIT_GID = "holding-limits"


def plot_envelope(
    envelope: TorqueEnvelope,
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
    limits: ArrayLike | None = None,
) -> None:
    """Bar chart of ``envelope.max_abs`` per joint, saved to ``path`` (PNG, or any format
    matplotlib infers from the suffix).

    ``limits`` (n,), the motors' holding limits (:func:`dqgravity.holding_limits`), draws
    each finite one as a line across its joint's bar, red where the peak exceeds it; NaN
    (no motor) and inf (no limit) draw nothing."""
    n = len(envelope.joint_names)
    fig = _figure(width=max(7.0, 0.35 * n + 2.0))
    ax = fig.subplots()
    x = np.arange(n)
    peaks = without_noise(envelope.max_abs)
    bars = ax.bar(x, peaks, color="#3b6ea5")
    # a value above each bar while they fit; beyond, the bars speak and labels would collide
    if n <= 12:
        for bar, value, unit in zip(bars, peaks, envelope.units, strict=True):
            ax.annotate(
                f"{value:.3g} {unit}",
                (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                ha="center",
                va="bottom",
                fontsize=8 if n <= 8 else 7,
                rotation=0 if n <= 8 else 90,
                xytext=(0, 2),
                textcoords="offset points",
            )
    long_names = max((len(name) for name in envelope.joint_names), default=0) > 8
    rotation = 0 if n <= 6 and not long_names else (45 if n <= 16 else 90)
    ax.set_xticks(
        x,
        envelope.joint_names,
        rotation=rotation,
        ha="right" if rotation == 45 else "center",
        fontsize=8 if n <= 16 else 6,
    )
    if limits is not None:
        _draw_limits(ax, bars, peaks, limits)
    ax.set_ylabel(f"peak holding effort {_unit_label(envelope.units)}")
    ax.set_title(title or "Peak gravity effort over the joint ranges")
    ax.margins(y=0.12)
    ax.grid(axis="y", alpha=0.3)
    _save(fig, path)


def _draw_limits(ax: Any, bars: Any, peaks: Array, limits: ArrayLike) -> None:
    """A line across each bar at its motor's finite holding limit: black where the motor
    holds the peak, red where it does not; one legend entry per kind drawn."""
    lim = np.asarray(limits, dtype=float)
    if lim.shape != peaks.shape:
        raise InputError(f"limits must have shape {peaks.shape}, one per joint, got {lim.shape}")
    shown = np.flatnonzero(np.isfinite(lim))
    if not shown.size:
        return
    rects = list(bars)
    left = np.array([rects[i].get_x() for i in shown])
    width = np.array([rects[i].get_width() for i in shown])
    short = peaks[shown] > lim[shown]
    colors = np.where(short, "#c0392b", "#222222")
    ax.hlines(
        lim[shown],
        left - 0.15 * width,
        left + 1.15 * width,
        colors=list(colors),
        linewidths=2.0,
        gid=LIMIT_GID,
        zorder=3,
    )
    # legend entries for the kinds present (proxy artists: the collection has two colours)
    from matplotlib.lines import Line2D

    handles = []
    if (~short).any():
        handles.append(Line2D([], [], color="#222222", lw=2.0, label="motor holding limit"))
    if short.any():
        handles.append(Line2D([], [], color="#c0392b", lw=2.0, label="limit below the peak"))
    ax.legend(handles=handles, fontsize=8, loc="upper right")


def plot_sweep(
    sweep: TorqueSweep, path: str | os.PathLike[str], *, title: str | None = None
) -> None:
    """Every joint's effort against the swept joint's position, saved to ``path``."""
    fig = _figure()
    ax = fig.subplots()
    for i, name in enumerate(sweep.joint_names):
        ax.plot(sweep.values, sweep.torques[:, i], label=f"{name} [{sweep.units[i]}]")
    unit = "m" if sweep.units[sweep.index] == "N" else "rad"
    ax.set_xlabel(f"{sweep.joint} [{unit}]")
    ax.set_ylabel(f"holding effort {_unit_label(sweep.units)}")
    ax.set_title(title or f"Gravity efforts while {sweep.joint} sweeps its range")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncols=2 if len(sweep.joint_names) > 6 else 1)
    _save(fig, path)
