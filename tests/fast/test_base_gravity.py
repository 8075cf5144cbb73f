"""Gravity in the base frame on the fast path: the reference's quaternion products to
round-off, and Pinocchio's gravity vector on a tilted base, per call and per kernel."""

from __future__ import annotations

from types import ModuleType

import numpy as np

import dqgravity as dqg
from dqgravity.fast.compiled import rotated_into_base
from dqgravity.model.defaults import DEFAULT_GRAVITY
from dqgravity.reference.gravity import base_gravity

from ..conftest import pinocchio_model, random_q, random_unit_quaternion


def test_rotation_into_the_base_is_the_quaternion_product() -> None:
    rng = np.random.default_rng(4)
    r = random_unit_quaternion(rng, (500,))
    g = rng.normal(size=(500, 3)) * rng.choice([1e-3, 1.0, 9.81, 1e3], size=(500, 1))
    for r_k, g_k in zip(r, g, strict=True):
        scale = max(1.0, float(np.max(np.abs(g_k))))
        assert np.max(np.abs(rotated_into_base(g_k, r_k) - base_gravity(g_k, r_k))) < 1e-14 * scale


def test_a_tilted_base_against_pinocchio(pin: ModuleType, ur5: dqg.Model) -> None:
    rng = np.random.default_rng(9)
    kernel = ur5.compile()
    for _ in range(20):
        r = random_unit_quaternion(rng)
        q = random_q(rng, ur5)
        world_from_base = pin.Quaternion(*r).toRotationMatrix()  # Eigen order: w, x, y, z
        g0 = world_from_base.T @ np.array(DEFAULT_GRAVITY)
        pm = pinocchio_model(ur5, gravity=g0)
        expected = pin.computeGeneralizedGravity(pm, pm.createData(), q)
        kernel.set(base_orientation=r)
        assert np.allclose(ur5.gravity_torques(q, base_orientation=r), expected, atol=1e-9)
        assert np.allclose(kernel(q), expected, atol=1e-9)
