"""Gravity torques: dqgravity against Pinocchio, MuJoCo, PyBullet and the Robotics Toolbox.

    python benchmarks/bench_gravity.py            # the full run (a few minutes on 2 cores)
    python benchmarks/bench_gravity.py --quick    # fewer and shorter repeats, a smoke run
    python benchmarks/bench_gravity.py --no-peers # dqgravity only

Robots: UR5, Panda and Talos (``talos_full_v2.urdf``, 44 revolute joints in a fixed-base
tree) from example-robot-data, and serial chains of 10 to 100,000 revolute joints written
by :func:`make_chain_urdf.write_chain_urdf`. Gravity is (0, 0, -9.81) m/s^2 in the base
frame everywhere; configurations are uniform within the joint limits (``[-pi, pi]`` where
a joint has none). What is timed, per call (one configuration unless it says batch):

- dqgravity ``kernel(q, out)`` with ``kernel = robot.compile()``: the real-time path;
- dqgravity ``robot.gravity_torques(q)``: the public call, input checks included;
- dqgravity batches ``robot.gravity_torques(Q)`` and ``kernel(Q, out)``, Q of shape
  (N, n) with N = 100,000 configurations (N n <= 1e7 for long chains); batches with
  enough work run on every core, the peers below on one (the table reports how many
  cores a batch actually got: CPU time / wall time);
- Pinocchio ``computeGeneralizedGravity(model, data, q)``, one call and a Python loop over
  a batch (each q already in Pinocchio's order);
- MuJoCo: ``d.qpos[:] = q``, ``mj_kinematics``, ``mj_comPos`` and ``mj_rne(m, d, 0, res)``
  with ``qvel = 0`` (what ``qfrc_bias`` needs, without the rest of ``mj_forward``), on
  the URDF compiled by MuJoCo (visuals and collisions stripped, ``boundmass=1e-9``);
- PyBullet ``calculateInverseDynamics(body, q, 0, 0)`` with lists made beforehand, on the
  same stripped URDF loaded with ``useFixedBase=True``;
- Robotics Toolbox for Python ``robot.gravload(q)`` on the same file (UR5 and Panda only:
  its import takes seconds and its calls milliseconds).

Each time is the best of several repeats (7; 3 for slow calls) of a loop of 20,000 calls,
or of a fifth of a second of work if that is fewer, cycling over up to 64 pre-made
arrays, after a warm-up, with the garbage collector off; the Python loop's own overhead
is in every row alike. "x Pinocchio" divides a time per configuration by Pinocchio's
time per call in the same process (below 1: faster than Pinocchio). "max |diff|" is the
largest difference in N m (or N) from ``robot.gravity_torques`` over 8 configurations.

Then: an ablation (the same numba kernel written with 4x4 homogeneous matrices,
``_matrix_kernel.py``, against the dual-quaternion kernel ``dqgravity.fast.kernels``, both
called raw, serial batches); the chains' scaling, each size in a fresh process that also
reports its peak resident memory (``ru_maxrss`` and ``VmHWM``); and the start-up time of
``dqgravity torques ur5`` as a subprocess with a cold and a warm numba cache. PASS/FAIL
lines for the project's targets close the output.
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import dqgravity as dqg

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from machine import cpu_name
from make_chain_urdf import write_chain_urdf
from peer_urdf import stripped_urdf

Array = np.ndarray
Cells = list[tuple[str, ...]]
Loop = Callable[[int], float]  # run `calls` calls and return the elapsed seconds

CHAINS = (10, 100, 1_000, 10_000, 100_000)
BATCH = 100_000
BATCH_WORK = 10_000_000  # N n at most, for long chains
AGREE = 8  # configurations compared with every peer
PIN_MAX_JOINTS = 100
MUJOCO_MAX_JOINTS = 1_000
PYBULLET_MAX_JOINTS = 1_000
RTB_ROBOTS = ("UR5", "Panda")
CLI_ARGS = ("torques", "ur5", "--q", "0.1", "0.2", "0.3", "0.4", "0.5", "0.6")
GRAVITY = (0.0, 0.0, -9.81)


@dataclass
class Settings:
    repeats: int = 7
    budget: float = 0.2  # seconds of work per repeat
    max_calls: int = 20_000
    loop_configs: int = 20_000  # configurations in the Python loop over Pinocchio
    peers: bool = True
    cli_repeats: int = 3


class Skipped(Exception):
    """A peer that is not run on this robot; the message becomes a footnote."""


# -- timing --------------------------------------------------------------------------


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


def loop_raw(
    fn: Callable[..., Any], plan: Array, g0: Array, qs: Sequence[Array], out: Array
) -> Loop:
    def run(calls: int) -> float:
        seq = _cycle(qs, calls)
        t0 = time.perf_counter()
        for q in seq:
            fn(plan, g0, q, out)
        return time.perf_counter() - t0

    return run


# -- robots --------------------------------------------------------------------------


@dataclass
class Spec:
    label: str
    path: Path
    chain: bool = False


def robots_dir() -> Path | None:
    for key in ("purelib", "platlib"):
        d = Path(sysconfig.get_paths()[key]) / "cmeel.prefix/share/example-robot-data/robots"
        if d.is_dir():
            return d
    return None


def random_configs(robot: dqg.Model, count: int, seed: int) -> Array:
    lower = np.where(np.isfinite(robot.joint_lower), robot.joint_lower, -math.pi)
    upper = np.where(np.isfinite(robot.joint_upper), robot.joint_upper, math.pi)
    return np.random.default_rng(seed).uniform(lower, upper, (count, robot.n))


@contextmanager
def quiet_fds() -> Iterator[None]:
    """Silence what C libraries print on file descriptors 1 and 2 (PyBullet's banners)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = (os.dup(1), os.dup(2))
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


# -- peers: each gives torques(q) in our joint order and a single-call loop --------------


@dataclass
class Peer:
    label: str
    call: str
    torques: Callable[[Array], Array]
    loop: Callable[[Sequence[Array]], Loop]
    batch_loop: Callable[[Sequence[Array]], Loop] | None = None
    close: Callable[[], None] = lambda: None
    order: Array | None = None  # our index of the peer's k-th joint


def pinocchio_peer(robot: dqg.Model, spec: Spec) -> Peer:
    if robot.n > PIN_MAX_JOINTS:
        raise Skipped(
            f"Pinocchio is run up to {PIN_MAX_JOINTS} joints: its Data for an n-joint chain "
            "grows about as n^3 (70 MB at 100 joints, ~24 GB at 1,000)"
        )
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(spec.path))
    data = model.createData()
    slots: list[tuple[int, int, int, int]] = []  # ours, idx_q, nq, idx_v
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nv != 1:
            raise Skipped(f"Pinocchio: joint {model.names[j]} has nv={jm.nv}")
        slots.append((robot.joint_index(model.names[j]), jm.idx_q, jm.nq, jm.idx_v))
    if len(slots) != robot.n:
        raise Skipped(f"Pinocchio has {len(slots)} joints, dqgravity {robot.n}")
    ours = np.array([s[0] for s in slots])
    iv = np.array([s[3] for s in slots])
    neutral = pin.neutral(model)

    def to_pin(q: Array) -> Array:
        qp = neutral.copy()
        for i, a, nq, _ in slots:
            if nq == 2:  # continuous: (cos q, sin q)
                qp[a : a + 2] = (math.cos(q[i]), math.sin(q[i]))
            else:
                qp[a] = q[i]
        return qp

    gravity = pin.computeGeneralizedGravity

    def torques(q: Array) -> Array:
        out = np.empty(robot.n)
        out[ours] = gravity(model, data, to_pin(q))[iv]
        return out

    def loop(qs: Sequence[Array]) -> Loop:
        qps = [to_pin(q) for q in qs]

        def run(calls: int) -> float:
            seq = _cycle(qps, calls)
            t0 = time.perf_counter()
            for q in seq:
                gravity(model, data, q)
            return time.perf_counter() - t0

        return run

    return Peer("Pinocchio", "computeGeneralizedGravity", torques, loop, batch_loop=loop)


def mujoco_peer(robot: dqg.Model, spec: Spec, stripped: Path) -> Peer:
    if robot.n > MUJOCO_MAX_JOINTS:
        raise Skipped(
            f"MuJoCo is run up to {MUJOCO_MAX_JOINTS:,} joints: compiling a chain takes time "
            "~n^2 (4.5 s at 1,000 joints) and its mass matrix has n(n+1)/2 entries"
        )
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(stripped))
    m.opt.gravity[:] = GRAVITY
    m.body_gravcomp[:] = 0.0
    d = mujoco.MjData(m)
    try:
        ids = [m.joint(name).id for name in robot.joint_names]
    except KeyError as exc:
        raise Skipped(f"MuJoCo has no joint {exc}") from exc
    if m.nv != robot.n:
        raise Skipped(f"MuJoCo has {m.nv} degrees of freedom, dqgravity {robot.n}")
    qadr = np.array([m.jnt_qposadr[j] for j in ids])
    vadr = np.array([m.jnt_dofadr[j] for j in ids])
    d.qvel[:] = 0.0
    res = np.zeros(m.nv)
    kinematics, com_pos, rne = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_rne

    def to_mj(q: Array) -> Array:
        qp = m.qpos0.copy()
        qp[qadr] = q
        return qp

    def torques(q: Array) -> Array:
        d.qpos[:] = to_mj(q)
        kinematics(m, d)
        com_pos(m, d)
        rne(m, d, 0, res)
        return res[vadr].copy()

    def loop(qs: Sequence[Array]) -> Loop:
        qms = [to_mj(q) for q in qs]
        qpos = d.qpos

        def run(calls: int) -> float:
            seq = _cycle(qms, calls)
            t0 = time.perf_counter()
            for q in seq:
                qpos[:] = q
                kinematics(m, d)
                com_pos(m, d)
                rne(m, d, 0, res)
            return time.perf_counter() - t0

        return run

    return Peer("MuJoCo", "kinematics+comPos+rne", torques, loop)


def pybullet_peer(robot: dqg.Model, spec: Spec, stripped: Path) -> Peer:
    if robot.n > PYBULLET_MAX_JOINTS:
        raise Skipped(
            f"PyBullet is run up to {PYBULLET_MAX_JOINTS:,} joints: its inverse dynamics on a "
            "chain costs ~n^2 (25 ms a call at 1,000 joints)"
        )
    with quiet_fds():
        import pybullet as p

        cid = p.connect(p.DIRECT)
        p.setGravity(*GRAVITY, physicsClientId=cid)
        body = p.loadURDF(
            str(stripped),
            useFixedBase=True,
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=cid,
        )
    if body < 0:
        p.disconnect(physicsClientId=cid)
        raise Skipped("PyBullet cannot load the file")
    names = []
    for j in range(p.getNumJoints(body, physicsClientId=cid)):
        info = p.getJointInfo(body, j, physicsClientId=cid)
        if info[2] != p.JOINT_FIXED:
            names.append(info[1].decode())
    if sorted(names) != sorted(robot.joint_names):
        p.disconnect(physicsClientId=cid)
        raise Skipped("PyBullet's movable joints differ from dqgravity's")
    idx = np.array([robot.joint_index(name) for name in names])
    zeros = [0.0] * robot.n
    inverse = p.calculateInverseDynamics

    def torques(q: Array) -> Array:
        out = np.empty(robot.n)
        out[idx] = inverse(body, q[idx].tolist(), zeros, zeros, physicsClientId=cid)
        return out

    def loop(qs: Sequence[Array]) -> Loop:
        lists = [q[idx].tolist() for q in qs]

        def run(calls: int) -> float:
            seq = _cycle(lists, calls)
            t0 = time.perf_counter()
            for q in seq:
                inverse(body, q, zeros, zeros, physicsClientId=cid)
            return time.perf_counter() - t0

        return run

    return Peer(
        "PyBullet",
        "calculateInverseDynamics",
        torques,
        loop,
        close=lambda: p.disconnect(physicsClientId=cid),
        order=idx,
    )


_rtb_import: list[float] = []


def rtb_peer(robot: dqg.Model, spec: Spec, stripped: Path) -> Peer:
    if spec.label not in RTB_ROBOTS:
        raise Skipped(
            f"Robotics Toolbox is run on {' and '.join(RTB_ROBOTS)} only (import ~2 s, "
            "gravload in Python: ms per call)"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        import roboticstoolbox as rtb

        if not _rtb_import:
            _rtb_import.append(time.perf_counter() - t0)
        model = rtb.Robot.URDF(str(stripped))
    order = np.empty(model.n, dtype=np.int64)
    for link in model.links:
        if link.isjoint:
            order[link.jindex] = robot.link_joint[robot.link_index(link.name)]
    if model.n != robot.n or sorted(order) != list(range(robot.n)):
        raise Skipped("Robotics Toolbox's joints differ from dqgravity's")

    def torques(q: Array) -> Array:
        out = np.empty(robot.n)
        out[order] = model.gravload(q[order])
        return out

    def loop(qs: Sequence[Array]) -> Loop:
        return loop_call(model.gravload, [np.ascontiguousarray(q[order]) for q in qs])

    return Peer("Robotics Toolbox", "gravload", torques, loop)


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


PYBULLET_MAX_DOF = 128


def disagreement(
    name: str,
    label: str,
    peer: Peer,
    qs: Array,
    theirs: Array,
    robot: dqg.Model,
    agreeing: Sequence[str],
) -> str:
    """A footnote for a peer whose efforts differ from dqgravity's, with what was checked."""
    text = f"{name} disagrees with dqgravity on {label}"
    if name == "PyBullet" and peer.order is not None and robot.n > PYBULLET_MAX_DOF:
        zeroed = qs.copy()
        zeroed[:, peer.order[PYBULLET_MAX_DOF:]] = 0.0
        d = max_diff(theirs, robot.gravity_torques(zeroed))
        return (
            f"{text}: its calculateInverseDynamics uses only the first {PYBULLET_MAX_DOF} joint "
            f"positions and takes the others as 0 (against dqgravity at q with joints "
            f"{PYBULLET_MAX_DOF + 1}.. set to 0: max |diff| {d:.1e} N m); its time is for that "
            "smaller problem"
        )
    per_joint = np.max(np.abs(theirs - robot.gravity_torques(qs)), axis=0)
    worst = int(np.argmax(per_joint))
    text += (
        f": largest difference {per_joint[worst]:.2g} on joint {robot.joint_names[worst]} "
        f"({robot.joint_kinds[worst]})"
    )
    if agreeing:
        text += f"; {', '.join(agreeing)} agree with dqgravity on this robot"
    return text


def bench_robot(spec: Spec, s: Settings, res: Results, scratch: Path) -> None:
    mark = cpu_marks()
    t0 = time.perf_counter()
    robot = dqg.load(spec.path)
    load_s = time.perf_counter() - t0
    n = robot.n
    label = spec.label
    singles = random_configs(robot, max(4, min(64, 1_000_000 // n)), seed=n)
    qs = [np.ascontiguousarray(q) for q in singles]
    big = min(BATCH, max(1, BATCH_WORK // n))
    batch = random_configs(robot, big, seed=n + 1)
    reference = robot.gravity_torques(singles[:AGREE])  # (AGREE, n)
    scale = float(np.max(np.abs(reference)))

    kernel = robot.compile()
    out = np.empty(n)
    t_kernel = per_call(loop_kernel(kernel, qs, out), s)
    d_kernel = max(max_diff(kernel(q, np.empty(n)), r) for q, r in zip(qs, reference, strict=False))
    t_api = per_call(loop_call(robot.gravity_torques, qs), s)
    batch_out = np.empty_like(batch)
    t_kb = per_call(loop_batch(kernel, batch, batch_out), s, max_calls=50) / big
    t_ab = per_call(loop_batch(robot.gravity_torques, batch), s, max_calls=50)
    t_ab /= big
    c0, w0 = time.process_time(), time.perf_counter()
    api_batch = robot.gravity_torques(batch)
    res.times[(label, "api_batch_cores")] = (time.process_time() - c0) / (time.perf_counter() - w0)
    d_ab = max(max_diff(api_batch[j], robot.gravity_torques(batch[j])) for j in range(AGREE))
    kernel(batch, batch_out)
    d_kb = max(d_ab, max_diff(batch_out, api_batch))
    res.times[(label, "kernel")] = t_kernel
    res.times[(label, "api")] = t_api
    res.times[(label, "kernel_batch")] = t_kb
    res.times[(label, "api_batch")] = t_ab

    peers: list[tuple[str, Peer | None, str]] = []  # (label, peer, skip note)
    pin_time: float | None = None
    if s.peers:
        stripped: Path | None = None
        makers: list[tuple[str, Callable[[], Peer]]] = [
            ("Pinocchio", lambda: pinocchio_peer(robot, spec)),
            ("MuJoCo", lambda: mujoco_peer(robot, spec, _stripped())),
            ("PyBullet", lambda: pybullet_peer(robot, spec, _stripped())),
            ("Robotics Toolbox", lambda: rtb_peer(robot, spec, _stripped())),
        ]

        def _stripped() -> Path:
            nonlocal stripped
            if stripped is None:
                stripped = stripped_urdf(spec.path, scratch / f"{spec.path.stem}_stripped.urdf")
            return stripped

        for name, make in makers:
            try:
                peers.append((name, make(), ""))
            except Skipped as exc:
                peers.append((name, None, res.note(str(exc))))
            except Exception as exc:
                peers.append((name, None, res.note(f"{name} failed on {label}: {exc!r}"[:300])))

    rows: list[Row] = []
    timed: list[tuple[str, str, str, float | None, str, str]] = []
    for name, peer, skip in peers:
        if peer is None:
            timed.append((name, "—", "1", None, "—", skip))
            continue
        try:
            theirs = np.array([peer.torques(q) for q in singles[:AGREE]])
            diff = max_diff(theirs, reference)
            res.agreement[(label, name)] = (diff, scale)
            why = ""
            if diff > 1e-6 * max(1.0, scale):
                agreeing = [
                    other
                    for (lab, other), (d, sc) in res.agreement.items()
                    if lab == label and other != name and d <= 1e-6 * max(1.0, sc)
                ]
                why = res.note(
                    disagreement(name, label, peer, singles[:AGREE], theirs, robot, agreeing)
                )
            t = per_call(peer.loop(qs), s)
            res.times[(label, name)] = t
            timed.append((name, peer.call, "1", t, fmt_diff(diff), why))
            if name == "Pinocchio":
                pin_time = t
            if peer.batch_loop is not None:
                m = int(min(big, s.loop_configs, max(100, 0.5 / t)))
                loop = peer.batch_loop([batch[j] for j in range(m)])
                t_loop = _best_loop(loop, m, s)
                res.times[(label, f"{name}_loop")] = t_loop
                timed.append((name, "Python loop", f"{m:,}", t_loop, fmt_diff(diff), why))
        except Exception as exc:
            timed.append((name, peer.call, "1", None, "—", res.note(f"{name} failed: {exc!r}")))
        finally:
            peer.close()

    def ratio(t: float | None) -> float | None:
        return None if t is None or pin_time is None else t / pin_time

    pin_note = ""
    if s.peers and pin_time is None:
        pin_note = next((skip for nm, _, skip in peers if nm == "Pinocchio"), "")
    ours = [
        ("dqgravity", "kernel(q, out)", "1", t_kernel, fmt_diff(d_kernel)),
        ("dqgravity", "gravity_torques(q)", "1", t_api, "(reference)"),
        ("dqgravity", "kernel(Q, out)", f"{big:,}", t_kb, fmt_diff(d_kb)),
        ("dqgravity", "gravity_torques(Q)", f"{big:,}", t_ab, fmt_diff(d_ab)),
    ]
    for impl, call, configs, t, diff in ours:
        rows.append(Row(label, n, impl, call, configs, t, ratio(t), diff, pin_note))
    for impl, call, configs, t, diff, note in timed:
        rows.append(Row(label, n, impl, call, configs, t, ratio(t), diff, note))
    res.rows.extend(rows)
    res.times[(label, "load")] = load_s
    res.times[(label, "others")] = others_load(mark, cpu_marks())


def _best_loop(loop: Loop, configs: int, s: Settings) -> float:
    """Best time per configuration of a Python loop over ``configs`` configurations."""
    loop(min(configs, 100))
    best = math.inf
    gc.disable()
    try:
        for _ in range(max(2, s.repeats // 2)):
            best = min(best, loop(configs) / configs)
    finally:
        gc.enable()
    return best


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


# -- ablation: 4x4 matrices against dual quaternions -----------------------------------


def ablation(specs: Sequence[Spec], s: Settings) -> list[tuple[str, float, float, float]]:
    """Rows (label, dq s/config, matrix s/config, max |diff|); prints the table."""
    from _matrix_kernel import dq_batch_one_lane, matrix_batch, matrix_one, matrix_plan
    from dqgravity.fast import kernels as _kernels

    cells = [
        (
            "robot",
            "n",
            "call",
            "configs",
            "dual quaternion",
            "4x4 matrix",
            "matrix / DQ",
            "max |diff| [N m]",
        )
    ]
    out_rows = []
    g0 = np.array(GRAVITY)
    for spec in specs:
        robot = dqg.load(spec.path)
        n = robot.n
        plan = _kernels.make_plan(
            robot.joint_neutral,
            robot.joint_axis,
            robot.joint_pitch,
            robot.joint_parent,
            robot.joint_type,
            robot.body_centroid,
        )
        mplan = matrix_plan(robot)
        qs = [
            np.ascontiguousarray(q) for q in random_configs(robot, max(4, min(64, 10**6 // n)), 7)
        ]
        out = np.empty(n)
        big = min(BATCH, max(1, BATCH_WORK // n))
        batch = random_configs(robot, big, 8)
        bo = np.empty_like(batch)
        mo = np.empty_like(batch)
        t_dq = per_call(loop_raw(_kernels.gravity_one, plan, g0, qs, out), s)
        t_mx = per_call(loop_raw(matrix_one, mplan, g0, qs, out), s)
        one_a, one_b = np.empty(n), np.empty(n)
        _kernels.gravity_one(plan, g0, qs[0], one_a)
        matrix_one(mplan, g0, qs[0], one_b)
        d1 = max_diff(one_a, one_b)
        tb_dq = per_call(loop_batch(dq_batch_one_lane, plan, g0, batch, bo), s, max_calls=20)
        tb_mx = per_call(loop_batch(matrix_batch, mplan, g0, batch, mo), s, max_calls=20)
        tb_dq /= big
        tb_mx /= big
        db = max_diff(bo, mo)
        cells.append(
            (
                spec.label,
                f"{n:,}",
                "one (raw kernel)",
                "1",
                fmt_time(t_dq),
                fmt_time(t_mx),
                f"{t_mx / t_dq:.2f}",
                fmt_diff(d1),
            )
        )
        cells.append(
            (
                spec.label,
                f"{n:,}",
                "batch, serial",
                f"{big:,}",
                fmt_time(tb_dq),
                fmt_time(tb_mx),
                f"{tb_mx / tb_dq:.2f}",
                fmt_diff(db),
            )
        )
        out_rows.append((spec.label, t_dq, t_mx, d1))
        out_rows.append((spec.label + " batch", tb_dq, tb_mx, db))
    _markdown(cells, right=(1, 3, 4, 5, 6, 7))
    return out_rows


# -- chains in fresh processes ---------------------------------------------------------


def chain_only(path: str, s: Settings) -> None:
    """Child process: load one chain, time kernel(q, out), report the peak memory."""
    t0 = time.perf_counter()
    robot = dqg.load(path)
    load_s = time.perf_counter() - t0
    kernel = robot.compile()
    n = robot.n
    qs = [np.ascontiguousarray(q) for q in random_configs(robot, max(4, min(64, 10**6 // n)), n)]
    out = np.empty(n)
    t = per_call(loop_kernel(kernel, qs, out), s)
    tau = kernel(qs[0], np.empty(n))
    agree = max_diff(tau, robot.gravity_torques(qs[0]))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    hwm = math.nan
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                hwm = int(line.split()[1]) / 1024
    print(
        json.dumps(
            {
                "n": n,
                "per_call": t,
                "load_s": load_s,
                "peak_mib": peak,
                "hwm_mib": hwm,
                "diff": agree,
            }
        )
    )


def settings_args(s: Settings) -> list[str]:
    return ["--repeats", str(s.repeats), "--budget", str(s.budget), "--max-calls", str(s.max_calls)]


def scaling(paths: dict[int, Path], s: Settings) -> tuple[list[dict[str, float]], Cells]:
    """One fresh process per chain (started while this process is still small: a child's
    ``ru_maxrss`` starts from its parent's resident size at the fork)."""
    cells: Cells = [
        ("joints", "kernel(q, out)", "per joint", "x previous", "load", "ru_maxrss", "VmHWM")
    ]
    results: list[dict[str, float]] = []
    previous: float | None = None
    for n, path in sorted(paths.items()):
        run = subprocess.run(
            [
                sys.executable,
                os.path.abspath(__file__),
                "--chain-only",
                str(path),
                *settings_args(s),
            ],
            capture_output=True,
            text=True,
            check=True,
        )
        r = json.loads(run.stdout.strip().splitlines()[-1])
        r["ratio"] = math.nan if previous is None else r["per_call"] / previous
        previous = r["per_call"]
        results.append(r)
        cells.append(
            (
                f"{n:,}",
                fmt_time(r["per_call"]),
                fmt_time(r["per_call"] / n),
                "—" if math.isnan(r["ratio"]) else f"{r['ratio']:.2f}",
                f"{r['load_s']:.2f} s",
                f"{r['peak_mib']:.0f} MiB",
                f"{r['hwm_mib']:.0f} MiB",
            )
        )
    return results, cells


# -- start-up --------------------------------------------------------------------------


def _cli() -> list[str]:
    exe = Path(sys.executable).with_name("dqgravity")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("dqgravity")
    if found:
        return [found]
    return [sys.executable, "-c", "import sys; from dqgravity.cli import main; sys.exit(main())"]


def _wall(cmd: Sequence[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, capture_output=True)
    return time.perf_counter() - t0


_FIRST_CALL = """
import json, time
t0 = time.perf_counter()
import numpy as np
import dqgravity
t_import = time.perf_counter() - t0
t0 = time.perf_counter()
robot = dqgravity.load("ur5")
t_load = time.perf_counter() - t0
q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
t0 = time.perf_counter()
robot.gravity_torques(q)
t_first = time.perf_counter() - t0
t0 = time.perf_counter()
robot.gravity_torques(q)
t_second = time.perf_counter() - t0
t0 = time.perf_counter()
robot.compile()
t_compile = time.perf_counter() - t0
t0 = time.perf_counter()
robot.gravity_torques(np.zeros((2000, 6)))
t_batch = time.perf_counter() - t0
print(json.dumps({"import": t_import, "load": t_load, "first": t_first, "second": t_second,
                  "compile": t_compile, "batch": t_batch}))
"""


def cold_start(s: Settings) -> tuple[dict[str, float], list[Cells]]:
    """Wall time of the command line, and the first calls inside a fresh interpreter."""
    cmd = [*_cli(), *CLI_ARGS]
    env = dict(os.environ)
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        env["NUMBA_CACHE_DIR"] = cache
        out["cold"] = _wall(cmd, env)
        written = sum(len(files) for _, _, files in os.walk(cache))
        out["cached"] = min(_wall(cmd, env) for _ in range(s.cli_repeats))
    out["default"] = min(_wall(cmd, dict(os.environ)) for _ in range(s.cli_repeats))
    out["python"] = min(_wall([sys.executable, "-c", "pass"], env) for _ in range(3))
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        env["NUMBA_CACHE_DIR"] = cache
        runs = []
        for _ in range(2):
            r = subprocess.run(
                [sys.executable, "-c", _FIRST_CALL],
                env=env,
                check=True,
                capture_output=True,
                text=True,
            )
            runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    wall: Cells = [("`dqgravity torques ur5 --q 0.1 ... 0.6`, subprocess wall time", "time")]
    wall.append(
        (
            f"empty fresh NUMBA_CACHE_DIR: first run ({written} numba cache files written)",
            f"{out['cold']:.2f} s",
        )
    )
    wall.append(
        (f"same NUMBA_CACHE_DIR again, cached (best of {s.cli_repeats})", f"{out['cached']:.2f} s")
    )
    wall.append(
        (f"default cache location, cached (best of {s.cli_repeats})", f"{out['default']:.2f} s")
    )
    wall.append(("for scale: `python -c pass` (best of 3)", f"{out['python']:.2f} s"))
    first: Cells = [("in a fresh interpreter, ur5", "cold cache", "cached")]
    labels = {
        "import": "import numpy, dqgravity",
        "load": 'dqgravity.load("ur5")',
        "first": "first gravity_torques(q): numba import + kernel",
        "second": "second gravity_torques(q)",
        "compile": "robot.compile(): hot kernel, first call inside",
        "batch": "first gravity_torques(Q), Q (2000, 6): parallel kernel",
    }
    for key, text in labels.items():
        first.append((text, fmt_time(runs[0][key]), fmt_time(runs[1][key])))
    return out, [wall, first]


# -- machine ---------------------------------------------------------------------------


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def machine() -> None:
    import numba

    print(
        f"platform: {platform.platform()}; CPU: {cpu_name()}; cores: {os.cpu_count()} "
        f"(numba threads: {numba.config.NUMBA_NUM_THREADS})"
    )
    dists = (
        ("python", platform.python_version()),
        ("numpy", np.__version__),
        ("numba", numba.__version__),
        ("dqgravity", _version("dqgravity")),
        ("pinocchio", _version("pin")),
        ("mujoco", _version("mujoco")),
        ("pybullet", _version("pybullet")),
        ("roboticstoolbox", _version("roboticstoolbox-python")),
        ("example-robot-data", _version("example-robot-data")),
    )
    print("versions: " + ", ".join(f"{k} {v}" for k, v in dists))


# -- main ------------------------------------------------------------------------------


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer, shorter repeats")
    parser.add_argument("--no-peers", action="store_true", help="time dqgravity only")
    parser.add_argument("--chain-only", metavar="URDF", help=argparse.SUPPRESS)
    parser.add_argument("--repeats", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--budget", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--max-calls", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    s = Settings(peers=not args.no_peers)
    if args.quick:
        s.repeats, s.budget, s.max_calls, s.loop_configs, s.cli_repeats = 3, 0.03, 2000, 2000, 1
    if args.repeats is not None:
        s.repeats = args.repeats
    if args.budget is not None:
        s.budget = args.budget
    if args.max_calls is not None:
        s.max_calls = args.max_calls
    if args.chain_only:
        chain_only(args.chain_only, s)
        return 0

    start = time.perf_counter()
    start_mark = cpu_marks()
    load_start = os.getloadavg()
    rdir = robots_dir()
    specs: list[Spec] = []
    if rdir is not None:
        specs += [
            Spec("UR5", rdir / "ur_description/urdf/ur5_robot.urdf"),
            Spec("Panda", rdir / "panda_description/urdf/panda.urdf"),
            Spec("Talos", rdir / "talos_data/robots/talos_full_v2.urdf"),
        ]
    res = Results()
    with tempfile.TemporaryDirectory(prefix="bench-gravity-") as tmp:
        scratch = Path(tmp)
        chains: dict[int, Path] = {}
        for n in CHAINS:
            chains[n] = scratch / f"chain{n}.urdf"
            write_chain_urdf(chains[n], n)
            specs.append(Spec(f"chain {n:,}", chains[n], chain=True))
        # the child processes first, while this process is small (see scaling)
        print("... chains, one process each", file=sys.stderr, flush=True)
        scale, scale_cells = scaling(chains, s)
        print("... start-up", file=sys.stderr, flush=True)
        cold, cold_cells = cold_start(s)

        print("# Gravity torques: dqgravity and its peers\n")
        machine()
        print(
            f"mode: {'quick' if args.quick else 'full'}; best of {s.repeats} repeats; "
            f"gravity {GRAVITY} m/s^2; load average at start "
            f"{load_start[0]:.2f} (1 min), {load_start[1]:.2f} (5 min)\n"
        )
        if rdir is None:
            print("example-robot-data is not installed: chains only\n")
        for spec in specs:
            print(f"... {spec.label}", file=sys.stderr, flush=True)
            bench_robot(spec, s, res, scratch)
            gc.collect()
        print("## 1. Time per configuration\n")
        print_table(res)
        print()
        for text, k in res.notes.items():
            print(f"[{k}] {text}")
        if _rtb_import:
            print(f"Robotics Toolbox: `import roboticstoolbox` took {_rtb_import[0]:.1f} s here.")
        cores = ", ".join(
            f"{lab} {v:.2f}" for (lab, key), v in res.times.items() if key == "api_batch_cores"
        )
        others = ", ".join(
            f"{lab} {v:.2f}" for (lab, key), v in res.times.items() if key == "others"
        )
        print(
            "Batches through dqgravity with at least 6,000 joint evaluations run on both "
            "cores; every other row is one thread. Cores in use during one gravity_torques(Q) "
            f"(CPU time / wall time): {cores}. Cores kept busy by other processes meanwhile "
            f"(average over each robot's rows): {others}.\n"
        )

        print("## 2. Ablation: the same numba kernel with 4x4 matrices\n", flush=True)
        print(
            "Raw kernels `dqgravity.fast.kernels.gravity_one` and a one-configuration-at-a-time "
            "batch loop over the same passes (`_matrix_kernel.dq_batch_one_lane`; the "
            "library's batch kernel also interleaves configurations) against "
            "`_matrix_kernel.matrix_one`/`matrix_batch`: same plan layout, same sin/cos, "
            "same loop, one thread.\n"
        )
        wanted = {"UR5", "chain 1,000", "chain 100,000"}
        abl = ablation([sp for sp in specs if sp.label in wanted], s)
        print()

    print("## 3. Chains: one configuration through kernel(q, out), a fresh process per size\n")
    print(
        "Peak memory of each child after loading the URDF and computing: `ru_maxrss` "
        "(getrusage) and the child's own high-water mark since exec, `VmHWM` (/proc/self/status).\n"
    )
    _markdown(scale_cells, right=(0, 1, 2, 3, 4, 5, 6))
    print()
    print("## 4. Start-up\n")
    _markdown(cold_cells[0], right=(1,))
    print()
    _markdown(cold_cells[1], right=(1, 2))
    print()

    print("## Targets\n")
    verdicts: list[str] = []

    def check(ok: bool, text: str) -> None:
        verdicts.append(_verdict(ok))
        print(f"{_verdict(ok)}: {text}")

    t = res.times
    if ("UR5", "Pinocchio_loop") in t:
        x = t[("UR5", "Pinocchio_loop")] / t[("UR5", "api_batch")]
        xk = t[("UR5", "Pinocchio_loop")] / t[("UR5", "kernel_batch")]
        check(
            x >= 10,
            f"UR5 batch of {BATCH:,}: gravity_torques(Q) has {x:.1f}x the throughput "
            f"of a Python loop over Pinocchio (kernel(Q, out): {xk:.1f}x); target >= 10x",
        )
    for spec in specs:
        lab = spec.label
        if (lab, "Pinocchio") not in t:
            continue
        pin_t = t[(lab, "Pinocchio")]
        r = t[(lab, "kernel")] / pin_t
        check(
            r <= 1.0,
            f"{lab}: kernel(q, out) {fmt_time(t[(lab, 'kernel')])} = {r:.2f}x "
            f"Pinocchio ({fmt_time(pin_t)}); target <= 1.0x",
        )
        r = t[(lab, "api")] / pin_t
        check(
            r <= 3.0,
            f"{lab}: gravity_torques(q) {fmt_time(t[(lab, 'api')])} = {r:.2f}x "
            f"Pinocchio; target <= 3x",
        )
    by_n = {int(r["n"]): r for r in scale}
    if 100_000 in by_n:
        big = by_n[100_000]
        check(
            big["per_call"] < 10e-3,
            f"chain 100,000: one configuration in {fmt_time(big['per_call'])}; target < 10 ms",
        )
        check(
            big["peak_mib"] < 1024,
            f"chain 100,000: peak RSS {big['peak_mib']:.0f} MiB after "
            "loading the URDF and computing; target < 1 GiB",
        )
    worst = max((r["ratio"] for r in scale if not math.isnan(r["ratio"])), default=math.nan)
    check(
        worst <= 15,
        f"chains: each 10x more joints costs at most {worst:.2f}x the time; target <= 15x",
    )
    check(
        cold["cached"] < 1.5,
        f"CLI start with a cached numba cache: {cold['cached']:.2f} s "
        f"(cold cache: {cold['cold']:.2f} s; default cache dir: {cold['default']:.2f} s); "
        "target < 1.5 s",
    )
    agree = [(k, v) for k, v in sorted(res.agreement.items())]
    bad = [(k, d, sc) for k, (d, sc) in agree if d > 1e-6 * max(1.0, sc)]
    print(
        f"\npeers agreeing with dqgravity to 1e-6 x max(1, max |tau|): "
        f"{len(agree) - len(bad)} of {len(agree)}"
    )
    for (robot, peer), d, sc in bad:
        print(f"  disagreeing: {peer} on {robot}: max |diff| {d:.3g} N m (max |tau| {sc:.3g})")
    slow = [f"{lab} {d:.2f}x" for lab, dq_t, mx_t, _ in abl for d in [mx_t / dq_t]]
    print("ablation, 4x4-matrix time / dual-quaternion time: " + ", ".join(slow))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    load_end = os.getloadavg()
    print(
        f"\nload average at the end: {load_end[0]:.2f} (1 min), {load_end[1]:.2f} (5 min); "
        f"other processes kept {others_load(start_mark, cpu_marks()):.2f} cores busy on "
        "average during the run"
    )
    print(
        f"this process: peak RSS {peak:.0f} MiB; total run time "
        f"{time.perf_counter() - start:.0f} s; {verdicts.count('PASS')} PASS, "
        f"{verdicts.count('FAIL')} FAIL"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
