"""The project's speed targets, each checked against one benchmark run: PASS or FAIL.

Every ratio compares figures measured side by side in the same process (or, for start-up,
in fresh processes on the same machine), so that it holds on any CPU.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from report import fmt_time

__all__ = ["Verdicts", "check_targets"]

#: ``kernel(q, out)`` per call / Pinocchio's ``computeGeneralizedGravity`` per call.
KERNEL_VS_PINOCCHIO = 0.35
#: ``gravity_torques(q)`` per call / Pinocchio's per call.
API_VS_PINOCCHIO = 1.0
#: UR5 batch of 100,000: throughput over a Python loop of Pinocchio calls.
BATCH_VS_PINOCCHIO_LOOP = 20.0
#: 100,000-joint chain: time per joint / Pinocchio's time per joint on a 100-joint chain.
CHAIN_PER_JOINT_VS_PINOCCHIO = 0.5
#: Chains: the time of 10x more joints / the time of the smaller chain.
CHAIN_SCALING = 12.0
#: Process peak (loading the 100,000-joint URDF included) [MiB].
CHAIN_PEAK_MIB = 1024.0
#: Fresh process: import, load("ur5"), first gravity_torques, compile, first kernel call,
#: beyond importing NumPy [s].
START_UP = 0.300


@dataclass
class Verdicts:
    lines: list[str] = field(default_factory=list)

    def check(self, ok: bool, text: str) -> None:
        self.lines.append(f"{'PASS' if ok else 'FAIL'}: {text}")

    @property
    def passed(self) -> int:
        return sum(line.startswith("PASS") for line in self.lines)

    @property
    def failed(self) -> int:
        return sum(line.startswith("FAIL") for line in self.lines)


def check_targets(
    times: dict[tuple[str, str], float],
    labels: list[str],
    scale: list[dict[str, float]],
    start: dict[str, float],
    batch: int,
) -> Verdicts:
    """The verdicts of one run: ``times`` (robot, key) -> seconds per configuration."""
    v = Verdicts()
    t: Callable[[str, str], Any] = lambda lab, key: times.get((lab, key))  # noqa: E731
    for lab in labels:
        pin = t(lab, "Pinocchio")
        if pin is None or lab.startswith("chain"):
            continue
        r = t(lab, "kernel") / pin
        v.check(
            r <= KERNEL_VS_PINOCCHIO,
            f"{lab}: kernel(q, out) {fmt_time(t(lab, 'kernel'))} = {r:.2f}x Pinocchio "
            f"({fmt_time(pin)}); target <= {KERNEL_VS_PINOCCHIO}x",
        )
        r = t(lab, "api") / pin
        v.check(
            r <= API_VS_PINOCCHIO,
            f"{lab}: gravity_torques(q) {fmt_time(t(lab, 'api'))} = {r:.2f}x Pinocchio; "
            f"target <= {API_VS_PINOCCHIO}x",
        )
    loop = t("UR5", "Pinocchio_loop")
    if loop is not None:
        x = loop / t("UR5", "api_batch")
        xk = loop / t("UR5", "kernel_batch")
        v.check(
            min(x, xk) >= BATCH_VS_PINOCCHIO_LOOP,
            f"UR5 batch of {batch:,}: gravity_torques(Q) has {x:.1f}x and kernel(Q, out) "
            f"{xk:.1f}x the throughput of a Python loop over Pinocchio; target >= "
            f"{BATCH_VS_PINOCCHIO_LOOP:.0f}x",
        )
    by_n = {int(r["n"]): r for r in scale}
    pin100 = t("chain 100", "Pinocchio")
    if 100_000 in by_n and pin100 is not None:
        ours = by_n[100_000]["per_call"] / 100_000
        theirs = pin100 / 100
        v.check(
            ours / theirs <= CHAIN_PER_JOINT_VS_PINOCCHIO,
            f"chain 100,000: {fmt_time(ours)} a joint = {ours / theirs:.2f}x Pinocchio's "
            f"{fmt_time(theirs)} a joint on the 100-joint chain; target <= "
            f"{CHAIN_PER_JOINT_VS_PINOCCHIO}x",
        )
    if 100_000 in by_n:
        peak = max(by_n[100_000]["peak_mib"], by_n[100_000]["hwm_mib"])
        v.check(
            peak < CHAIN_PEAK_MIB,
            f"chain 100,000: process peak {peak:.0f} MiB, loading the URDF included; "
            f"target < {CHAIN_PEAK_MIB:.0f} MiB",
        )
    ratios = [r["ratio"] for r in scale if not math.isnan(r["ratio"])]
    if ratios:
        worst = max(ratios)
        v.check(
            worst <= CHAIN_SCALING,
            f"chains 10 -> 100,000 joints: each 10x more joints costs at most {worst:.2f}x "
            f"the time; target <= {CHAIN_SCALING:.0f}x",
        )
    if "beyond_numpy" in start:
        v.check(
            start["beyond_numpy"] <= START_UP and not start["jit"],
            f"fresh process: import, load('ur5'), first gravity_torques(q), compile() and "
            f"the first kernel call take {start['beyond_numpy'] * 1e3:.0f} ms beyond "
            f"importing NumPy; no JIT imported: {not start['jit']}; target <= "
            f"{START_UP * 1e3:.0f} ms",
        )
    return v
