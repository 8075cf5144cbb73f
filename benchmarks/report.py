"""Tables and the machine description printed by the benchmarks."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from machine import cpu_name

Array = np.ndarray


# -- the table -----------------------------------------------------------------------


@dataclass
class Row:
    robot: str
    n: int
    impl: str
    call: str
    configs: str
    per_config: float | None
    ratio: float | None
    diff: str
    note: str = ""


@dataclass
class Results:
    rows: list[Row] = field(default_factory=list)
    notes: dict[str, int] = field(default_factory=dict)
    # (robot, key) -> seconds per configuration
    times: dict[tuple[str, str], float] = field(default_factory=dict)
    # (robot, peer) -> (max |diff|, max |tau|)
    agreement: dict[tuple[str, str], tuple[float, float]] = field(default_factory=dict)

    def note(self, text: str) -> str:
        if text not in self.notes:
            self.notes[text] = len(self.notes) + 1
        return f"[{self.notes[text]}]"


def fmt_time(s: float | None) -> str:
    if s is None:
        return "—"
    if s < 1e-6:
        return f"{s * 1e9:.0f} ns"
    if s < 1e-3:
        return f"{s * 1e6:.3g} µs"
    if s < 1.0:
        return f"{s * 1e3:.3g} ms"
    return f"{s:.3g} s"


def fmt_rate(s: float | None) -> str:
    if s is None:
        return "—"
    rate = 1.0 / s
    for scale, unit in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if rate >= scale:
            return f"{rate / scale:.3g} {unit}/s"
    return f"{rate:.3g} /s"


def fmt_ratio(r: float | None) -> str:
    return "—" if r is None else f"{r:.3g}"


def fmt_diff(d: float) -> str:
    return f"{d:.1e}"


def max_diff(a: Array, b: Array) -> float:
    return float(np.max(np.abs(a - b), initial=0.0))


def print_table(res: Results) -> None:
    header = (
        "robot",
        "n",
        "implementation",
        "call",
        "configs",
        "time/config",
        "configs/s",
        "x Pinocchio",
        "max |diff| [N m]",
        "note",
    )
    cells = [header]
    for r in res.rows:
        cells.append(
            (
                r.robot,
                f"{r.n:,}",
                r.impl,
                r.call,
                r.configs,
                fmt_time(r.per_config),
                fmt_rate(r.per_config),
                fmt_ratio(r.ratio),
                r.diff,
                r.note,
            )
        )
    _markdown(cells, right=(1, 4, 5, 6, 7, 8))


def _markdown(cells: Sequence[Sequence[str]], right: Sequence[int] = ()) -> None:
    widths = [max(len(row[k]) for row in cells) for k in range(len(cells[0]))]

    def line(row: Sequence[str]) -> str:
        parts = [
            c.rjust(w) if k in right else c.ljust(w)
            for k, (c, w) in enumerate(zip(row, widths, strict=True))
        ]
        return "| " + " | ".join(parts) + " |"

    print(line(cells[0]))
    print(
        "|"
        + "|".join(
            ("-" * (w + 1) + ":") if k in right else "-" * (w + 2) for k, w in enumerate(widths)
        )
        + "|"
    )
    for row in cells[1:]:
        print(line(row))


# -- machine ---------------------------------------------------------------------------


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def machine() -> None:
    from dqgravity.fast.core import describe

    fast = describe()
    path = (
        f"{fast['path']}, batch loop for {fast['simd']}, {fast['threads']} threads"
        if fast["available"]
        else f"{fast['path']} ({fast['why']})"
    )
    print(f"platform: {platform.platform()}; CPU: {cpu_name()}; cores: {os.cpu_count()}")
    print(f"dqgravity fast path: {path}")
    dists = (
        ("python", platform.python_version()),
        ("numpy", np.__version__),
        ("dqgravity", _version("dqgravity")),
        ("pinocchio", _version("pin")),
        ("mujoco", _version("mujoco")),
        ("pybullet", _version("pybullet")),
        ("roboticstoolbox", _version("roboticstoolbox-python")),
        ("example-robot-data", _version("example-robot-data")),
    )
    print("versions: " + ", ".join(f"{k} {v}" for k, v in dists))
