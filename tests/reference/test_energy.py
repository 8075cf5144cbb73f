"""Potential energy and centre of mass: Pinocchio, an independent forward kinematics, and
the torques as the energy's gradient (paper eq. 1)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import dqgravity as dqg

from .._trees import TreeSpec, link_poses, movable_tree, potential_energy, random_tree, rot_quat
from ..conftest import central_differences, pinocchio_model, random_pose, random_unit_quaternion

FLANGE = 0.0823  # the flange sits l6 along z of O_6


@pytest.mark.parametrize("seed", range(5))
def test_ur5_energy_and_com_match_pinocchio(pin: Any, ur5: dqg.Model, seed: int) -> None:
    rng = np.random.default_rng(seed)
    gravity = rng.normal(size=3) * 5
    load = dqg.Centroid(float(rng.uniform(0.5, 3)), rng.normal(size=3) * 0.05)
    flange = {5: [dqg.Centroid(load.mass, np.add(load.com, [0, 0, FLANGE]))]}
    model = pinocchio_model(ur5, flange, gravity)
    data = model.createData()
    for q in rng.uniform(-np.pi, np.pi, (4, 6)):
        kw = {"gravity": gravity, "payload": {"flange": load}}
        v = ur5.potential_energy(q, **kw)
        com = ur5.center_of_mass(q, **kw)
        assert v == pytest.approx(pin.computePotentialEnergy(model, data, q), abs=1e-10)
        np.testing.assert_allclose(com, pin.centerOfMass(model, data, q), rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_random_tree_energy_and_com_match_pinocchio(pin: Any, seed: int) -> None:
    """Pinocchio leaves out bodies fixed to the base; they are added back here."""
    rng = np.random.default_rng(300 + seed)
    _, robot = movable_tree(rng, int(rng.integers(3, 10)))
    gravity = rng.normal(size=3) * 5
    model = pinocchio_model(robot, gravity=gravity)
    data = model.createData()
    m0, s0 = robot.base_centroid[0], robot.base_centroid[1:]
    for q in rng.uniform(-2, 2, (3, robot.n)):
        v_pin = pin.computePotentialEnergy(model, data, q) - gravity @ s0
        m_pin = pin.computeTotalMass(model)
        com_pin = (m_pin * pin.centerOfMass(model, data, q) + s0) / (m_pin + m0)
        assert robot.potential_energy(q, gravity=gravity) == pytest.approx(v_pin, abs=1e-10)
        np.testing.assert_allclose(robot.center_of_mass(q), com_pin, rtol=0, atol=1e-12)


def com_by_forward_kinematics(
    spec: TreeSpec, robot: dqg.Model, q: np.ndarray, payload: dict[str, list[dqg.Centroid]]
) -> np.ndarray:
    poses = link_poses(spec, robot, q)
    masses = [(link, m, np.asarray(c)) for link, (m, c) in spec.links.items()]
    masses += [(link, c.mass, np.array(c.com)) for link, cs in payload.items() for c in cs]
    total = sum(m for _, m, _ in masses)
    moment = sum(m * (poses[link] @ np.append(c, 1.0))[:3] for link, m, c in masses)
    return np.asarray(moment) / total


@pytest.mark.parametrize("seed", range(8))
def test_random_tree_against_independent_kinematics(seed: int) -> None:
    """4x4 matrices from the description; base mass, every joint kind, payloads, any mount."""
    rng = np.random.default_rng(400 + seed)
    spec, robot = movable_tree(rng, int(rng.integers(2, 12)))
    links = list(spec.links)
    payload = {
        links[int(rng.integers(0, len(links)))]: [dqg.Centroid(1.2, rng.normal(size=3) * 0.1)]
    }
    gravity = rng.normal(size=3) * 5
    base = random_unit_quaternion(rng)
    q = rng.uniform(-2, 2, robot.n)
    v = robot.potential_energy(q, gravity=gravity, base_orientation=base, payload=payload)
    assert v == pytest.approx(potential_energy(spec, robot, q, gravity, base, payload), abs=1e-10)
    com = robot.center_of_mass(q, payload=payload)
    np.testing.assert_allclose(com, com_by_forward_kinematics(spec, robot, q, payload), atol=1e-12)
    # the world-frame energy is -M g . (base rotation applied to the centre of mass)
    total = robot.total_mass + 1.2
    assert v == pytest.approx(-total * gravity @ (rot_quat(base) @ com), abs=1e-10)


@pytest.mark.parametrize("seed", range(8))
def test_torques_are_the_gradient_of_the_model_potential_energy(seed: int) -> None:
    """``gravity_torques`` = d ``potential_energy`` / dq (central differences of the
    library's own energy), every joint kind, any mount, a payload on the last link."""
    rng = np.random.default_rng(500 + seed)
    _, robot = movable_tree(rng, int(rng.integers(2, 12)))
    kw = random_pose(rng, robot)
    q = rng.uniform(-2, 2, robot.n)
    gradient = central_differences(robot.potential_energy, q, **kw)
    tau = robot.gravity_torques(q, **kw)
    np.testing.assert_allclose(tau, gradient, rtol=0, atol=1e-7 * max(1.0, np.abs(tau).max()))


def test_batch_shapes_and_total_mass() -> None:
    rng = np.random.default_rng(9)
    spec = random_tree(rng, n_links=6)
    robot = spec.build()
    assert robot.total_mass == pytest.approx(sum(m for m, _ in spec.links.values()), abs=1e-12)
    q = rng.uniform(-2, 2, (2, 3, robot.n))
    v = robot.potential_energy(q)
    com = robot.center_of_mass(q)
    assert v.shape == (2, 3)
    assert com.shape == (2, 3, 3)
    for idx in np.ndindex(2, 3):
        assert v[idx] == pytest.approx(float(robot.potential_energy(q[idx])), abs=1e-12)
        np.testing.assert_allclose(com[idx], robot.center_of_mass(q[idx]), atol=1e-12)


def test_massless_robot_has_its_com_at_the_base_origin() -> None:
    b = dqg.Builder("ghost")
    b.add_link("base")
    b.add_link("arm")
    b.add_joint("hinge", "base", "arm", "revolute", xyz=(0.5, 0, 0))
    robot = b.build()
    np.testing.assert_array_equal(robot.center_of_mass([0.3]), [0.0, 0.0, 0.0])
    assert robot.potential_energy([0.3]) == 0.0
    assert robot.total_mass == 0.0


def test_energy_rejects_bad_input(ur5: dqg.Model) -> None:
    with pytest.raises(dqg.InputError, match="not a unit quaternion"):
        ur5.potential_energy(np.zeros(6), base_orientation=(1, 1, 0, 0))
    with pytest.raises(dqg.InputError, match="unknown link 'hand'"):
        ur5.center_of_mass(np.zeros(6), payload={"hand": dqg.Centroid(1.0)})
    with pytest.raises(dqg.InputError, match=r"gravity must have shape \(3,\)"):
        ur5.center_of_mass(np.zeros(6), gravity=(0, -9.81))
