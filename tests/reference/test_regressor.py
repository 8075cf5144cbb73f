"""The gravity regressor Y (..., n, 4 L): tau = Y @ centroid_parameters().

Oracles: the library's own efforts (Y @ theta, and the payload path, which moves a
centroid by the link placement instead of forward kinematics); finite differences of the
potential energy on homogeneous matrices (tests/_trees.py), one column at a time;
Pinocchio's joint torque regressor at zero velocity and acceleration.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg

from .._trees import link_poses, random_tree, rot_quat
from ..conftest import UR5_URDF, example_robot, random_unit_quaternion


@pytest.mark.parametrize("seed", range(6))
def test_regressor_times_parameters_is_the_efforts(seed: int) -> None:
    rng = np.random.default_rng(seed)
    robot = random_tree(rng, n_links=9).build()
    q = rng.uniform(-2, 2, size=(3, 4, robot.n))
    kw = {"gravity": rng.normal(size=3) * 5, "base_orientation": random_unit_quaternion(rng)}
    y = robot.gravity_regressor(q, **kw)
    assert y.shape == (3, 4, robot.n, 4 * len(robot.link_names))
    np.testing.assert_allclose(
        y @ robot.centroid_parameters(), robot.gravity_torques(q, **kw), rtol=1e-12, atol=1e-11
    )
    # batches: one configuration at a time gives the same rows
    np.testing.assert_allclose(robot.gravity_regressor(q[1, 2], **kw), y[1, 2], atol=1e-13)


def test_centroid_parameters_are_the_link_centroids(ur5: dqg.Model) -> None:
    theta = ur5.centroid_parameters()
    assert theta.shape == (4 * len(ur5.link_names),)
    np.testing.assert_array_equal(theta, ur5.link_centroid.reshape(-1))
    k = ur5.link_index("link2")
    mass, com = 8.393, np.array([0.0, 0.2125, 0.11336])  # Table III
    np.testing.assert_allclose(theta[4 * k : 4 * k + 4], [mass, *(mass * com)])


@pytest.mark.parametrize("seed", range(4))
def test_link_columns_are_the_effect_of_a_payload_on_that_link(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    robot = random_tree(rng, n_links=8).build()
    q = rng.uniform(-2, 2, size=(5, robot.n))
    kw = {"gravity": rng.normal(size=3) * 5, "base_orientation": random_unit_quaternion(rng)}
    y = robot.gravity_regressor(q, **kw)
    plain = robot.gravity_torques(q, **kw)
    for k, link in enumerate(robot.link_names):
        c = dqg.Centroid(float(rng.uniform(0.1, 3)), rng.normal(size=3) * 0.3)
        loaded = robot.gravity_torques(q, payload={link: c}, **kw)
        np.testing.assert_allclose(
            y[..., 4 * k : 4 * k + 4] @ c.as_compact(), loaded - plain, atol=1e-11
        )


@pytest.mark.parametrize("seed", range(3))
def test_columns_are_derivatives_of_the_potential_energy(seed: int) -> None:
    """Y[i, 4l:4l+4] = d/dq_i of -(g_0 . t_l, R_l^T g_0), by central differences."""
    rng = np.random.default_rng(200 + seed)
    spec = random_tree(rng, n_links=7)
    robot = spec.build()
    gravity = rng.normal(size=3) * 5
    base = random_unit_quaternion(rng)
    g0 = rot_quat(base).T @ gravity
    q = rng.uniform(-2, 2, size=robot.n)
    y = robot.gravity_regressor(q, gravity=gravity, base_orientation=base)

    def potential_per_unit(qq: np.ndarray) -> np.ndarray:
        poses = link_poses(spec, robot, qq)
        rows = [
            np.concatenate([[-g0 @ poses[name][:3, 3]], -poses[name][:3, :3].T @ g0])
            for name in robot.link_names
        ]
        return np.concatenate(rows)

    h = 1e-6
    for i in range(robot.n):
        dq = np.zeros(robot.n)
        dq[i] = h
        fd = (potential_per_unit(q + dq) - potential_per_unit(q - dq)) / (2 * h)
        np.testing.assert_allclose(y[i], fd, atol=1e-7)


def test_links_fixed_to_the_base_have_zero_columns_and_masses_do_not_matter() -> None:
    rng = np.random.default_rng(7)
    robot = random_tree(rng, n_links=9).build()
    q = rng.uniform(-2, 2, size=(4, robot.n))
    y = robot.gravity_regressor(q)
    for k in np.flatnonzero(robot.link_joint < 0):
        assert not np.any(y[..., 4 * k : 4 * k + 4])
    heavier = replace(robot, link_centroid=robot.link_centroid * rng.uniform(0.5, 2, (1, 4)))
    np.testing.assert_allclose(heavier.gravity_regressor(q), y, atol=1e-14)
    np.testing.assert_allclose(
        y @ heavier.centroid_parameters(), heavier.gravity_torques(q), atol=1e-11
    )


def test_regressor_checks_its_arguments(ur5: dqg.Model) -> None:
    with pytest.raises(dqg.InputError, match=r"q has shape \(5,\)"):
        ur5.gravity_regressor(np.zeros(5))
    with pytest.raises(dqg.InputError, match="gravity"):
        ur5.gravity_regressor(np.zeros(6), gravity=(0, 0))
    with pytest.raises(dqg.InputError, match="not a unit quaternion"):
        ur5.gravity_regressor(np.zeros(6), base_orientation=(2, 0, 0, 0))


def test_ur5_urdf_regressor_matches_pinocchio(pin: Any, ur5_urdf: dqg.Model) -> None:
    """Pinocchio's joint torque regressor at v = a = 0: per joint, (m, m c) in the joint
    frame come first in each block of 10; the URDF child link's frame is the joint frame."""
    robot = ur5_urdf
    model = pin.buildModelFromUrdf(str(example_robot(UR5_URDF)))
    data = model.createData()
    rng = np.random.default_rng(11)
    base = random_unit_quaternion(rng)
    gravity = rng.normal(size=3) * 5
    model.gravity.linear = rot_quat(base).T @ gravity
    rows = [robot.joint_index(model.names[j]) for j in range(1, model.njoints)]
    v_index = [model.joints[j].idx_v for j in range(1, model.njoints)]
    for q in rng.uniform(-np.pi, np.pi, size=(5, robot.n)):
        y = robot.gravity_regressor(q, gravity=gravity, base_orientation=base)
        q_pin = np.empty(model.nq)
        q_pin[v_index] = q[rows]
        zeros = np.zeros(model.nv)
        reg = pin.computeJointTorqueRegressor(model, data, q_pin, zeros, zeros)
        for j in range(1, model.njoints):
            # the body frame at the joint frame: the URDF joint's child link
            (link,) = [
                f.name
                for f in model.frames
                if f.parentJoint == j and f.type == pin.BODY and f.placement.isIdentity()
            ]
            k = robot.link_index(link)
            block = reg[:, 10 * (j - 1) : 10 * (j - 1) + 4]
            np.testing.assert_allclose(y[rows, 4 * k : 4 * k + 4], block[v_index], atol=1e-10)
