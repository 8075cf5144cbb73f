"""The analytic gravity Jacobian against central differences and against Pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

import dqgravity as dqg

from .._trees import movable_tree
from ..conftest import central_differences, pinocchio_model, random_pose


def assert_jacobian_matches_pinocchio(
    robot: dqg.Model, model: object, qs: np.ndarray, **kw: object
) -> None:
    """``robot.gravity_jacobian(q, **kw)`` against Pinocchio's
    ``computeGeneralizedGravityDerivatives`` of ``model``, at each pose of ``qs``."""
    import pinocchio as pin

    data = model.createData()  # type: ignore[attr-defined]
    for q in qs:
        expected = pin.computeGeneralizedGravityDerivatives(model, data, q)
        got = robot.gravity_jacobian(q, **kw)
        np.testing.assert_allclose(
            got, expected, rtol=0, atol=1e-8 * max(1.0, np.abs(expected).max())
        )


@pytest.mark.usefixtures("pin")
@pytest.mark.parametrize("seed", range(6))
def test_ur5_jacobian_matches_pinocchio(ur5: dqg.Model, seed: int) -> None:
    rng = np.random.default_rng(seed)
    gravity = rng.normal(size=3) * 5
    model = pinocchio_model(ur5, gravity=gravity)
    assert_jacobian_matches_pinocchio(
        ur5, model, rng.uniform(-np.pi, np.pi, (4, 6)), gravity=gravity
    )


@pytest.mark.usefixtures("pin")
@pytest.mark.parametrize("seed", range(10))
def test_random_tree_jacobian_matches_pinocchio(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    _, robot = movable_tree(rng, int(rng.integers(3, 11)))
    gravity = rng.normal(size=3) * 5
    model = pinocchio_model(robot, gravity=gravity)
    assert_jacobian_matches_pinocchio(
        robot, model, rng.uniform(-2, 2, (3, robot.n)), gravity=gravity
    )


@pytest.mark.parametrize("seed", range(10))
def test_jacobian_matches_central_differences(seed: int) -> None:
    """Every joint kind, any base orientation, payloads on random links."""
    rng = np.random.default_rng(200 + seed)
    _, robot = movable_tree(rng, int(rng.integers(3, 12)))
    kw = random_pose(rng, robot)
    q = rng.uniform(-2, 2, robot.n)
    got = robot.gravity_jacobian(q, **kw)
    expected = central_differences(robot.gravity_torques, q, **kw)  # [i, j] = d tau_i / d q_j
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6 * max(1.0, np.abs(expected).max()))


@pytest.mark.usefixtures("pin")
def test_jacobian_with_payload_matches_pinocchio(ur5: dqg.Model) -> None:
    rng = np.random.default_rng(7)
    load = dqg.Centroid(2.5, (0.01, -0.02, 0.05))  # in the flange frame, 0.0823 m along z of O_6
    model = pinocchio_model(ur5, {5: [dqg.Centroid(2.5, (0.01, -0.02, 0.05 + 0.0823))]})
    qs = rng.uniform(-np.pi, np.pi, (4, 6))
    assert_jacobian_matches_pinocchio(ur5, model, qs, payload={"flange": load})


@pytest.mark.parametrize("shape", [(), (3,), (2, 4)])
def test_batch_shapes_agree_with_single_poses(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(3)
    _, robot = movable_tree(rng, 7)
    q = rng.uniform(-2, 2, (*shape, robot.n))
    got = robot.gravity_jacobian(q)
    assert got.shape == (*shape, robot.n, robot.n)
    flat = q.reshape(-1, robot.n)
    one_by_one = np.stack([robot.gravity_jacobian(x) for x in flat]).reshape(got.shape)
    np.testing.assert_allclose(got, one_by_one, rtol=0, atol=1e-12)


def test_jacobian_rejects_bad_q(ur5: dqg.Model) -> None:
    with pytest.raises(dqg.InputError, match=r"q has shape \(5,\), expected \(\.\.\., 6\)"):
        ur5.gravity_jacobian(np.zeros(5))
    with pytest.raises(dqg.InputError, match="nan"):
        ur5.gravity_jacobian([0, 0, np.nan, 0, 0, 0])
