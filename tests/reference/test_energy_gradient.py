"""Torques equal the gradient of the potential energy (paper eq. 1), on random trees."""

from __future__ import annotations

import numpy as np
import pytest

import dqgravity as dqg

from .._trees import potential_energy, random_tree
from ..conftest import random_unit_quaternion


@pytest.mark.parametrize("seed", range(12))
def test_torques_are_the_gradient_of_the_homogeneous_matrix_energy(seed: int) -> None:
    """``gravity_torques`` = dV/dq with V computed independently from 4x4 homogeneous
    matrices of the tree's description (``tests/_trees.py``), one or two payloads."""
    rng = np.random.default_rng(seed)
    spec = random_tree(rng, n_links=int(rng.integers(2, 12)))
    model = spec.build()
    gravity = rng.normal(size=3) * 5
    base = random_unit_quaternion(rng)
    links = list(spec.links)
    payload = {
        links[int(rng.integers(0, len(links)))]: [
            dqg.Centroid(float(rng.uniform(0.1, 2)), rng.normal(size=3) * 0.1)
            for _ in range(int(rng.integers(1, 3)))
        ]
    }
    q = rng.uniform(-np.pi, np.pi, size=model.n)
    tau = model.gravity_torques(q, gravity=gravity, base_orientation=base, payload=payload)
    h = 1e-6
    grad = np.empty(model.n)
    for i in range(model.n):
        dq = np.zeros(model.n)
        dq[i] = h
        up = potential_energy(spec, model, q + dq, gravity, base, payload)
        down = potential_energy(spec, model, q - dq, gravity, base, payload)
        grad[i] = (up - down) / (2 * h)
    scale = max(1.0, float(np.max(np.abs(grad), initial=0.0)))
    np.testing.assert_allclose(tau, grad, rtol=0, atol=1e-7 * scale)


def test_every_joint_kind_appears_in_the_random_trees() -> None:
    kinds = set()
    for seed in range(12):
        rng = np.random.default_rng(seed)
        kinds |= set(random_tree(rng, n_links=int(rng.integers(2, 12))).build().joint_kinds)
    assert kinds == {"revolute", "continuous", "prismatic", "helical"}


def test_helical_effort_is_torque_plus_pitch_times_force() -> None:
    # one helical joint along z carrying a mass off-axis, with gravity along -z and along x
    b = dqg.Builder("screw")
    b.add_link("base")
    b.add_link("nut", mass=2.0, com=(0.3, 0.0, 0.0))
    b.add_joint("screw", "base", "nut", "helical", axis=(0, 0, 1), pitch=0.01)
    model = b.build()
    # gravity along -z: only the force term, f = m g = 19.62 N, effort = pitch * f
    assert model.gravity_torques([0.0])[0] == pytest.approx(0.01 * 2.0 * 9.81, rel=1e-14)
    # gravity along -y at q = 0: torque about z of the mass at x = 0.3: m g x
    tau = model.gravity_torques([0.0], gravity=(0.0, -9.81, 0.0))[0]
    assert tau == pytest.approx(2.0 * 9.81 * 0.3, rel=1e-14)
