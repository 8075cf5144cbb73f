"""What a new user meets first on the command line: usage without arguments, one metavar
style, a margin inside the limits for calibration poses, long envelope poses that fit a
terminal, the motors' limits on the envelope plot, the far-centroid warning of ``torques``
and the floating root of ``info``."""

from __future__ import annotations

import argparse
import csv
import io
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.cli import build_parser, main

from .._urdf_helpers import urdf, urdf_joint, urdf_link, write
from ..conftest import UR5_URDF, example_robot


# -- no arguments ----------------------------------------------------------------------------
def test_no_arguments_print_the_usage_and_the_commands(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main([]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("usage: dqgravity")
    for command in ("torques", "info", "envelope", "codegen", "suggest-poses", "calibrate"):
        assert re.search(rf"^\s+{command}\s", captured.err, re.MULTILINE), command


# -- one metavar per kind of value -------------------------------------------------------------
def _options() -> dict[str, list[tuple[str, str, Any]]]:
    """``{option string: [(sub-command, metavar, nargs)]}`` over every sub-command."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out: dict[str, list[tuple[str, str, Any]]] = {}
    for command, p in sub.choices.items():
        for action in p._actions:
            if not action.option_strings or action.nargs == 0:
                continue
            metavar = action.metavar or action.dest.upper()
            shown = " ".join(metavar) if isinstance(metavar, tuple) else metavar
            for option in action.option_strings:
                out.setdefault(option, []).append((command, shown, action.nargs))
    return out


def test_every_option_has_one_metavar_in_every_sub_command() -> None:
    options = _options()
    for option, uses in options.items():
        assert len({metavar for _, metavar, _ in uses}) == 1, (option, uses)
    # the same kind of value is written the same way under different options
    assert options["--known-payload"][0][1] == options["--payload"][0][1]
    for option in ("--plot", "--motors", "-o"):
        assert {m for _, m, _ in options[option]} == {"FILE"}, option
    for option in ("--samples", "--points", "-k"):
        assert {m for _, m, _ in options[option]} == {"N"}, option
    assert {m for _, m, _ in options["--seed"]} == {"SEED"}
    assert {m for _, m, _ in options["--joint"]} == {"JOINT"}
    # one style: upper-case words
    for uses in options.values():
        for _, metavar, _ in uses:
            assert re.fullmatch(r"[A-Z]+( [A-Z]+)*", metavar), metavar


# -- suggest-poses --calibration keeps a margin inside the limits --------------------------------
def test_calibration_poses_keep_a_margin_inside_the_limits(
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = example_robot(UR5_URDF)
    robot = dqg.load(path)
    args = ["suggest-poses", str(path), "-k", "60", "--calibration", "--seed", "0"]
    assert main(args) == 0
    rows = [r for r in csv.reader(io.StringIO(capsys.readouterr().out)) if not r[0].startswith("#")]
    header, values = rows[0], np.array(rows[1:], dtype=float)
    q = values[:, [header.index(f"q_{j}") for j in robot.joint_names]]
    assert q.shape == (120, 6)
    lower, upper = robot.joint_lower, robot.joint_upper
    margin = np.minimum(0.05 * (upper - lower), 0.05)  # the rule --help and the README give
    assert np.all(q >= lower + margin - 1e-12) and np.all(q <= upper - margin + 1e-12)


def test_suggest_poses_margin_narrows_every_range(ur5: dqg.Model) -> None:
    limits = {j: (-0.3, 0.3) for j in ur5.joint_names}
    q = dqg.suggest_poses(ur5, 12, joint_limits=limits, seed=1, margin=0.1)
    assert np.all(np.abs(q) <= 0.2 + 1e-12)
    assert dqg.suggest_poses(ur5, 12, joint_limits=limits, seed=1).max() > 0.2  # without
    with pytest.raises(dqg.InputError, match=r"joint1.*half its range"):
        dqg.suggest_poses(ur5, 3, joint_limits=limits, margin=0.4)
    with pytest.raises(dqg.InputError, match="margin"):
        dqg.suggest_poses(ur5, 3, margin=-0.1)


# -- envelope: long poses readable on a terminal, --json whole ----------------------------------
#: Joints of the chain whose poses are too long for the table (more than ``INLINE_POSE``).
N_LONG = 10


def test_long_envelope_poses_are_wrapped_and_complete(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = ['<?xml version="1.0"?>', '<robot name="chain">', '<link name="base"/>']
    for i in range(N_LONG):
        lines.append(urdf_link(f"l{i}", 1.0, xyz="0.05 0 0"))
        axis = "0 1 0" if i % 2 == 0 else "1 0 0"
        lines.append(
            urdf_joint(
                f"j{i}",
                "base" if i == 0 else f"l{i - 1}",
                f"l{i}",
                extra=f'<origin xyz="0.1 0 0"/><axis xyz="{axis}"/>'
                '<limit lower="-3" upper="3" effort="1" velocity="1"/>',
            )
        )
    lines.append("</robot>")
    path = write(tmp_path, "\n".join(lines), "chain.urdf")
    assert dqg.load(path).n == N_LONG
    args = ["envelope", str(path), "--samples", "40", "--seed", "0"]
    assert main([*args, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert main(args) == 0
    out = capsys.readouterr().out
    assert max(len(line) for line in out.splitlines()) <= 100
    # every peak's pose is printed, with every value, in q's order
    text = out.split("poses of the peaks")[1]
    for i, name in enumerate(doc["joint_names"]):
        if doc["max_abs"][i] < 1e-9:  # gravity does not load it: no pose to list
            continue
        block = text.split(f"  {name}:\n")[1].split(":\n")[0]
        values = [float(v) for v in re.findall(r"-?\d+\.\d+", block)[:N_LONG]]
        assert np.allclose(values, doc["argmax_q"][i], atol=5e-4), name


def test_short_envelope_poses_stay_in_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["envelope", "ur5", "--samples", "40", "--seed", "0"]) == 0
    out = capsys.readouterr().out
    assert "poses of the peaks" not in out
    assert re.search(r"joint2 .*\((-?\d\.\d{3}, ){5}-?\d\.\d{3}\)", out)


# -- envelope --motors --plot draws the holding limits --------------------------------------
def test_envelope_plot_draws_each_motors_holding_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    from dqgravity.analysis.plots import LIMIT_GID

    figures: list[Any] = []
    saved = Figure.savefig

    def record(self: Any, *args: Any, **kwargs: Any) -> None:
        figures.append(self)
        saved(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", record)
    motors = tmp_path / "motors.toml"
    motors.write_text(
        "[joint2]\ngain = 1.0\ntorque_limit = 60.0\n"
        "[joint3]\ngain = 2.0\ncurrent_limit = 25.0\n"  # 50 N m
        "[joint4]\ngain = 1.0\n",  # no limit: nothing drawn
        encoding="utf-8",
    )
    plot = tmp_path / "envelope.png"
    args = ["envelope", "ur5", "--samples", "40", "--seed", "0", "--payload", "flange"]
    args += ["3", "0", "0", "0.05", "--motors", str(motors), "--plot", str(plot)]
    assert main(args) == 1  # joint2 needs 84 N m
    capsys.readouterr()
    assert plot.stat().st_size > 0 and len(figures) == 1
    ax = figures[0].axes[0]
    marks = [c for c in ax.collections if c.get_gid() == LIMIT_GID]
    assert len(marks) == 1
    segments = marks[0].get_segments()
    ys = sorted(float(s[0][1]) for s in segments)
    assert ys == [50.0, 60.0]
    for s in segments:  # each line lies across its own joint's bar
        xs = sorted(float(x) for x in s[:, 0])
        bar = ax.patches[1 if s[0][1] == 60.0 else 2]
        assert xs[0] < bar.get_x() and xs[1] > bar.get_x() + bar.get_width()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["motor holding limit", "limit below the peak"]


def test_envelope_plot_without_motors_draws_no_limits(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    from dqgravity.analysis.plots import LIMIT_GID

    figures: list[Any] = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: figures.append(self))
    assert main(["envelope", "ur5", "--samples", "20", "--plot", str(tmp_path / "e.png")]) == 0
    assert not [c for c in figures[0].axes[0].collections if c.get_gid() == LIMIT_GID]


# -- torques warns about a centroid far outside the robot, as info does ------------------------
def test_torques_warns_on_a_file_in_millimetres_as_info_does(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # joints in metres, centres of mass exported in millimetres
    pitch = '<axis xyz="0 1 0"/><limit lower="-2" upper="2"/>'  # both joints'
    body = "\n".join(
        [
            urdf_link("base"),
            urdf_link("upper", 2.0, xyz="200 0 0"),
            urdf_link("fore", 1.0, xyz="150 0 0"),
            urdf_joint("shoulder", "base", "upper", extra=pitch),
            urdf_joint("elbow", "upper", "fore", extra=f'<origin xyz="0.4 0 0"/>{pitch}'),
        ]
    )
    path = write(tmp_path, urdf(body), "mm.urdf")
    assert main(["info", str(path), "--json"]) == 0
    far = [w for w in json.loads(capsys.readouterr().out)["warnings"] if "mm read as m" in w]
    assert len(far) == 2
    assert main(["torques", str(path), "--q", "0", "0"]) == 0
    captured = capsys.readouterr()
    assert "N m" in captured.out
    assert captured.err.splitlines() == [f"dqgravity: warning: {w}" for w in far]


def test_torques_is_quiet_on_a_sound_model(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["torques", str(example_robot(UR5_URDF)), "--q", *["0.1"] * 6]) == 0
    assert capsys.readouterr().err == ""


# -- info tells a floating root ---------------------------------------------------------------
def test_info_says_the_urdf_had_a_floating_root(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    body = "\n".join(
        [
            urdf_link("world"),
            urdf_link("pelvis", 5.0),
            urdf_link("leg", 2.0, xyz="0 0 -0.2"),
            urdf_joint("root_joint", "world", "pelvis", "floating"),
            urdf_joint("hip", "pelvis", "leg", extra='<limit lower="-1" upper="1"/>'),
        ]
    )
    path = write(tmp_path, urdf(body), "legged.urdf")
    model = dqg.load(path)
    assert model.floating_base == "root_joint" and model.link_names[0] == "pelvis"
    assert main(["info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["floating_base"] == "root_joint"
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "floating base: joint 'root_joint'" in out and "base_orientation" in out
    # a fixed base says nothing of the kind
    assert dqg.load("ur5").floating_base is None
    assert main(["info", "ur5"]) == 0
    assert "floating" not in capsys.readouterr().out


def test_info_says_the_mjcf_had_a_free_joint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("mujoco")
    path = tmp_path / "floating.xml"
    path.write_text(
        """<mujoco><worldbody>
  <body name="torso"><freejoint name="root"/><geom size="0.1" mass="5"/>
    <body name="arm" pos="0 0 -0.2"><joint name="hinge" axis="0 1 0" range="-1 1"/>
      <geom size="0.05" mass="1"/></body></body>
</worldbody></mujoco>""",
        encoding="utf-8",
    )
    assert dqg.load(path).floating_base == "root"
    assert main(["info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["floating_base"] == "root"
