"""Ball and planar joints read from robot files, against the peers on the same files.

- MJCF ``ball`` joints (at an offset ``pos``, after a body ``quat``, sharing a body with a
  hinge, under a free root): the efforts equal MuJoCo's ``qfrc_bias`` at rest, the ball's
  three in MuJoCo's dof order (the child frame), with ``q`` laid out as ``qpos``.
- PyBullet's humanoid (``pybullet_data/humanoid/humanoid.urdf``, eight ``spherical``
  joints): the efforts and the base's wrench equal PyBullet's inverse dynamics at rest.
- A URDF ``planar`` joint equals MuJoCo's two slides and a hinge in the same places; an SDF
  ``ball`` joint equals the same robot written as a URDF with a ``spherical`` joint.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg

from .._mjcf import document
from ..conftest import assert_close, random_unit_quaternion

LEG = document(
    head='<option gravity="0.3 -0.4 -9.7"/>',
    bodies="""
    <body name="pelvis" pos="0 0 1">
      {root}
      <inertial pos="0 0 0.05" mass="8" diaginertia="0.1 0.1 0.1"/>
      <body name="thigh" pos="0.1 0.05 -0.1" quat="0.9 0.1 0.3 -0.2">
        <joint name="hip" type="ball" pos="0.02 -0.01 0.03"/>
        <inertial pos="0.01 0.02 -0.2" mass="3" diaginertia="0.05 0.04 0.01"/>
        <body name="shin" pos="0 0 -0.4">
          <joint name="knee" axis="0 1 0" range="-2 0.1"/>
          <joint name="twist" type="ball" pos="0 0.01 0"/>
          <inertial pos="0.03 0 -0.2" mass="2" diaginertia="0.03 0.03 0.005"/>
          <body name="foot" pos="0 0 -0.4">
            <joint name="ankle" type="ball"/>
            <inertial pos="0.05 0 -0.02" mass="0.7" diaginertia="0.003 0.003 0.001"/>
          </body>
        </body>
      </body>
    </body>
""",
)


def _from_qpos(robot: dqg.Model, m: Any, qpos: np.ndarray) -> np.ndarray:
    """Our ``q`` (nq,) of MuJoCo's ``qpos``: each row's coordinate, each ball's quaternion."""
    q = np.zeros(robot.nq)
    for i, name in enumerate(robot.joint_names):
        column = int(robot.q_angle_columns[i])
        if column >= 0:
            q[column] = qpos[m.jnt_qposadr[m.joint(name).id]]
    balls = dqg.model.configuration.ball_joint_names(robot)
    for name, column in zip(balls, robot.q_quaternion_columns, strict=False):
        start = m.jnt_qposadr[m.joint(name).id]
        q[column : column + 4] = qpos[start : start + 4]
    return q


def _dof_of_rows(robot: dqg.Model, m: Any) -> list[int]:
    """MuJoCo's dof of each of our rows (a ball's rows are its three dofs in order)."""
    out = []
    for name in robot.joint_names:
        if robot.joint_kinds[robot.joint_index(name)] == "ball":
            joint, axis = name[:-2], "xyz".index(name[-1])
            out.append(int(m.jnt_dofadr[m.joint(joint).id]) + axis)
        else:
            out.append(int(m.jnt_dofadr[m.joint(name).id]))
    return out


def _random_qpos(mujoco: Any, m: Any, rng: np.random.Generator) -> np.ndarray:
    """``qpos0`` with a uniform unit quaternion for each ball joint and a hinge angle in
    (-2, 0.1) (the knee's range) for each hinge; a free joint stays at ``qpos0``."""
    qpos = m.qpos0.copy()
    for j in range(m.njnt):
        start = m.jnt_qposadr[j]
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
            qpos[start : start + 4] = random_unit_quaternion(rng)
        elif m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            qpos[start] = rng.uniform(-2, 0.1)
    return qpos


@pytest.mark.parametrize("root", ["", '<freejoint name="float"/>'])
def test_mjcf_ball_joints_equal_mujoco(
    mujoco: Any, tmp_path: Path, rng: np.random.Generator, root: str
) -> None:
    path = tmp_path / "leg.xml"
    path.write_text(LEG.format(root=root))
    robot = dqg.load(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    assert robot.nv == m.nv - (6 if root else 0) and robot.nq == m.nq - (7 if root else 0)
    dofs = _dof_of_rows(robot, m)
    for _ in range(10):
        qpos = _random_qpos(mujoco, m, rng)
        d.qpos[:] = qpos
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        tau = robot.gravity_torques(_from_qpos(robot, m, qpos))
        assert_close(tau, d.qfrc_bias[dofs], rtol=1e-12, what="qfrc_bias")


def _humanoid() -> Path:
    """PyBullet's humanoid URDF: it ends with a NUL byte after ``</robot>``, which XML
    does not allow; the reader leaves it out and says so."""
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "humanoid" / "humanoid.urdf"


def test_pybullet_humanoid_spherical_joints(pybullet: Any, rng: np.random.Generator) -> None:
    path = _humanoid()
    with pytest.warns(UserWarning, match=r"humanoid\.urdf: 1 NUL byte\(s\) at the end"):
        robot = dqg.load(path)
    assert len(robot.ball_rows) == 8 and robot.nq == robot.nv + 8
    client = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.setGravity(0, 0, -9.81, physicsClientId=client)
        body = pybullet.loadURDF(
            str(path),
            useFixedBase=True,
            flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
        joints = [
            pybullet.getJointInfo(body, j, physicsClientId=client)
            for j in range(pybullet.getNumJoints(body, physicsClientId=client))
        ]
        moving = [(info[1].decode(), info[2]) for info in joints if info[2] != pybullet.JOINT_FIXED]
        for _ in range(5):
            pose = {
                name: random_unit_quaternion(rng)
                if kind == pybullet.JOINT_SPHERICAL
                else rng.uniform(-1, 0)
                for name, kind in moving
            }
            positions: list[float] = []
            for name, kind in moving:
                v = pose[name]
                positions.extend(
                    [v[1], v[2], v[3], v[0]] if kind == pybullet.JOINT_SPHERICAL else [v]
                )
            dofs = sum(3 if kind == pybullet.JOINT_SPHERICAL else 1 for _, kind in moving)
            # flags=1: the multibody's own inverse dynamics, the one that takes spherical
            # joints; it returns the base's 7 entries (force, torque and a 0) first and 4
            # a spherical joint (the torque and a 0)
            out = np.array(
                pybullet.calculateInverseDynamics(
                    body, positions, [0.0] * dofs, [0.0] * dofs, flags=1, physicsClientId=client
                )
            )
            q = np.zeros(robot.nq)
            expected = np.zeros(robot.nv)
            at = 7
            for name, kind in moving:
                if kind == pybullet.JOINT_SPHERICAL:
                    first = robot.joint_index(name + ":x")
                    column = robot.q_quaternion_columns[list(robot.ball_rows).index(first)]
                    q[column : column + 4] = pose[name]
                    expected[first : first + 3] = out[at : at + 3]
                    at += 4
                else:
                    i = robot.joint_index(name)
                    q[robot.q_angle_columns[i]] = pose[name]
                    expected[i] = out[at]
                    at += 1
            assert at == len(out)
            assert_close(robot.gravity_torques(q), expected, rtol=1e-9, what="humanoid")
            # PyBullet's base wrench leaves out the fixed base link's own weight
            m, *mc = robot.link_centroid[0]
            own = np.concatenate([[0.0, 0.0, 9.81 * m], -np.cross(mc, [0.0, 0.0, -9.81])])
            wrench = dqg.base_wrench(robot, q) - own
            assert_close(wrench[:3], out[:3], rtol=1e-9, what="base force")
            assert_close(wrench[3:], out[3:6], rtol=1e-9, what="base moment")
    finally:
        pybullet.disconnect(client)


PLANAR_URDF = """<robot name="table">
  <link name="base"/>
  <link name="puck">
    <inertial><origin xyz="0.1 0.2 0.05"/><mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="glide" type="planar">
    <parent link="base"/><child link="puck"/>
    <origin xyz="0.3 0 0.1" rpy="0.4 0.2 0.1"/><axis xyz="0 0 1"/>
  </joint>
</robot>
"""

PLANAR_MJCF = """<mujoco><compiler angle="radian"/><option gravity="0 0 -9.81"/>
  <worldbody><body name="frame" pos="0.3 0 0.1" euler="{euler}">
    <joint name="glide:t1" type="slide" axis="1 0 0"/>
    <joint name="glide:t2" type="slide" axis="0 1 0"/>
    <joint name="glide:theta" type="hinge" axis="0 0 1"/>
    <inertial pos="0.1 0.2 0.05" mass="2" diaginertia="0.01 0.01 0.01"/>
  </body></worldbody></mujoco>
"""


def test_urdf_planar_joint_equals_two_slides_and_a_hinge(
    mujoco: Any, tmp_path: Path, rng: np.random.Generator
) -> None:
    urdf = tmp_path / "planar.urdf"
    urdf.write_text(PLANAR_URDF)
    robot = dqg.load(urdf)
    assert robot.joint_names == ("glide:t1", "glide:t2", "glide:theta")
    # URDF rpy is Rz(yaw) Ry(pitch) Rx(roll): MuJoCo's extrinsic xyz Euler angles
    xml = PLANAR_MJCF.format(euler="0.4 0.2 0.1")
    m = mujoco.MjModel.from_xml_string(
        xml.replace('<compiler angle="radian"/>', '<compiler angle="radian" eulerseq="XYZ"/>')
    )
    d = mujoco.MjData(m)
    for _ in range(5):
        q = rng.uniform(-1, 1, size=3)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        assert_close(robot.gravity_torques(q), d.qfrc_bias, rtol=1e-12, what="planar")


BALL_SDF = """<?xml version="1.0"?>
<sdf version="1.9"><model name="pendulum">
  <link name="base"><inertial><mass>1</mass></inertial></link>
  <link name="bob"><pose>0.1 0.2 -0.5 0.3 0.2 0.1</pose>
    <inertial><pose>0 0.05 -0.1 0 0 0</pose><mass>1.5</mass></inertial></link>
  <joint name="pivot" type="ball"><parent>base</parent><child>bob</child>
    <pose>0 0 0.5 0 0 0</pose></joint>
</model></sdf>
"""

BALL_URDF = """<robot name="pendulum">
  <link name="base"><inertial><mass value="1"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="frame"/>
  <link name="bob"><inertial><origin xyz="0 0.05 -0.1"/><mass value="1.5"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="pivot" type="spherical"><parent link="base"/><child link="frame"/>
    <origin xyz="{xyz}" rpy="0.3 0.2 0.1"/></joint>
  <joint name="down" type="fixed"><parent link="frame"/><child link="bob"/>
    <origin xyz="0 0 -0.5"/></joint>
</robot>
"""


def test_sdf_ball_joint_equals_the_urdf_spherical_joint(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    """The SDF joint frame sits 0.5 above the bob in the bob's frame; the URDF writes the
    same frame as its joint origin."""
    sdf = tmp_path / "pendulum.sdf"
    sdf.write_text(BALL_SDF)
    from dqgravity.algebra.quaternion import qfrom_rpy, qrotate

    above = np.array([0.1, 0.2, -0.5]) + qrotate(qfrom_rpy([0.3, 0.2, 0.1]), [0.0, 0.0, 0.5])
    urdf = tmp_path / "pendulum.urdf"
    urdf.write_text(BALL_URDF.format(xyz=" ".join(f"{v:.17g}" for v in above)))
    a, b = dqg.load(sdf), dqg.load(urdf)
    assert a.nq == b.nq == 4
    quats = random_unit_quaternion(rng, (6,))
    assert_close(a.gravity_torques(quats), b.gravity_torques(quats), rtol=1e-12, what="sdf")
    assert np.max(np.abs(a.gravity_torques(quats))) > 1.0


def test_mjcf_ball_joint_dynamics_equal_mj_inverse(
    mujoco: Any, tmp_path: Path, rng: np.random.Generator
) -> None:
    """A ball joint's ``qd`` and ``qdd`` are MuJoCo's ``qvel`` and ``qacc`` (the angular
    velocity and its rate in the child frame): ``inverse_dynamics`` equals ``mj_inverse``."""
    path = tmp_path / "leg.xml"
    path.write_text(LEG.format(root=""))
    robot = dqg.load(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    dofs = _dof_of_rows(robot, m)
    for _ in range(5):
        qpos = _random_qpos(mujoco, m, rng)
        qvel, qacc = rng.normal(size=m.nv), rng.normal(size=m.nv)
        d.qpos[:], d.qvel[:], d.qacc[:] = qpos, qvel, qacc
        mujoco.mj_inverse(m, d)
        q = _from_qpos(robot, m, qpos)
        ours = robot.inverse_dynamics(q, qvel[dofs], qacc[dofs])
        assert_close(ours, d.qfrc_inverse[dofs], rtol=1e-10, what="mj_inverse")
        mujoco.mj_forward(m, d)
        assert_close(robot.nonlinear_effects(q, qvel[dofs]), d.qfrc_bias[dofs], rtol=1e-10)
