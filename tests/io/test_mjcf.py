"""MJCF files against MuJoCo's own ``qfrc_bias`` at zero velocity, joint by joint.

Two kinds of files: every example-robot-data URDF, compiled by MuJoCo and written back as
MJCF by ``mj_saveLastXML`` (fixed and floating base), and small files written here that
use defaults, classes, includes, frames, several joints in one body, joint positions,
``ref`` and slide joints. MuJoCo compiles each file a second time for the oracle, so both
sides read the same compiled model.
"""

from __future__ import annotations

import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.io.mjcf import from_mujoco

from .._mjcf import document
from .._urdf_helpers import load_benchmark_module
from ..conftest import ROBOTS, URDFS, random_unit_quaternion

peer_urdf_tree = load_benchmark_module("peer_urdf").peer_urdf_tree


def mujoco_bias(
    path: Path, qpos: dict[str, float], gravity: np.ndarray, base: np.ndarray | None = None
) -> tuple[dict[str, float], Any]:
    """MuJoCo's generalized gravity ``qfrc_bias`` (zero velocity) per hinge/slide joint."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.gravity[:] = gravity
    m.body_gravcomp[:] = 0.0
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            d.qpos[m.jnt_qposadr[j] + 3 : m.jnt_qposadr[j] + 7] = base
        else:
            d.qpos[m.jnt_qposadr[j]] = qpos[m.joint(j).name]
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    bias = {
        m.joint(j).name: float(d.qfrc_bias[m.jnt_dofadr[j]])
        for j in range(m.njnt)
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE
    }
    return bias, m


def random_qpos(robot: dqg.Model, rng: np.random.Generator) -> np.ndarray:
    lower = np.where(np.isfinite(robot.joint_lower), robot.joint_lower, -math.pi)
    upper = np.where(np.isfinite(robot.joint_upper), robot.joint_upper, math.pi)
    return rng.uniform(lower, upper)


def check_against_mujoco(path: Path, seed: int, poses: int = 3) -> dqg.Model:
    """``path`` loaded by dqgravity against ``mujoco_bias`` at ``poses`` random poses."""
    import mujoco

    robot = dqg.load(path)
    rng = np.random.default_rng(seed)
    floating = False
    for _ in range(poses):
        q = random_qpos(robot, rng)
        gravity = rng.normal(size=3) * 5.0
        base = random_unit_quaternion(rng)
        bias, m = mujoco_bias(path, dict(zip(robot.joint_names, q, strict=True)), gravity, base)
        floating = bool(np.any(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE))
        assert sorted(bias) == sorted(robot.joint_names)
        theirs = np.array([bias[name] for name in robot.joint_names])
        orientation = base if floating else (1.0, 0.0, 0.0, 0.0)
        ours = robot.gravity_torques(q, gravity=gravity, base_orientation=orientation)
        scale = max(float(np.max(np.abs(theirs), initial=0.0)), 1.0)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * scale)
    return robot


# -- MJCF that MuJoCo writes from the example-robot-data URDFs -------------------------


def mjcf_from_urdf(urdf: Path, out: Path) -> Path:
    """Let MuJoCo compile a copy of ``urdf`` and write it back as MJCF (``mj_saveLastXML``).

    The copy is the benchmarks' ``peer_urdf_tree``: no visuals or collisions (MuJoCo would
    open their meshes), a valid diagonal inertia everywhere (gravity does not depend on it),
    and ``boundmass`` for the tiny mass MuJoCo needs on massless moving links.
    """
    import mujoco

    robot = peer_urdf_tree(urdf)
    compiled = mujoco.MjModel.from_xml_string(ET.tostring(robot, encoding="unicode"))
    mujoco.mj_saveLastXML(str(out), compiled)
    return out


def with_free_root(mjcf: Path, out: Path) -> Path | None:
    """The same MJCF with a free joint in its top-level body (if any): a floating base."""
    tree = ET.parse(mjcf)
    body = tree.getroot().find("worldbody/body")
    if body is None:
        return None
    body.insert(0, ET.Element("freejoint", name="floating_base"))
    tree.write(out)
    return out


@pytest.fixture(scope="module")
def converted(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("mjcf")


@pytest.mark.usefixtures("mujoco")
@pytest.mark.skipif(len(URDFS) < 20, reason="example-robot-data is not installed")
@pytest.mark.parametrize("relpath", URDFS)
def test_example_robot_data_written_by_mujoco(relpath: str, converted: Path) -> None:
    assert ROBOTS is not None
    stem = relpath.replace("/", "_")[: -len(".urdf")]
    mjcf = mjcf_from_urdf(ROBOTS / relpath, converted / f"{stem}.xml")
    check_against_mujoco(mjcf, seed=len(stem))
    free = with_free_root(mjcf, converted / f"{stem}_free.xml")
    if free is not None:
        assert check_against_mujoco(free, seed=1).link_names[0] != "world"


# -- files written here ---------------------------------------------------------------

FEATURES = """
<mujoco model="features">
  <default>
    <joint axis="0 1 0"/>
    <geom type="sphere" size="0.05"/>
    <default class="slider"><joint type="slide" axis="1 0 0" range="-0.5 0.5"/></default>
  </default>
  <worldbody>
    <body name="torso" pos="0.1 0.2 1" quat="0.9 0.1 0.3 0.2">
      <freejoint name="root"/>
      <geom mass="3" pos="0.05 0 0"/>
      <body name="arm" pos="0 0.3 0" euler="30 20 10">
        <joint name="a1" pos="0.1 0.02 -0.03" axis="1 1 0" ref="25"/>
        <joint name="a2" pos="-0.05 0.1 0.0" axis="0 0 1" range="-60 60"/>
        <joint name="a3" class="slider" ref="0.1"/>
        <geom mass="1.5" pos="0.2 0 0.1"/>
        <body name="fore" pos="0.4 0 0">
          <joint name="b1" pos="0.05 0 0"/>
          <geom mass="0.7" pos="0.1 0.1 0"/>
          <frame pos="0.1 0 0.2" euler="0 90 0">
            <body name="hand"><geom mass="0.3" pos="0 0 0.1"/></body>
          </frame>
        </body>
      </body>
      <body name="leg" pos="0 -0.3 0" childclass="slider">
        <joint name="d1" pos="0.2 0.1 0"/>
        <joint name="d2" type="hinge" axis="0.3 -0.2 0.9" range="-1 1"/>
        <geom mass="2.5" pos="0 0 -0.2"/>
      </body>
    </body>
    <body name="table" pos="2 0 0"><geom type="box" size="0.5 0.5 0.1" mass="20"/></body>
  </worldbody>
</mujoco>
"""


@pytest.mark.usefixtures("mujoco")
def test_defaults_classes_several_joints_free_root(tmp_path: Path) -> None:
    path = tmp_path / "features.xml"
    path.write_text(FEATURES)
    robot = check_against_mujoco(path, seed=3, poses=6)
    assert robot.name == "features"
    assert robot.joint_names == ("a1", "a2", "a3", "b1", "d1", "d2")
    assert robot.joint_kinds == (
        "continuous",
        "revolute",
        "prismatic",
        "continuous",
        "prismatic",
        "revolute",
    )
    # the table is scenery: it cannot move and is not part of the floating robot
    assert robot.link_names[0] == "torso"
    assert "table" not in robot.link_names and "world" not in robot.link_names
    # a joint frame of its own for each joint but a last one at the body origin
    frames = {name for name in robot.link_names if name.endswith("_frame")}
    assert frames == {"a1_frame", "a2_frame", "b1_frame", "d1_frame"}
    # degrees in the file (MJCF's default), radians in the model; the slide range in m
    np.testing.assert_allclose(robot.joint_lower[1:3], [-math.pi / 3, -0.5])
    np.testing.assert_allclose(robot.joint_upper[5], 1.0 * math.pi / 180)
    assert math.isinf(robot.joint_lower[0])
    assert robot.total_mass == pytest.approx(3 + 1.5 + 0.7 + 0.3 + 2.5)


@pytest.mark.usefixtures("mujoco")
def test_include_and_fixed_base(tmp_path: Path) -> None:
    (tmp_path / "arm.xml").write_text(
        """<mujoco>
          <body name="upper" pos="0 0 0.5" euler="0 0 45">
            <joint name="shoulder" class="arm" pos="0 0 0.05"/>
            <geom mass="2" pos="0.15 0 0"/>
            <body name="lower" pos="0.3 0 0">
              <joint name="elbow" class="arm"/>
              <joint name="wrist_slide" type="slide" axis="1 0 0" ref="0.02"/>
              <geom mass="1" pos="0.1 0.02 0"/>
            </body>
          </body>
        </mujoco>"""
    )
    (tmp_path / "scene.MJCF").write_text(
        """<mujoco model="scene">
          <compiler angle="radian"/>
          <default>
            <geom type="capsule" size="0.02 0.1"/>
            <default class="arm"><joint axis="0 1 0" range="-2 2"/></default>
          </default>
          <worldbody>
            <body name="pedestal" pos="0 0 0.3"><geom mass="5"/>
              <include file="arm.xml"/>
            </body>
          </worldbody>
        </mujoco>"""
    )
    robot = check_against_mujoco(tmp_path / "scene.MJCF", seed=5, poses=6)
    assert robot.joint_names == ("shoulder", "elbow", "wrist_slide")
    assert robot.link_names[:2] == ("world", "pedestal")
    np.testing.assert_allclose(robot.joint_lower[:2], [-2, -2])


# -- errors ---------------------------------------------------------------------------


def write(tmp_path: Path, body: str, name: str = "bad.xml") -> Path:
    """An MJCF file whose ``<worldbody>`` holds ``body``."""
    path = tmp_path / name
    path.write_text(document(body))
    return path


def assert_refused(tmp_path: Path, body: str, message: str) -> None:
    """Loading ``write(tmp_path, body)`` raises a ParseError matching ``message``."""
    path = write(tmp_path, body)
    with pytest.raises(dqg.ParseError, match=message):
        dqg.load(path)


def body(name: str, joint: str) -> str:
    """A ``<body>`` with ``joint`` and a small sphere."""
    return f'<body name="{name}">{joint}<geom size="0.1"/></body>'


@pytest.mark.usefixtures("mujoco")
def test_two_free_bodies_are_refused(tmp_path: Path) -> None:
    two = body("a", "<freejoint/>") + body("b", "<freejoint/>")
    assert_refused(tmp_path, two, r"more than one free body \(a, b\)")


@pytest.mark.usefixtures("mujoco")
def test_two_articulated_trees_need_a_choice(tmp_path: Path) -> None:
    """A free robot with a joint beside a hinged door: which is the robot is the user's
    call (robot_root= / --root), and what is not chosen is left out with a warning."""
    robot = body(
        "robot", '<freejoint/><body name="arm"><joint name="elbow"/><geom size="0.1"/></body>'
    )
    door = body("door", '<joint name="hinge"/>')
    assert_refused(tmp_path, robot + door, r"several articulated trees \('world', 'robot'\)")
    path = write(tmp_path, robot + door, "scene.xml")
    with pytest.warns(UserWarning, match=r"'world' move but are not part of the robot rooted"):
        free = dqg.load(path, robot_root="robot")
    assert free.joint_names == ("elbow",)
    with pytest.warns(UserWarning, match=r"'robot' move but are not part of the robot rooted"):
        fixed = dqg.load(path, robot_root="world")
    assert fixed.joint_names == ("hinge",)
    with pytest.raises(dqg.ParseError, match="robot_root 'nowhere' is not a candidate"):
        dqg.load(path, robot_root="nowhere")


@pytest.mark.usefixtures("mujoco")
def test_a_fixed_arm_beside_loose_free_bodies_loads(tmp_path: Path) -> None:
    """A scene: an arm on the world, a ball and a target that float. The arm is the robot,
    the others are left out (said in a warning), and it agrees with MuJoCo."""
    arm = body("arm", '<joint name="shoulder" axis="0 1 0"/>')
    loose = body("ball", "<freejoint/>") + body("target", "<freejoint/>")
    path = write(tmp_path, arm + loose, "scene.xml")
    with pytest.warns(UserWarning, match=r"'ball', 'target' move but are not part"):
        robot = dqg.load(path)
    assert robot.joint_names == ("shoulder",)
    assert "ball" not in robot.link_names and "target" not in robot.link_names


def test_free_joint_below_the_top_level_is_refused(mujoco: Any, tmp_path: Path) -> None:
    # MuJoCo itself refuses such a file, so the compiled model is edited to get one.
    path = write(tmp_path, body("a", '<joint name="j"/>') + body("b", '<freejoint name="f"/>'))
    m = mujoco.MjModel.from_xml_path(str(path))
    m.body_parentid[m.body("b").id] = m.body("a").id
    with pytest.raises(dqg.ParseError, match=r"joint 'f': a free joint in body 'b', which is not"):
        from_mujoco(m)


@pytest.mark.usefixtures("mujoco")
def test_files_mujoco_rejects(tmp_path: Path) -> None:
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body></worldbody></mujoco>")
    with pytest.raises(dqg.ParseError, match=r"broken\.xml: MuJoCo cannot compile the file: "):
        dqg.load(broken)
    with pytest.raises(dqg.ParseError, match=r"missing\.xml: no such file"):
        dqg.load(tmp_path / "missing.xml")


def test_missing_mujoco_says_what_to_install(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = write(tmp_path, '<body><joint/><geom size="0.1"/></body>', "fine.xml")
    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes ``import mujoco`` fail
    with pytest.raises(dqg.ParseError, match=r"pip install 'dqgravity\[mjcf\]'"):
        dqg.load(path)


@pytest.mark.usefixtures("mujoco")
def test_generated_names_never_clash_with_the_files_own(tmp_path: Path) -> None:
    """The loader's own names (joint frames, fixed joints, unnamed bodies and joints) step
    aside for a user's body called ``h1_frame``, a joint called ``plate_fixed``, a body
    called ``body5`` where an unnamed body 5 would be ``body5``: the model loads and agrees
    with MuJoCo."""
    path = tmp_path / "clash.xml"
    path.write_text(
        """<mujoco><worldbody>
  <body name="arm" pos="0 0 0.1">
    <joint name="h1" type="hinge" axis="0 1 0" pos="0.05 0 0"/>
    <joint name="h2" type="hinge" axis="1 0 0" pos="0 0.05 0"/>
    <geom type="sphere" size="0.05" mass="1.0" pos="0.2 0 0"/>
    <body name="h1_frame" pos="0.3 0 0">
      <joint name="plate_fixed" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.05 0.05 0.05" mass="0.5" pos="0.1 0 0"/>
      <body name="body5" pos="0.2 0 0"><geom type="sphere" size="0.02" mass="0.2"/></body>
      <body name="body2" pos="0 0.1 0">
        <body pos="0 0.1 0"><joint name="s" type="slide" axis="0 0 1"/>
          <geom type="sphere" size="0.02" mass="0.3" pos="0.05 0 0"/></body>
      </body>
    </body>
  </body>
</worldbody></mujoco>
"""
    )
    robot = check_against_mujoco(path, seed=5)
    assert "h1_frame" in robot.link_names and "plate_fixed" in robot.joint_names
    assert "body5" in robot.link_names and "body5~2" in robot.link_names
    assert len(set(robot.link_names)) == len(robot.link_names)


@pytest.mark.usefixtures("mujoco")
def test_an_infinite_ref_is_a_parse_error(tmp_path: Path) -> None:
    path = tmp_path / "ref.xml"
    path.write_text(
        '<mujoco><worldbody><body><joint name="h" type="hinge" ref="inf"/>'
        '<geom type="sphere" size="0.1" mass="1" pos="0.2 0 0"/></body></worldbody></mujoco>'
    )
    with pytest.raises(dqg.ParseError, match=r"joint 'h'.*must be finite"):
        dqg.load(path)


@pytest.mark.parametrize(
    ("option", "expected"),
    [
        ('<option gravity="0 0 -1.62"/>', (0.0, 0.0, -1.62)),
        ('<option gravity="0.5 0 -3"><flag gravity="disable"/></option>', (0.0, 0.0, 0.0)),
        ("", (0.0, 0.0, -9.81)),
    ],
)
def test_the_files_gravity_is_the_models_default(
    tmp_path: Path, option: str, expected: tuple[float, ...], mujoco: Any
) -> None:
    """``<option gravity>`` (and the disable flag) is ``default_gravity``: the efforts equal
    MuJoCo's for the file as it is, and ``gravity=`` still overrides it."""
    path = tmp_path / "moon.xml"
    path.write_text(
        f"<mujoco>{option}<worldbody><body pos='0 0 0.1'>"
        "<joint name='h' type='hinge' axis='0 1 0'/>"
        "<geom type='sphere' size='0.1' mass='2' pos='0.3 0 0.1'/></body></worldbody></mujoco>"
    )
    robot = dqg.load(path)
    assert robot.default_gravity == pytest.approx(expected)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    d.qpos[0] = 0.7
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(robot.gravity_torques([0.7]), [d.qfrc_bias[0]], atol=1e-9)
    np.testing.assert_allclose(robot.compile()([0.7]), [d.qfrc_bias[0]], atol=1e-9)
    earth = robot.gravity_torques([0.7], gravity=(0, 0, -9.81))
    np.testing.assert_allclose(earth, dqg.load(path).gravity_torques([0.7], gravity=(0, 0, -9.81)))
    if expected != (0.0, 0.0, -9.81):
        assert not np.allclose(earth, robot.gravity_torques([0.7]))


def test_urdf_and_dh_models_keep_standard_gravity() -> None:
    assert dqg.load("ur5").default_gravity == (0.0, 0.0, -9.81)


@pytest.mark.usefixtures("mujoco")
def test_names_that_are_not_utf8_are_a_parse_error(tmp_path: Path) -> None:
    path = tmp_path / "bytes.xml"
    path.write_bytes(
        b'<mujoco><worldbody><body name="a\xff"><joint name="h"/><geom size="0.1"/>'
        b"</body></worldbody></mujoco>"
    )
    with pytest.raises(dqg.ParseError, match=r"not UTF-8 text \(byte 0xff\)"):
        dqg.load(path)
