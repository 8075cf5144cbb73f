"""Plots of envelopes and sweeps with matplotlib (the optional extra ``plot``), imported
only when a plot is drawn; no pyplot global state."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    pass

from .._bounds import without_noise
from .._files import write_file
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


def plot_envelope(
    envelope: TorqueEnvelope, path: str | os.PathLike[str], *, title: str | None = None
) -> None:
    """Bar chart of ``envelope.max_abs`` per joint, saved to ``path`` (PNG, or any format
    matplotlib infers from the suffix)."""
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
    ax.set_ylabel(f"peak holding effort {_unit_label(envelope.units)}")
    ax.set_title(title or "Peak gravity effort over the joint ranges")
    ax.margins(y=0.12)
    ax.grid(axis="y", alpha=0.3)
    _save(fig, path)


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
