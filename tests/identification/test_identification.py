"""Identification of payloads, of all link centroids, and of a tool on a force-torque sensor.

Synthetic data with fixed seeds: efforts from the library's forward model (itself checked
against Pinocchio) plus Gaussian noise; the estimates must come back within the targets and
within a few of their own standard errors, and degenerate poses must be refused with a
message naming what is not determined.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg

from .._trees import planar_arm, random_tree
from ..conftest import UR5_URDF, example_robot, random_unit_quaternion

NOISE = 0.02  # N m


def limits(robot: dqg.Model) -> np.ndarray:
    return np.stack([robot.joint_lower, robot.joint_upper], axis=-1)


def random_poses(robot: dqg.Model, rng: np.random.Generator, k: int) -> np.ndarray:
    lim = limits(robot)
    return rng.uniform(lim[:, 0], lim[:, 1], size=(k, robot.n))


def measured(robot: dqg.Model, q: np.ndarray, rng: np.random.Generator, **kw: object) -> np.ndarray:
    return robot.gravity_torques(q, **kw) + rng.normal(0.0, NOISE, q.shape)  # type: ignore[arg-type]


# -- payloads ----------------------------------------------------------------------------
@pytest.mark.parametrize("mass", [0.2, 0.5, 1.0, 2.0, 5.0])
def test_payload_on_tool0_meets_the_target(ur5_urdf: dqg.Model, mass: float) -> None:
    """40 random poses, 0.02 N m noise: mass within 1 %, centre of mass within 3 mm."""
    rng = np.random.default_rng(5)
    com = np.array([0.03, -0.02, 0.09])
    q = random_poses(ur5_urdf, rng, 40)
    tau = measured(ur5_urdf, q, rng, payload={"tool0": dqg.Centroid(mass, com)})
    est = dqg.identify_payload(ur5_urdf, q, tau, link="tool0")
    assert abs(est.centroid.mass - mass) < 0.01 * mass
    assert np.linalg.norm(np.array(est.centroid.com) - com) < 3e-3
    # the reported uncertainty explains the error, and the residual is the noise
    assert abs(est.centroid.mass - mass) < 4 * est.mass_std
    assert np.all(np.abs(np.array(est.centroid.com) - com) < 4 * est.com_std)
    assert 0.8 * NOISE < est.residual_rms < 1.2 * NOISE
    assert 1.0 <= est.condition_number < 10.0
    assert est.n_samples == 40
    assert est.covariance.shape == (4, 4) and est.com_covariance.shape == (3, 3)
    np.testing.assert_allclose(est.std_errors[0], est.mass_std)


def test_payload_uncertainty_is_calibrated(ur5_urdf: dqg.Model) -> None:
    """Over repeated noise draws the spread of the estimates is the reported std error."""
    rng = np.random.default_rng(8)
    com = np.array([0.0, 0.01, 0.05])
    q = random_poses(ur5_urdf, rng, 30)
    clean = ur5_urdf.gravity_torques(q, payload={"tool0": dqg.Centroid(1.0, com)})
    runs = [
        dqg.identify_payload(ur5_urdf, q, clean + rng.normal(0, NOISE, q.shape), link="tool0")
        for _ in range(150)
    ]
    masses = np.array([r.centroid.mass for r in runs])
    coms = np.array([r.centroid.com for r in runs])
    assert np.std(masses) == pytest.approx(np.mean([r.mass_std for r in runs]), rel=0.2)
    np.testing.assert_allclose(
        np.std(coms, axis=0), np.mean([r.com_std for r in runs], axis=0), rtol=0.2
    )


def test_payload_weights_discount_a_noisy_joint(ur5_urdf: dqg.Model) -> None:
    rng = np.random.default_rng(9)
    com = np.array([0.02, 0.0, 0.07])
    q = random_poses(ur5_urdf, rng, 40)
    sigma = np.full(6, NOISE)
    sigma[1] = 2.0  # a shoulder torque sensor a hundred times worse
    tau = ur5_urdf.gravity_torques(q, payload={"tool0": dqg.Centroid(2.0, com)})
    tau = tau + rng.normal(size=q.shape) * sigma
    # unweighted, the noisy joint's residual is the largest, though no larger a share of
    # its efforts than the other joints' (so no warning blames it); weighted, it counts less
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dqg.PlausibilityWarning)
        plain = dqg.identify_payload(ur5_urdf, q, tau, link="tool0")
    weighted = dqg.identify_payload(ur5_urdf, q, tau, link="tool0", weights=1 / sigma**2)
    assert weighted.warnings == ()
    assert weighted.mass_std < 0.5 * plain.mass_std
    assert abs(weighted.centroid.mass - 2.0) < 4 * weighted.mass_std
    # a zero weight drops the joint: same as identifying with that joint's efforts replaced
    w = np.ones(6)
    w[1] = 0.0
    dropped = dqg.identify_payload(ur5_urdf, q, tau, link="tool0", weights=w)
    tau2 = tau.copy()
    tau2[:, 1] = 123.0
    dropped2 = dqg.identify_payload(ur5_urdf, q, tau2, link="tool0", weights=w)
    assert dropped.centroid.mass == pytest.approx(dropped2.centroid.mass, rel=1e-12)


def test_one_pose_leaves_the_com_along_gravity_undetermined(ur5_urdf: dqg.Model) -> None:
    rng = np.random.default_rng(10)
    q = np.tile(random_poses(ur5_urdf, rng, 1), (12, 1))
    tau = measured(ur5_urdf, q, rng, payload={"tool0": dqg.Centroid(1.0, (0, 0, 0.1))})
    with pytest.raises(dqg.IdentificationError, match="points along gravity") as info:
        dqg.identify_payload(ur5_urdf, q, tau, link="tool0")
    assert info.value.undetermined == ("com",)
    assert "centre of mass on link 'tool0' is not determined along" in str(info.value)


def test_turning_only_about_gravity_leaves_the_com_undetermined(ur5_urdf: dqg.Model) -> None:
    rng = np.random.default_rng(11)
    q = np.tile(random_poses(ur5_urdf, rng, 1), (12, 1))
    q[:, 0] = rng.uniform(-3, 3, 12)  # shoulder_pan_joint turns about the vertical
    tau = measured(ur5_urdf, q, rng, payload={"tool0": dqg.Centroid(1.0, (0, 0, 0.1))})
    with pytest.raises(dqg.IdentificationError, match="along gravity"):
        dqg.identify_payload(ur5_urdf, q, tau, link="tool0")


def test_a_link_that_only_turns_about_gravity_is_refused(ur5_urdf: dqg.Model) -> None:
    rng = np.random.default_rng(12)
    q = random_poses(ur5_urdf, rng, 20)
    tau = measured(ur5_urdf, q, rng, payload={"shoulder_link": dqg.Centroid(1.0, (0.1, 0, 0))})
    with pytest.raises(dqg.IdentificationError, match="shoulder_pan_joint") as info:
        dqg.identify_payload(ur5_urdf, q, tau, link="shoulder_link")
    assert "revolute axis along gravity" in str(info.value)
    assert info.value.undetermined == ("mass", "com")


def test_a_link_fixed_to_the_base_is_refused(ur5_urdf: dqg.Model) -> None:
    rng = np.random.default_rng(13)
    q = random_poses(ur5_urdf, rng, 10)
    with pytest.raises(dqg.IdentificationError, match="'base_link' is fixed to the base"):
        dqg.identify_payload(ur5_urdf, q, measured(ur5_urdf, q, rng), link="base_link")


def test_a_negative_mass_estimate_is_refused(ur5_urdf: dqg.Model) -> None:
    rng = np.random.default_rng(14)
    q = random_poses(ur5_urdf, rng, 20)
    extra = dqg.Centroid(1.0, (0, 0, 0.05))
    lighter = 2 * ur5_urdf.gravity_torques(q) - ur5_urdf.gravity_torques(
        q, payload={"tool0": extra}
    )
    with pytest.raises(dqg.IdentificationError, match="not positive"):
        dqg.identify_payload(ur5_urdf, q, lighter, link="tool0")


def test_payload_input_errors(ur5_urdf: dqg.Model) -> None:
    q = np.zeros((5, 6))
    with pytest.raises(dqg.InputError, match=r"tau has shape \(5, 5\), expected \(5, 6\)"):
        dqg.identify_payload(ur5_urdf, q, np.zeros((5, 5)), link="tool0")
    tau = np.zeros((5, 6))
    tau[3, 2] = np.nan
    with pytest.raises(dqg.InputError, match=r"tau\[3, 2\] \(joint 'elbow_joint'\) is nan"):
        dqg.identify_payload(ur5_urdf, q, tau, link="tool0")
    with pytest.raises(dqg.InputError, match=r"shape \(K, 6\)"):
        dqg.identify_payload(ur5_urdf, np.zeros(6), np.zeros(6), link="tool0")
    with pytest.raises(dqg.InputError, match="unknown link 'gripper'"):
        dqg.identify_payload(ur5_urdf, q, np.zeros((5, 6)), link="gripper")
    with pytest.raises(dqg.InputError, match="weights must be finite and >= 0"):
        dqg.identify_payload(ur5_urdf, q, np.zeros((5, 6)), link="tool0", weights=-1.0)


def test_payload_with_a_tilted_base_and_other_gravity(ur5_urdf: dqg.Model) -> None:
    rng = np.random.default_rng(15)
    kw = {"gravity": (0.0, 0.0, -9.81), "base_orientation": (np.cos(0.4), np.sin(0.4), 0, 0)}
    q = random_poses(ur5_urdf, rng, 40)
    com = np.array([0.01, 0.02, 0.1])
    tau = measured(ur5_urdf, q, rng, payload={"wrist_3_link": dqg.Centroid(3.0, com)}, **kw)
    est = dqg.identify_payload(ur5_urdf, q, tau, link="wrist_3_link", **kw)
    assert abs(est.centroid.mass - 3.0) < 4 * est.mass_std
    assert np.linalg.norm(np.array(est.centroid.com) - com) < 1e-3


# -- the whole robot ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def perturbed(ur5_urdf: dqg.Model) -> dqg.Model:
    rng = np.random.default_rng(21)
    c = ur5_urdf.link_centroid.copy()
    c[:, 0] *= rng.uniform(0.7, 1.3, len(c))  # masses wrong by up to 30 %
    c[:, 1:] = c[:, 1:] * rng.uniform(0.7, 1.3, (len(c), 1)) + rng.normal(0, 0.05, (len(c), 3))
    return replace(ur5_urdf, link_centroid=c)


def test_whole_robot_is_recovered_to_the_noise_level(
    ur5_urdf: dqg.Model, perturbed: dqg.Model
) -> None:
    rng = np.random.default_rng(22)
    q = random_poses(ur5_urdf, rng, 60)
    result = dqg.identify_robot(ur5_urdf, q, measured(perturbed, q, rng))
    held_out = random_poses(ur5_urdf, rng, 200)
    truth = perturbed.gravity_torques(held_out)
    error = np.sqrt(np.mean((result.predict(held_out) - truth) ** 2))
    nominal = np.sqrt(np.mean((ur5_urdf.gravity_torques(held_out) - truth) ** 2))
    assert error < 0.5 * NOISE  # averaging 360 measurements beats one
    assert nominal > 100 * NOISE  # the nominal model really is wrong
    assert 0.8 * NOISE < result.residual_rms < 1.2 * NOISE
    # the true base parameters are within a few standard errors
    beta = result.base_matrix @ perturbed.centroid_parameters()
    assert np.all(np.abs(result.base_parameters - beta) < 4.5 * result.std_errors)
    # a corrected Model predicts the same
    np.testing.assert_allclose(
        result.to_model().gravity_torques(held_out), result.predict(held_out)
    )


def test_base_parameters_reproduce_any_centroids_exactly(ur5_urdf: dqg.Model) -> None:
    """Y theta == Y[:, columns] (base_matrix theta) for any theta and any pose."""
    rng = np.random.default_rng(23)
    q = random_poses(ur5_urdf, rng, 30)
    result = dqg.identify_robot(ur5_urdf, q, ur5_urdf.gravity_torques(q))
    assert len(result.columns) == len(result.base_parameters) == len(result.base_expressions)
    # the UR5 has 10 base parameters (the first axis is vertical)
    assert len(result.columns) == 10
    y = ur5_urdf.gravity_regressor(random_poses(ur5_urdf, rng, 20))
    for _ in range(3):
        theta = rng.normal(size=y.shape[-1])
        np.testing.assert_allclose(
            y @ theta, y[..., result.columns] @ (result.base_matrix @ theta), atol=1e-10
        )
    # noise-free data give the model's own base parameters
    np.testing.assert_allclose(
        result.base_parameters, result.base_matrix @ ur5_urdf.centroid_parameters(), atol=1e-9
    )
    assert result.residual_rms < 1e-10
    names = result.parameter_names
    assert names[:4] == ("world.m", "world.mx", "world.my", "world.mz")


def test_number_of_base_parameters_is_the_rank_of_pinocchios_regressor(
    pin: Any, ur5_urdf: dqg.Model
) -> None:
    model = pin.buildModelFromUrdf(str(example_robot(UR5_URDF)))
    data = model.createData()
    rng = np.random.default_rng(25)
    zeros = np.zeros(model.nv)
    q = random_poses(ur5_urdf, rng, 30)
    stacked = np.vstack(
        [pin.computeJointTorqueRegressor(model, data, qq, zeros, zeros) for qq in q]
    )
    s = np.linalg.svd(stacked, compute_uv=False)
    rank = int(np.sum(s > s[0] * 1e-10))
    result = dqg.identify_robot(ur5_urdf, q, ur5_urdf.gravity_torques(q))
    assert len(result.columns) == rank


@pytest.mark.parametrize("seed", range(4))
def test_base_parameters_on_random_trees(seed: int) -> None:
    """Every joint kind, branching, fixed links: the reduction is exact, noise-free data
    are fitted exactly, and a payload is recovered exactly whenever it is identifiable."""
    rng = np.random.default_rng(300 + seed)
    robot = random_tree(rng, n_links=8).build()
    kw = {"gravity": rng.normal(size=3) * 5, "base_orientation": (0.0, 0.6, 0.0, 0.8)}
    q = rng.uniform(-2, 2, size=(40, robot.n))
    result = dqg.identify_robot(robot, q, robot.gravity_torques(q, **kw), **kw)
    fresh = rng.uniform(-2, 2, size=(10, robot.n))
    np.testing.assert_allclose(result.predict(fresh), robot.gravity_torques(fresh, **kw), atol=1e-8)
    y = robot.gravity_regressor(fresh, **kw)
    theta = rng.normal(size=y.shape[-1])
    np.testing.assert_allclose(
        y @ theta, y[..., result.columns] @ (result.base_matrix @ theta), atol=1e-8
    )
    for link in robot.link_names:
        c = dqg.Centroid(1.3, (0.1, -0.2, 0.3))
        tau = robot.gravity_torques(q, payload={link: c}, **kw)
        try:
            est = dqg.identify_payload(robot, q, tau, link=link, **kw)
        except dqg.IdentificationError as exc:
            assert "not determined" in str(exc)
            # the regressor columns of the link really are rank deficient
            k = robot.link_index(link)
            cols = robot.gravity_regressor(q, **kw)[..., 4 * k : 4 * k + 4].reshape(-1, 4)
            s = np.linalg.svd(cols * [1.0, 3.0, 3.0, 3.0], compute_uv=False)
            assert s[-1] <= 1e-5 * s[0]
        else:
            assert est.centroid.mass == pytest.approx(1.3, rel=1e-8)
            np.testing.assert_allclose(est.centroid.com, c.com, atol=1e-8)


@pytest.mark.parametrize("seed", range(3))
def test_payload_on_a_random_chain_is_recovered_exactly(seed: int) -> None:
    rng = np.random.default_rng(400 + seed)
    b = dqg.Builder("chain")
    b.add_link("l0")
    for k in range(1, 5):
        b.add_link(f"l{k}", mass=float(rng.uniform(0.5, 2)), com=rng.normal(size=3) * 0.1)
        kind = "helical" if k == 2 else "revolute"
        b.add_joint(
            f"j{k}",
            f"l{k - 1}",
            f"l{k}",
            kind,
            xyz=rng.normal(size=3) * 0.3,
            rpy=rng.uniform(-3, 3, 3),
            axis=rng.normal(size=3),
            pitch=0.05,
        )
    robot = b.build()
    q = rng.uniform(-3, 3, size=(20, 4))
    c = dqg.Centroid(0.7, (0.05, 0.1, -0.2))
    tau = robot.gravity_torques(q, payload={"l4": c})
    est = dqg.identify_payload(robot, q, tau, link="l4")
    assert est.centroid.mass == pytest.approx(0.7, rel=1e-9)
    np.testing.assert_allclose(est.centroid.com, c.com, atol=1e-9)
    assert est.residual_rms < 1e-10


def test_whole_robot_refuses_poor_data(ur5_urdf: dqg.Model) -> None:
    rng = np.random.default_rng(24)
    with pytest.raises(dqg.IdentificationError, match="use at least"):
        q = random_poses(ur5_urdf, rng, 1)
        dqg.identify_robot(ur5_urdf, q, ur5_urdf.gravity_torques(q))
    q = np.tile(random_poses(ur5_urdf, rng, 1), (20, 1))
    q[:, 0] = rng.uniform(-3, 3, 20)
    with pytest.raises(dqg.IdentificationError, match="do not determine"):
        dqg.identify_robot(ur5_urdf, q, ur5_urdf.gravity_torques(q))


# -- experiment design -------------------------------------------------------------------
def test_suggested_poses_condition_payload_identification_better(ur5_urdf: dqg.Model) -> None:
    rng = np.random.default_rng(31)
    payload = {"tool0": dqg.Centroid(1.0, (0.0, 0.0, 0.05))}

    def condition(q: np.ndarray) -> float:
        tau = measured(ur5_urdf, q, rng, payload=payload)
        return dqg.identify_payload(ur5_urdf, q, tau, link="tool0").condition_number

    poses = dqg.suggest_poses(ur5_urdf, 20, link="tool0", seed=1)
    assert poses.shape == (20, 6)
    lim = limits(ur5_urdf)
    assert np.all(poses >= lim[:, 0]) and np.all(poses <= lim[:, 1])
    randoms = [condition(random_poses(ur5_urdf, rng, 20)) for _ in range(5)]
    assert condition(poses) < min(randoms)
    np.testing.assert_array_equal(poses, dqg.suggest_poses(ur5_urdf, 20, link="tool0", seed=1))


def test_suggested_poses_condition_whole_robot_identification_better(
    ur5_urdf: dqg.Model, perturbed: dqg.Model
) -> None:
    rng = np.random.default_rng(32)

    def condition(q: np.ndarray) -> float:
        return dqg.identify_robot(ur5_urdf, q, measured(perturbed, q, rng)).condition_number

    poses = dqg.suggest_poses(ur5_urdf, 8, seed=2)
    randoms = [condition(random_poses(ur5_urdf, rng, 8)) for _ in range(5)]
    assert condition(poses) < min(randoms)


def test_suggested_poses_respect_given_limits(ur5_urdf: dqg.Model) -> None:
    lim = np.array([[-0.5, 0.5]] * 6)
    poses = dqg.suggest_poses(ur5_urdf, 6, link="tool0", joint_limits=lim, seed=3)
    assert np.all(np.abs(poses) <= 0.5)
    with pytest.raises(dqg.InputError, match=r"joint_limits must have 6 rows .* shape \(6, 2\)"):
        dqg.suggest_poses(ur5_urdf, 6, joint_limits=np.zeros((6, 3)))
    with pytest.raises(dqg.InputError, match=r"joint .elbow_joint.*lower <= upper"):
        bad = lim.copy()
        bad[2] = (1.0, -1.0)
        dqg.suggest_poses(ur5_urdf, 6, joint_limits=bad)
    with pytest.raises(dqg.InputError, match="positive integer"):
        dqg.suggest_poses(ur5_urdf, 0)
    for link in ("base_link", "shoulder_link"):
        with pytest.raises(dqg.IdentificationError, match=f"payload on link '{link}' in any"):
            dqg.suggest_poses(ur5_urdf, 6, link=link)


def test_infinite_limits_are_taken_as_pi() -> None:
    poses = dqg.suggest_poses(planar_arm(1.0, 0.3, 1.0, 0.2, 0.5), 10, link="fore", seed=4)
    assert np.all(np.abs(poses) <= np.pi)


# -- force-torque sensors ----------------------------------------------------------------
def test_tool_wrench_is_the_derivative_of_the_potential_energy() -> None:
    """Force = -dV/dx and torque = -dV/dtheta for small motions of the tool in the sensor
    frame, with V = -m g . (world position of the centre of mass)."""
    rng = np.random.default_rng(41)
    gravity = rng.normal(size=3) * 5
    mass, com = 1.7, rng.normal(size=3) * 0.1
    r = random_unit_quaternion(rng)
    rot = dqg.qto_matrix(r)
    wrench = dqg.tool_wrench(dqg.Centroid(mass, com), r, gravity)

    def energy(shift: np.ndarray, turn: np.ndarray) -> float:
        angle = np.linalg.norm(turn)
        small = dqg.qto_matrix(dqg.qfrom_axis_angle(turn / angle, angle)) if angle else np.eye(3)
        return float(-mass * gravity @ (rot @ (small @ com + shift)))

    h = 1e-6
    for k in range(3):
        e = np.eye(3)[k] * h
        force = -(energy(e, np.zeros(3)) - energy(-e, np.zeros(3))) / (2 * h)
        torque = -(energy(np.zeros(3), e) - energy(np.zeros(3), -e)) / (2 * h)
        assert wrench[k] == pytest.approx(force, abs=1e-6)
        assert wrench[3 + k] == pytest.approx(torque, abs=1e-6)


def test_tool_wrench_shapes_and_errors() -> None:
    rng = np.random.default_rng(42)
    r = random_unit_quaternion(rng, (3, 4))
    c = dqg.Centroid(2.0, (0.1, 0.0, 0.2))
    w = dqg.tool_wrench(c, r)
    assert w.shape == (3, 4, 6)
    np.testing.assert_allclose(dqg.tool_wrench(c.as_compact(), r[1, 2]), w[1, 2])
    np.testing.assert_allclose(np.linalg.norm(w[..., :3], axis=-1), 2.0 * 9.81)
    with pytest.raises(dqg.InputError, match="not a unit quaternion"):
        dqg.tool_wrench(c, (1.0, 0.1, 0, 0))
    with pytest.raises(dqg.InputError, match=r"shape \(\.\.\., 4\)"):
        dqg.tool_wrench(c, (1.0, 0, 0))


def test_tool_and_sensor_bias_are_identified() -> None:
    rng = np.random.default_rng(43)
    mass, com = 0.8, np.array([0.01, -0.02, 0.06])
    bias = np.concatenate([rng.normal(size=3) * 2, rng.normal(size=3) * 0.1])
    r = random_unit_quaternion(rng, (25,))
    noise = np.concatenate([np.full(3, 0.05), np.full(3, 0.002)])  # N, N m
    wrenches = dqg.tool_wrench(dqg.Centroid(mass, com), r) + bias
    wrenches = wrenches + rng.normal(size=wrenches.shape) * noise
    est = dqg.identify_tool(wrenches, r)
    assert abs(est.centroid.mass - mass) < 0.01 * mass
    assert np.linalg.norm(np.array(est.centroid.com) - com) < 2e-3
    truth = np.concatenate([[mass], mass * com, bias])
    estimate = np.concatenate([est.centroid.as_compact(), est.force_bias, est.torque_bias])
    assert np.all(np.abs(estimate - truth) < 4.5 * est.std_errors)
    assert est.force_residual_rms == pytest.approx(0.05, rel=0.25)
    assert est.torque_residual_rms == pytest.approx(0.002, rel=0.25)
    assert est.covariance.shape == (10, 10) and est.n_samples == 25
    assert np.all(np.abs(np.array(est.centroid.com) - com) < 4.5 * est.com_std)


def test_tool_identification_refuses_too_few_orientations() -> None:
    rng = np.random.default_rng(44)
    c = dqg.Centroid(0.8, (0.0, 0.0, 0.05))
    one = np.tile(random_unit_quaternion(rng, (1,)), (5, 1))
    turn = dqg.qfrom_axis_angle((0, 0, 1.0), rng.uniform(-3, 3, 5))  # about the vertical
    r = dqg.qmul(turn, one)
    with pytest.raises(dqg.IdentificationError, match="mass and the sensor's force bias"):
        dqg.identify_tool(dqg.tool_wrench(c, r) + rng.normal(size=(5, 6)) * 1e-3, r)
    two = np.repeat(random_unit_quaternion(rng, (2,)), 3, axis=0)
    with pytest.raises(dqg.IdentificationError, match="fewer than three different") as info:
        dqg.identify_tool(dqg.tool_wrench(c, two) + rng.normal(size=(6, 6)) * 1e-3, two)
    assert info.value.undetermined == ("com", "torque bias")
    with pytest.raises(dqg.InputError, match=r"shape \(K, 6\)"):
        dqg.identify_tool(np.zeros((4, 5)), random_unit_quaternion(rng, (4,)))
    with pytest.raises(dqg.InputError, match=r"expected \(4, 4\)"):
        dqg.identify_tool(np.zeros((4, 6)), random_unit_quaternion(rng, (3,)))
