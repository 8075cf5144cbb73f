"""Torque envelopes and sweeps: dense random sampling, closed-form arms, plots, the CLI."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import main

from .._trees import planar_arm, random_tree
from ..conftest import example_robot

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
G = 9.81


def dense_random_peaks(
    robot: dqg.Model, lower: np.ndarray, upper: np.ndarray, count: int, **kw: object
) -> np.ndarray:
    rng = np.random.default_rng(12345)
    peaks = np.zeros(robot.n)
    for _ in range(count // 10000 + 1):
        q = rng.uniform(lower, upper, (min(count, 10000), robot.n))
        peaks = np.maximum(peaks, np.abs(robot.gravity_torques(q, **kw)).max(axis=0))
    return peaks


@pytest.fixture(scope="module")
def ur5_envelope() -> dqg.TorqueEnvelope:
    robot = dqg.load("ur5")
    return robot.torque_envelope(
        payload={"flange": dqg.Centroid(3.0, (0, 0, 0.05))}, n_samples=1000, seed=0
    )


def test_ur5_envelope_is_not_below_twenty_times_more_samples(
    ur5_envelope: dqg.TorqueEnvelope,
) -> None:
    robot = dqg.load("ur5")
    payload = {"flange": dqg.Centroid(3.0, (0, 0, 0.05))}
    env = ur5_envelope
    dense = dense_random_peaks(robot, env.lower, env.upper, 20 * env.n_samples, payload=payload)
    assert np.all(env.max_abs >= dense - 1e-9 * dense.max())
    # the reported pose gives the reported peak, inside the ranges
    at = robot.gravity_torques(env.argmax_q, payload=payload)
    np.testing.assert_allclose(np.abs(np.diagonal(at)), env.max_abs, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.diagonal(at), env.peak, rtol=1e-12, atol=1e-12)
    assert np.all((env.argmax_q >= env.lower) & (env.argmax_q <= env.upper))
    assert env.argmax_q.shape == (6, 6)
    assert env.units == ("N m",) * 6


def test_ur5_shoulder_peak_is_a_true_maximum(ur5_envelope: dqg.TorqueEnvelope) -> None:
    """Joint 2's axis is horizontal, so gravity in O_2 lies in its xy plane and
    |tau_2| <= |g| |(s_x, s_y)| for the first moment s of links 2..6 and the payload, with
    equality when q_2 turns gravity across s. The search must reach that bound and a
    vanishing gradient to 1e-9 (random sampling alone gets within about 1e-3)."""
    robot = dqg.load("ur5")
    payload = {"flange": dqg.Centroid(3.0, (0, 0, 0.05))}
    q = ur5_envelope.argmax_q[1]
    grad = robot.gravity_jacobian(q, payload=payload)[1]
    assert np.abs(grad).max() < 1e-6 * ur5_envelope.max_abs[1]
    s = robot.centroids(q, payload=payload)[1, 1:]
    assert ur5_envelope.max_abs[1] == pytest.approx(G * np.hypot(s[0], s[1]), rel=1e-9)


def test_pendulum_peak_at_a_joint_limit() -> None:
    """A point mass m at l below the hinge: tau = m g l sin(q); within [-0.5, 0.3] the
    peak is at the lower limit."""
    b = dqg.Builder("pendulum")
    b.add_link("base")
    b.add_link("bob", mass=2.0, com=(0, 0, -0.4))
    b.add_joint("hinge", "base", "bob", "revolute", axis=(0, 1, 0), lower=-0.5, upper=0.3)
    robot = b.build()
    env = robot.torque_envelope(n_samples=20, seed=1)
    assert env.max_abs[0] == pytest.approx(2.0 * G * 0.4 * math.sin(0.5), rel=1e-12)
    assert env.argmax_q[0, 0] == pytest.approx(-0.5, abs=1e-12)
    # the full turn of a continuous joint: the peak is the horizontal bob, m g l
    env = robot.torque_envelope(joint_limits={"hinge": (-math.inf, math.inf)}, n_samples=20, seed=1)
    assert env.max_abs[0] == pytest.approx(2.0 * G * 0.4, rel=1e-12)
    assert abs(env.argmax_q[0, 0]) == pytest.approx(math.pi / 2, abs=1e-5)


def test_two_link_arm_peaks_when_stretched_out() -> None:
    """Planar arm in the x-z plane, hinges about y: shoulder peak g (m1 a + m2 (l1 + b))."""
    m1, m2, a, l1, bb = 1.5, 0.8, 0.2, 0.5, 0.3
    robot = planar_arm(m1, a, m2, bb, l1)
    env = robot.torque_envelope(n_samples=50, seed=3)
    np.testing.assert_allclose(
        env.max_abs, [G * (m1 * a + m2 * (l1 + bb)), G * m2 * bb], rtol=1e-10
    )
    np.testing.assert_allclose(env.lower, [-math.pi, -math.pi])
    np.testing.assert_allclose(env.upper, [math.pi, math.pi])


@pytest.mark.parametrize("seed", range(3))
def test_random_trees_with_every_joint_kind(seed: int) -> None:
    rng = np.random.default_rng(600 + seed)
    robot = random_tree(rng, n_links=7).build()
    limits = [(-0.3, 0.4) if k == "prismatic" else (-2.0, 2.5) for k in robot.joint_kinds]
    kw = {"gravity": rng.normal(size=3) * 5}
    env = robot.torque_envelope(joint_limits=limits, n_samples=300, seed=seed, **kw)
    dense = dense_random_peaks(robot, env.lower, env.upper, 20 * 300, **kw)
    assert np.all(env.max_abs >= dense - 1e-9 * max(1.0, dense.max()))
    np.testing.assert_allclose(env.lower, [lo for lo, _ in limits])


@pytest.mark.slow
def test_urdf_arm_against_twenty_times_more_samples() -> None:
    """The Panda from its URDF: real limits, a payload on the hand, a tilted mount."""
    robot = dqg.load(example_robot("panda_description/urdf/panda.urdf"))
    s = math.sqrt(0.5)
    kw = {
        "payload": {"panda_hand": dqg.Centroid(1.0, (0, 0.02, 0.1))},
        "base_orientation": (s, s, 0, 0),
    }
    env = robot.torque_envelope(n_samples=500, seed=4, **kw)
    dense = dense_random_peaks(robot, env.lower, env.upper, 20 * 500, **kw)
    assert np.all(env.max_abs >= dense - 1e-9 * dense.max())
    np.testing.assert_array_equal(env.lower[:7], robot.joint_lower[:7])


def test_never_below_its_own_samples() -> None:
    """Even with a handful of samples, the result is at least the best of them."""
    robot = dqg.load("ur5")
    env = robot.torque_envelope(n_samples=5, seed=42)
    rng = np.random.default_rng(42)
    samples = env.lower + rng.random((5, 6)) * (env.upper - env.lower)
    assert np.all(env.max_abs >= np.abs(robot.gravity_torques(samples)).max(axis=0))


def test_same_seed_same_result() -> None:
    robot = dqg.load("ur5")
    a = robot.torque_envelope(n_samples=200, seed=7)
    b = dqg.torque_envelope(robot, n_samples=200, seed=7)
    np.testing.assert_array_equal(a.max_abs, b.max_abs)
    np.testing.assert_array_equal(a.argmax_q, b.argmax_q)


def test_envelope_errors() -> None:
    b = dqg.Builder("slider")
    b.add_link("base")
    b.add_link("cart", mass=1.0)
    b.add_joint("rail", "base", "cart", "prismatic", axis=(0, 0, 1))
    slider = b.build()
    with pytest.raises(dqg.InputError, match=r"prismatic joint 'rail' has the range \[-inf, inf\]"):
        slider.torque_envelope()
    env = slider.torque_envelope(joint_limits={"rail": (0.0, 1.0)}, n_samples=10, seed=0)
    assert env.max_abs[0] == pytest.approx(G) and env.units == ("N",)
    robot = dqg.load("ur5")
    with pytest.raises(dqg.InputError, match="unknown joint 'elbow'"):
        robot.torque_envelope(joint_limits={"elbow": (0, 1)})
    with pytest.raises(
        dqg.InputError, match=r"joint 'joint2': lower limit 1\.0 > upper limit 0\.0"
    ):
        robot.torque_envelope(joint_limits={"joint2": (1.0, 0.0)})
    with pytest.raises(dqg.InputError, match="joint_limits must have 6 rows"):
        robot.torque_envelope(joint_limits=[(0, 1)] * 5)
    with pytest.raises(dqg.InputError, match="n_samples must be >= 1, got 0"):
        robot.torque_envelope(n_samples=0)
    with pytest.raises(dqg.InputError, match="unknown link 'hand'"):
        robot.torque_envelope(payload={"hand": dqg.Centroid(1.0)})


def test_sweep_evaluates_the_library_along_the_range() -> None:
    robot = dqg.load("ur5")
    q = np.array([0.1, -0.5, 0.7, 0.0, 0.3, 0.0])
    sweep = robot.torque_sweep("joint3", points=31, q=q)
    assert sweep.index == 2 and sweep.joint == "joint3"
    np.testing.assert_allclose(sweep.values[[0, -1]], [-2 * math.pi, 2 * math.pi])
    np.testing.assert_array_equal(sweep.q[:, [0, 1, 3, 4, 5]], np.tile(q[[0, 1, 3, 4, 5]], (31, 1)))
    np.testing.assert_allclose(sweep.torques, robot.gravity_torques(sweep.q), atol=1e-12)
    assert dqg.torque_sweep(robot, 2, points=31, q=q).joint == "joint3"
    with pytest.raises(dqg.InputError, match="joint index 6 is out of range"):
        robot.torque_sweep(6)
    with pytest.raises(dqg.InputError, match="points must be an integer >= 2"):
        robot.torque_sweep("joint1", points=1)


def assert_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) > 1000
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert width > 100 and height > 100


def test_plots_render_png(tmp_path: Path, ur5_envelope: dqg.TorqueEnvelope) -> None:
    pytest.importorskip("matplotlib")
    dqg.plot_envelope(ur5_envelope, tmp_path / "envelope.png")
    assert_png(tmp_path / "envelope.png")
    dqg.plot_sweep(dqg.load("ur5").torque_sweep("joint2", points=40), tmp_path / "sweep.png")
    assert_png(tmp_path / "sweep.png")


def test_cli_envelope_table_json_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("matplotlib")
    out = tmp_path / "env.png"
    argv = [
        "envelope",
        "ur5",
        "--payload",
        "flange",
        "2",
        "0",
        "0",
        "0.05",
        "--samples",
        "300",
        "--seed",
        "1",
    ]
    assert main([*argv, "--plot", str(out)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split()[:2] == ["joint", "peak"]
    assert len(table) == 7 and table[2].startswith("joint2") and "N m" in table[2]
    assert_png(out)
    assert main([*argv, "--json", "--limit", "joint2", "-1", "1"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) >= {"joint_names", "units", "max_abs", "argmax_q", "lower", "upper"}
    assert doc["lower"][1] == -1.0 and doc["upper"][1] == 1.0
    expected = dqg.load("ur5").torque_envelope(
        payload={"flange": dqg.Centroid(2, (0, 0, 0.05))},
        joint_limits={"joint2": (-1, 1)},
        n_samples=300,
        seed=1,
    )
    np.testing.assert_allclose(doc["max_abs"], expected.max_abs, rtol=1e-12)


def test_cli_sweep(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    out = tmp_path / "sweep.png"
    assert main(["sweep", "ur5", "--joint", "joint2", "--plot", str(out), "--points", "25"]) == 0
    assert "joint2 from -6.283 to 6.283 at 25 points" in capsys.readouterr().out
    assert_png(out)
    assert (
        main(
            [
                "sweep",
                "ur5",
                "--joint",
                "1",
                "--points",
                "5",
                "--json",
                "--q",
                "0",
                "0",
                "1",
                "0",
                "0",
                "0",
            ]
        )
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert doc["joint"] == "joint2" and np.shape(doc["torques"]) == (5, 6)
    assert main(["sweep", "ur5", "--joint", "wrist"]) == 2
    assert "unknown joint 'wrist'" in capsys.readouterr().err


def test_missing_matplotlib_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # makes "import matplotlib" fail
    env = dqg.load("ur5").torque_envelope(n_samples=10, seed=0)
    with pytest.raises(ImportError, match=r"pip install 'dqgravity\[plot\]'"):
        dqg.plot_envelope(env, tmp_path / "x.png")
    assert main(["envelope", "ur5", "--samples", "10", "--plot", str(tmp_path / "x.png")]) == 2
    captured = capsys.readouterr()
    err = captured.err
    assert err.count("\n") == 1 and "pip install 'dqgravity[plot]'" in err
    assert captured.out == ""  # refused before any work, not after the table
    assert not (tmp_path / "x.png").exists()
    assert main(["sweep", "ur5", "--joint", "joint2", "--plot", str(tmp_path / "y.png")]) == 2
    assert "pip install 'dqgravity[plot]'" in capsys.readouterr().err


def test_progress_is_reported_from_zero_to_one(ur5: dqg.Model) -> None:
    seen: list[float] = []
    ur5.torque_envelope(n_samples=300, seed=1, progress=seen.append)
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)


def test_progress_bar_on_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    import io

    from dqgravity.cli._envelope import _ProgressBar

    stream = io.StringIO()
    monkeypatch.setattr("sys.stderr", stream)
    bar = _ProgressBar()
    for f in (0.0, 0.5, 0.5, 1.0):
        bar(f)
    bar.close()
    text = stream.getvalue()
    assert text.count("\r") == 5 and "100%" in text and "\n" not in text  # 3 draws, 2 erasing


@pytest.mark.parametrize("joints", [7, 30])
def test_plots_of_many_joints_with_long_names(tmp_path: Path, joints: int) -> None:
    pytest.importorskip("matplotlib")
    b = dqg.Builder("snake")
    b.add_link("base")
    for k in range(joints):
        b.add_link(f"l{k}", mass=1.0, com=(0.1, 0, 0))
        parent = "base" if k == 0 else f"l{k - 1}"
        b.add_joint(
            f"a_rather_long_joint_name_{k}", parent, f"l{k}", axis=(0, 1, 0), xyz=(0.1, 0, 0)
        )
    robot = b.build()
    env = robot.torque_envelope(n_samples=200, seed=0)
    path = tmp_path / "peaks.png"
    dqg.plot_envelope(env, path)
    assert path.stat().st_size > 1000
