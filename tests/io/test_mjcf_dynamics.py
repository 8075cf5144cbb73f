"""MJCF inertias and armature against MuJoCo's own compiled model and its inverse dynamics.

- Each body's rotational inertia about its joint's origin, from MuJoCo's world-frame data
  (``ximat diag(body_inertia) ximat^T`` at ``xipos``, moved to the joint's ``jnt_pos`` in
  the moved body by the parallel-axis theorem and turned into the body's axes ``xmat``),
  equals the model's ``body_inertia`` at random poses: a check of ``body_iquat`` and of
  the joint frames the loader adds, in which no code of the loader takes part.
- ``dqg.inverse_dynamics`` equals ``mj_inverse``'s ``qfrc_inverse + qfrc_passive`` (that
  is ``mj_rne`` with the accelerations plus ``dof_armature * qacc``; MuJoCo's docs:
  ``mj_rne`` leaves the armature out, ``mj_inverse`` adds it) with the base held still and
  MuJoCo's constraints (joint limits, friction loss) off.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.algebra.inertia import inertia_matrix
from dqgravity.analysis.diagnostics import unphysical_inertias

from .._mjcf import document
from ..conftest import ROBOTS, URDFS, random_unit_quaternion
from .test_mjcf import mjcf_from_urdf, random_qpos, with_free_root

needs_dynamics = pytest.mark.skipif(
    not hasattr(dqg, "inverse_dynamics"), reason="dqg.inverse_dynamics is not built yet"
)

#: Rotated geoms (principal axes off the body axes), a full inertia, several joints in a
#: body with positions and refs, slides, armature, welded bodies, a massless body with an
#: inertia (which MuJoCo accepts and uses).
ARM = document(
    model="inertias",
    head='<default><joint armature="0.02"/><geom type="box" size="0.06 0.03 0.02"/></default>',
    bodies="""
    <body name="torso" pos="0.1 -0.2 0.4" quat="0.9 0.1 -0.3 0.2">
      {free}
      <geom mass="4" pos="0.05 0.01 0" euler="10 40 -20"/>
      <body name="upper" pos="0 0.2 0.1" euler="30 -20 10">
        <joint name="a1" pos="0.1 0.02 -0.03" axis="1 1 0" ref="25" armature="0.15"/>
        <joint name="a2" pos="-0.05 0.1 0.0" axis="0 0 1" range="-60 60"/>
        <joint name="a3" type="slide" axis="1 0.2 0" ref="0.1" armature="0.4"/>
        <geom mass="1.5" pos="0.2 0 0.1" euler="25 -15 60"/>
        <geom type="capsule" size="0.02 0.1" mass="0.3" pos="0.1 0.1 0" euler="0 90 0"/>
        <body name="fore" pos="0.4 0 0">
          <joint name="b1" pos="0.05 0 0" axis="0 1 0"/>
          <inertial pos="0.1 0.05 -0.02" mass="0.8"
                    fullinertia="0.004 0.003 0.002 0.0004 -0.0003 0.0002"/>
          <body name="wrist_plate" pos="0.2 0 0.05" euler="0 45 30">
            <geom mass="0.4" pos="0.02 0 0.03" euler="5 10 15"/>
            <body name="sensor" pos="0.03 0.01 0">
              <inertial pos="0 0 0.01" mass="0" diaginertia="0.0002 0.0003 0.0004"/>
            </body>
          </body>
          <body name="hand" pos="0.25 0 0">
            <joint name="c1" type="hinge" axis="0.3 -0.2 0.9" armature="0"/>
            <geom mass="0.6" pos="0.05 0.02 0" euler="70 0 -35"/>
          </body>
        </body>
      </body>
    </body>
""",
)


def write_arm(tmp_path: Path, free: bool) -> Path:
    path = tmp_path / ("arm_free.xml" if free else "arm.xml")
    path.write_text(ARM.format(free='<freejoint name="root"/>' if free else ""))
    return path


def mujoco_state(m: Any, robot: dqg.Model, q: np.ndarray, base: np.ndarray | None) -> Any:
    """``mjData`` at the model's ``q`` (joints by name) with the base quaternion ``base``
    for a free root, after the kinematics."""
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    for j in range(m.njnt):
        adr = m.jnt_qposadr[j]
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            d.qpos[adr + 3 : adr + 7] = base
        else:
            d.qpos[adr] = q[robot.joint_index(m.joint(j).name)]
    mujoco.mj_kinematics(m, d)
    return d


def welded(m: Any, b: int) -> list[int]:
    """Body ``b`` and the bodies welded to it (no joints on the way down)."""
    out = [b]
    for c in range(b + 1, int(m.nbody)):
        if m.body_jntnum[c] == 0 and m.body_parentid[c] in out:
            out.append(c)
    return out


def mujoco_inertia_about(m: Any, d: Any, bodies: list[int], point: Any, axes: Any) -> np.ndarray:
    """The inertia (3, 3) of ``bodies`` about the world ``point``, in the world ``axes``."""
    total = np.zeros((3, 3))
    for c in bodies:
        rot = d.ximat[c].reshape(3, 3)
        r = d.xipos[c] - point
        total += rot @ np.diag(m.body_inertia[c]) @ rot.T
        total += m.body_mass[c] * (r @ r * np.eye(3) - np.outer(r, r))
    frame = np.asarray(axes).reshape(3, 3)
    return frame.T @ total @ frame


def check_body_inertias(path: Path, seed: int, poses: int = 3) -> dqg.Model:
    """The model's ``body_inertia`` and ``base_inertia`` against MuJoCo's data at random
    poses, and ``joint_armature`` against ``dof_armature``."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(path))
    robot = dqg.load(path)
    rng = np.random.default_rng(seed)
    free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    for _ in range(poses):
        q = random_qpos(robot, rng)
        d = mujoco_state(m, robot, q, random_unit_quaternion(rng))
        expected = np.zeros((robot.n, 3, 3))
        for b in range(1, int(m.nbody)):
            count = int(m.body_jntnum[b])
            last = int(m.body_jntadr[b]) + count - 1
            if count == 0 or m.jnt_type[last] == mujoco.mjtJoint.mjJNT_FREE:
                continue
            i = robot.joint_index(m.joint(last).name)
            # the joint frame's origin: jnt_pos in the moved body (MuJoCo's xanchor for a
            # hinge; a slide's xanchor is taken before it slides)
            origin = d.xpos[b] + d.xmat[b].reshape(3, 3) @ m.jnt_pos[last]
            expected[i] = mujoco_inertia_about(m, d, welded(m, b), origin, d.xmat[b])
        ours = inertia_matrix(robot.body_inertia)
        scale = max(float(np.max(np.abs(expected), initial=0.0)), 1e-6)
        np.testing.assert_allclose(ours, expected, rtol=0, atol=1e-12 * scale)
        root = int(m.jnt_bodyid[free[0]]) if free else 0
        base = mujoco_inertia_about(m, d, welded(m, root), d.xpos[root], d.xmat[root])
        np.testing.assert_allclose(inertia_matrix(robot.base_inertia), base, rtol=0, atol=1e-12)
    for j in range(m.njnt):
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
            armature = robot.joint_armature[robot.joint_index(m.joint(j).name)]
            assert armature == m.dof_armature[m.jnt_dofadr[j]]
    return robot


def check_inverse_dynamics(path: Path, seed: int, poses: int = 3) -> None:
    """``dqg.inverse_dynamics`` against ``mj_inverse`` (passive forces added back), the
    free root's velocity and acceleration zero, at random ``q``, ``qd``, ``qdd`` and
    gravity."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(path))
    m.body_gravcomp[:] = 0.0
    # no constraint forces (a URDF's friction is MuJoCo's frictionloss, a constraint; the
    # limits are others): the robot moves freely, as the inverse dynamics assume
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    robot = dqg.load(path)
    rng = np.random.default_rng(seed)
    dofs = np.array([m.jnt_dofadr[m.joint(name).id] for name in robot.joint_names], dtype=int)
    free = bool(np.any(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE))
    for _ in range(poses):
        q = random_qpos(robot, rng)
        qd, qdd = rng.normal(size=(2, robot.n)) * 2.0
        gravity = rng.normal(size=3) * 5.0
        base = random_unit_quaternion(rng)
        m.opt.gravity[:] = gravity
        d = mujoco_state(m, robot, q, base)
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        d.qvel[dofs], d.qacc[dofs] = qd, qdd
        mujoco.mj_inverse(m, d)
        theirs = (d.qfrc_inverse + d.qfrc_passive)[dofs]
        ours = dqg.inverse_dynamics(
            robot,
            q,
            qd,
            qdd,
            gravity=gravity,
            base_orientation=base if free else (1.0, 0.0, 0.0, 0.0),
        )
        scale = max(float(np.max(np.abs(theirs), initial=0.0)), 1.0)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * scale)


@pytest.mark.usefixtures("mujoco")
@pytest.mark.parametrize("free", [False, True])
def test_body_inertias_and_armature_equal_mujocos(tmp_path: Path, free: bool) -> None:
    robot = check_body_inertias(write_arm(tmp_path, free), seed=7, poses=4)
    assert robot.joint_names == ("a1", "a2", "a3", "b1", "c1")
    np.testing.assert_array_equal(robot.joint_armature, [0.15, 0.02, 0.4, 0.02, 0.0])
    # the rotated geoms give an inertia with products: the principal axes were turned
    fore = robot.link_inertia[robot.link_index("upper")]
    assert np.max(np.abs(fore[[1, 2, 4]])) > 1e-5
    # MuJoCo's fullinertia, given about the com in the body's axes, comes back as written
    np.testing.assert_allclose(
        robot.link_inertia[robot.link_index("fore")],
        [0.004, 0.0004, -0.0003, 0.003, 0.0002, 0.002],
        rtol=0,
        atol=1e-15,
    )


@pytest.mark.usefixtures("mujoco")
def test_a_massless_body_with_an_inertia_is_kept_and_reported(tmp_path: Path) -> None:
    robot = dqg.load(write_arm(tmp_path, free=False))
    sensor = robot.link_inertia[robot.link_index("sensor")]
    np.testing.assert_allclose(sensor, [0.0002, 0, 0, 0.0003, 0, 0.0004], atol=1e-18)
    found = unphysical_inertias(robot)
    assert len(found) == 1 and "'sensor'" in found[0]


def _fixed_and_free(
    relpath: str, tmp_path: Path, check: Callable[..., object], *, free_seed: int, poses: int
) -> None:
    """``check`` on an example-robot-data URDF compiled by MuJoCo (seeded by the path's
    length, ``poses`` poses), then, where it has one root body, on the same robot with a
    free joint at its root (one pose)."""
    assert ROBOTS is not None
    mjcf = mjcf_from_urdf(ROBOTS / relpath, tmp_path / "robot.xml")
    check(mjcf, seed=len(relpath), poses=poses)
    free = with_free_root(mjcf, tmp_path / "robot_free.xml")
    if free is not None:
        check(free, seed=free_seed, poses=1)


@pytest.mark.usefixtures("mujoco")
@pytest.mark.skipif(len(URDFS) < 20, reason="example-robot-data is not installed")
@pytest.mark.parametrize("relpath", URDFS[::4])
def test_example_robot_data_inertias(relpath: str, tmp_path: Path) -> None:
    _fixed_and_free(relpath, tmp_path, check_body_inertias, free_seed=2, poses=1)


@needs_dynamics
@pytest.mark.usefixtures("mujoco")
@pytest.mark.parametrize("free", [False, True])
def test_inverse_dynamics_equals_mj_inverse(tmp_path: Path, free: bool) -> None:
    check_inverse_dynamics(write_arm(tmp_path, free), seed=11, poses=6)


@needs_dynamics
@pytest.mark.usefixtures("mujoco")
@pytest.mark.skipif(len(URDFS) < 20, reason="example-robot-data is not installed")
@pytest.mark.parametrize("relpath", URDFS)
def test_example_robot_data_inverse_dynamics(relpath: str, tmp_path: Path) -> None:
    _fixed_and_free(relpath, tmp_path, check_inverse_dynamics, free_seed=3, poses=2)


def test_armature_is_checked_by_the_builder() -> None:
    b = dqg.Builder("arm")
    b.add_link("base")
    b.add_link("arm", mass=1.0, com=(0.3, 0.0, 0.0))
    for bad, message in (
        (-0.1, r"armature of joint 'h' must be finite and >= 0, got -0\.1"),
        (math.inf, r"armature of joint 'h' must be finite and >= 0, got inf"),
        (math.nan, r"armature of joint 'h' must be a number, got nan"),
        (2e15, r"armature of joint 'h' is 2e\+15, beyond 1e\+15 kg m\^2"),
    ):
        with pytest.raises(dqg.ModelError, match=message):
            b.add_joint("h", "base", "arm", axis=(0, 1, 0), armature=bad)
    with pytest.raises(dqg.ModelError, match=r"joint 'w' is fixed: it has no motion for an"):
        b.add_joint("w", "base", "arm", "fixed", armature=0.1)
    b.add_joint("h", "base", "arm", axis=(0, 1, 0), armature=0.25)
    assert b.build().joint_armature.tolist() == [0.25]


def test_armature_errors_name_the_file_and_line() -> None:
    b = dqg.Builder("arm")
    b.add_link("base")
    b.add_link("arm", mass=1.0)
    with pytest.raises(dqg.ParseError, match=r"robot\.urdf:12: <joint name='h'>: armature"):
        b.add_joint("h", "base", "arm", armature=-1.0, where=("robot.urdf", 12))
