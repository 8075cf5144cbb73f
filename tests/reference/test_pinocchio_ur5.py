"""The built-in UR5 against Pinocchio, built independently from the paper's data."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.model.builtin import UR5_LENGTHS, UR5_LINKS, ur5_neutral_transforms

from ..conftest import random_unit_quaternion, se3_from_dq


def pinocchio_ur5(payload: dict[int, list[tuple[float, np.ndarray]]]) -> Any:
    """Pinocchio model from eq. (37) and Table III; ``payload`` maps joint (1..6) to masses."""
    import pinocchio as pin

    model = pin.Model()
    parent = 0
    for i, (n_i, (mass, com)) in enumerate(
        zip(ur5_neutral_transforms(), UR5_LINKS, strict=True), start=1
    ):
        parent = model.addJoint(parent, pin.JointModelRZ(), se3_from_dq(n_i), f"joint{i}")
        model.appendBodyToJoint(
            parent, pin.Inertia(mass, np.array(com), np.eye(3) * 1e-3), pin.SE3.Identity()
        )
        for m, c in payload.get(i, []):
            model.appendBodyToJoint(parent, pin.Inertia(m, c, np.zeros((3, 3))), pin.SE3.Identity())
    return model


@pytest.mark.parametrize("seed", range(8))
def test_ur5_matches_pinocchio(pin: Any, ur5: dqg.Model, seed: int) -> None:
    rng = np.random.default_rng(seed)
    base = random_unit_quaternion(rng)
    gravity = rng.normal(size=3) * 5.0
    # a payload on a moving link and one on the flange (behind the fixed joint)
    k = int(rng.integers(1, 7))
    m1, c1 = float(rng.uniform(0.1, 3.0)), rng.normal(size=3) * 0.1
    m2, c2 = float(rng.uniform(0.1, 3.0)), rng.normal(size=3) * 0.1
    payload = {f"link{k}": dqg.Centroid(m1, c1), "flange": [dqg.Centroid(m2, c2)]}
    flange_com = c2 + np.array([0.0, 0.0, UR5_LENGTHS[5]])
    pin_payload: dict[int, list[tuple[float, np.ndarray]]] = {k: [(m1, c1)]}
    pin_payload.setdefault(6, []).append((m2, flange_com))

    model = pinocchio_ur5(pin_payload)
    # Pinocchio works in the base frame: gravity rotated by the inverse base orientation
    rot = pin.Quaternion(base[0], base[1], base[2], base[3]).toRotationMatrix()
    model.gravity.linear = rot.T @ gravity
    data = model.createData()
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, size=6)
        expected = pin.computeGeneralizedGravity(model, data, q)
        got = ur5.gravity_torques(q, gravity=gravity, base_orientation=base, payload=payload)
        scale = max(1.0, float(np.max(np.abs(expected))))
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * scale)


def test_ur5_centroid_of_whole_robot_matches_pinocchio_com(pin: Any, ur5: dqg.Model) -> None:
    rng = np.random.default_rng(42)
    model = pinocchio_ur5({})
    data = model.createData()
    from dqgravity.reference.gravity import joint_transforms

    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, size=6)
        # A_1 is in O_1; B_1 A_1 B_1^{-*} is the moving robot's centroid in the base frame
        a1 = ur5.centroids(q)[0]
        b1 = joint_transforms(ur5, q)[0]
        whole = dqg.centroid_transform(b1, a1)
        com = pin.centerOfMass(model, data, q)
        np.testing.assert_allclose(dqg.centroid_location(whole), com, atol=1e-12)
        assert whole[0] == pytest.approx(data.mass[0], rel=1e-14)
