"""Timing helpers of the benchmarks: best-of-repeats per call, loops, CPU load marks."""

from __future__ import annotations

import gc
import math
import os
import resource
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


Array = np.ndarray
Loop = Callable[[int], float]  # run `calls` calls and return the elapsed seconds


@dataclass
class Settings:
    repeats: int = 7
    budget: float = 0.2  # seconds of work per repeat
    max_calls: int = 20_000
    loop_configs: int = 20_000  # configurations in the Python loop over Pinocchio
    peers: bool = True
    cli_repeats: int = 3


def per_call(loop: Loop, s: Settings, *, max_calls: int | None = None) -> float:
    """Best time per call of ``loop`` over ``s.repeats`` repeats, after a warm-up."""
    cap = s.max_calls if max_calls is None else max_calls
    loop(1)
    probe = min(loop(1), loop(1))
    calls = int(min(cap, max(1, s.budget / max(probe, 1e-9))))
    repeats = s.repeats if probe * calls < 2 * s.budget else max(3, s.repeats // 2)
    best = math.inf
    gc.disable()
    try:
        for _ in range(repeats):
            best = min(best, loop(calls) / calls)
    finally:
        gc.enable()
    return best


def _cycle(items: Sequence[Any], calls: int) -> list[Any]:
    return [items[i % len(items)] for i in range(calls)]


def cpu_marks() -> tuple[float, float, float]:
    """(wall s, busy CPU s of the whole machine, CPU s of this process and its children)."""
    busy = math.nan
    try:
        with open("/proc/stat", encoding="ascii") as f:
            fields = [int(x) for x in f.readline().split()[1:8]]
        user, nice, system, _idle, _iowait, irq, softirq = fields
        busy = (user + nice + system + irq + softirq) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError):
        pass
    me = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    own = me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime
    return time.perf_counter(), busy, own


def others_load(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    """Average number of cores that other processes kept busy between two marks."""
    return max(0.0, (b[1] - a[1]) - (b[2] - a[2])) / max(b[0] - a[0], 1e-9)


def loop_kernel(kernel: Callable[..., Any], qs: Sequence[Array], out: Array) -> Loop:
    def run(calls: int) -> float:
        seq = _cycle(qs, calls)
        t0 = time.perf_counter()
        for q in seq:
            kernel(q, out)
        return time.perf_counter() - t0

    return run


def loop_call(fn: Callable[[Any], Any], qs: Sequence[Any]) -> Loop:
    def run(calls: int) -> float:
        seq = _cycle(qs, calls)
        t0 = time.perf_counter()
        for q in seq:
            fn(q)
        return time.perf_counter() - t0

    return run


def loop_batch(fn: Callable[..., Any], *args: Any) -> Loop:
    """``calls`` calls of ``fn(*args)``: one whole batch per call."""

    def run(calls: int) -> float:
        t0 = time.perf_counter()
        for _ in range(calls):
            fn(*args)
        return time.perf_counter() - t0

    return run
