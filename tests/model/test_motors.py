"""Motors: the conversions (M1)-(M5) against numbers worked by hand, their inverses, and
the checks of every value."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dqgravity as dqg


def test_a_hundred_to_one_gear_holds_nine_newton_metres_with_one_ampere() -> None:
    # tau / (N k_t eta) = 9 / (100 * 0.1 * 0.9) = 1 A
    m = dqg.Motor(100, 0.1, 0.9)
    assert m.current(9.0) == pytest.approx(1.0, rel=1e-15)
    assert m.torque(1.0) == pytest.approx(9.0, rel=1e-15)
    assert m.gain == pytest.approx(9.0, rel=1e-15)
    # the other sense and an offset: i = -9 / 9 + 0.25
    flipped = dqg.Motor(100, 0.1, 0.9, direction=-1, offset=0.25)
    assert flipped.current(9.0) == pytest.approx(-0.75, rel=1e-15)
    assert flipped.torque(-0.75) == pytest.approx(9.0, rel=1e-14)
    # a driver in mA: 1 A is 1000 units, 0.75 A below the offset is -750 units
    ma = dqg.Motor(100, 0.1, 0.9, units_per_amp=1000.0)
    assert ma.command(9.0) == pytest.approx(1000.0, rel=1e-15)
    assert ma.torque_from_command(1000.0) == pytest.approx(9.0, rel=1e-15)
    assert dqg.Motor(100, 0.1, 0.9, -1, 0.25, units_per_amp=1000.0).command(9.0) == pytest.approx(
        -750.0, rel=1e-14
    )


def test_scalars_give_scalars_and_arrays_keep_their_shape() -> None:
    m = dqg.Motor(50, 0.05, 0.8, -1, 0.1, units_per_amp=4096 / 10)
    assert np.ndim(m.current(3.0)) == 0 and isinstance(float(m.current(3.0)), float)
    tau = np.random.default_rng(0).normal(size=(4, 3, 5)) * 20
    for forward, back in ((m.current, m.torque), (m.command, m.torque_from_command)):
        out = forward(tau)
        assert out.shape == tau.shape
        np.testing.assert_allclose(back(out), tau, rtol=0, atol=1e-13 * np.abs(tau).max())


def test_current_band_is_back_driven_to_driving() -> None:
    # 9 N m through a 100:1 gear of 90 %: the back-driven end eta tau / (N k_t) = 0.81 A,
    # the driving end tau / (eta N k_t) = 1 A; an offset shifts both
    low, high = dqg.Motor(100, 0.1, 0.9, offset=0.5).current_band([9.0, -9.0])
    np.testing.assert_allclose(low, [0.5 + 0.81, 0.5 - 0.81], rtol=1e-15)
    np.testing.assert_allclose(high, [1.5, -0.5], rtol=1e-15)
    low, high = dqg.Motor(10, 0.2).current_band(3.0)
    assert low == high == pytest.approx(1.5, rel=1e-15)


def test_holding_limit_is_the_smaller_of_torque_and_current_limits() -> None:
    # current_limit N k_t eta = 2 A * 9 N m/A = 18 N m
    assert dqg.Motor(100, 0.1, 0.9, current_limit=2.0).holding_limit == pytest.approx(18.0)
    assert dqg.Motor(100, 0.1, 0.9, current_limit=2.0, torque_limit=12.0).holding_limit == 12.0
    assert dqg.Motor(100, 0.1, 0.9, current_limit=2.0, torque_limit=30.0).holding_limit == (
        pytest.approx(18.0)
    )
    assert dqg.Motor(100, 0.1, 0.9, direction=-1, current_limit=2.0).holding_limit == (
        pytest.approx(18.0)
    )  # the direction does not make a limit negative
    assert dqg.Motor(100, 0.1).holding_limit == math.inf
    limits = dqg.holding_limits(
        [dqg.Motor(100, 0.1, 0.9, current_limit=2.0), None, dqg.Motor(1, 1)]
    )
    assert limits[0] == pytest.approx(18.0) and np.isnan(limits[1]) and limits[2] == math.inf


def test_from_gain_is_the_calibration_model() -> None:
    # signal = tau / gain + offset, the drive model of a calibration
    m = dqg.Motor.from_gain(-12.5, 0.3, current_limit=2.0)
    assert (m.gear_ratio, m.torque_constant, m.efficiency, m.direction) == (1.0, 12.5, 1.0, -1)
    assert m.gain == -12.5
    assert m.current(25.0) == pytest.approx(25.0 / -12.5 + 0.3, rel=1e-15)
    assert m.holding_limit == pytest.approx(25.0)
    with pytest.raises(dqg.InputError, match="gain must be nonzero"):
        dqg.Motor.from_gain(0.0)
    motors = dqg.motors_from_gains([10.0, np.nan, -8.0, 0.0], [0.1, 0.2, np.nan, 0.0])
    assert motors[1] is None and motors[3] is None
    assert motors[0] == dqg.Motor.from_gain(10.0, 0.1)
    assert motors[2] == dqg.Motor.from_gain(-8.0, 0.0)
    with pytest.raises(dqg.InputError, match="offsets have shape"):
        dqg.motors_from_gains([1.0, 2.0], [0.0])


def test_whole_arrays_convert_per_joint_and_none_is_nan() -> None:
    robot = dqg.load("ur5")
    motors = (
        None,
        dqg.Motor(100, 0.1, 0.9, current_limit=4.0, units_per_amp=1000.0),
        dqg.Motor(160, 0.07, 0.85, -1, 0.05),
        dqg.Motor.from_gain(3.5, -0.2, units_per_amp=2.0),
        None,
        dqg.Motor(50, 0.02),
    )
    q = np.random.default_rng(2).uniform(-3, 3, (7, 2, 6))
    tau = robot.gravity_torques(q)
    current = dqg.torques_to_currents(tau, motors)
    command = dqg.torques_to_commands(tau, motors)
    assert current.shape == command.shape == tau.shape
    for j, m in enumerate(motors):
        if m is None:
            assert np.all(np.isnan(current[..., j])) and np.all(np.isnan(command[..., j]))
            continue
        # each joint by (M1) and (M3) written out, not through the Motor methods
        expected = m.direction * tau[..., j] / (m.gear_ratio * m.torque_constant * m.efficiency)
        np.testing.assert_allclose(current[..., j], expected + m.offset, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(
            command[..., j], m.units_per_amp * (expected + m.offset), rtol=1e-14, atol=1e-12
        )
    back = dqg.currents_to_torques(current, motors)
    back_u = dqg.commands_to_torques(command, motors)
    has = np.array([m is not None for m in motors])
    np.testing.assert_allclose(back[..., has], tau[..., has], rtol=0, atol=1e-12)
    np.testing.assert_allclose(back_u[..., has], tau[..., has], rtol=0, atol=1e-12)
    assert np.all(np.isnan(back[..., ~has]))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gear_ratio": 0.0}, r"gear_ratio must be in \[1e-12, 1e\+12\], got 0.0"),
        ({"gear_ratio": -100}, r"gear_ratio must be in .* got -100.0"),
        ({"torque_constant": float("nan")}, "torque_constant must be finite, got nan"),
        ({"torque_constant": "0.1"}, "torque_constant must be a number, got '0.1'"),
        ({"efficiency": 0.0}, r"efficiency must be in \(0, 1\] \(and >= 1e-12\), got 0.0"),
        ({"efficiency": 1.2}, r"efficiency must be in \(0, 1\] .*got 1.2"),
        ({"direction": 0}, "direction must be 1 or -1, got 0"),
        ({"direction": 0.5}, "direction must be 1 or -1, got 0.5"),
        ({"direction": True}, "direction must be 1 or -1, got True"),
        ({"offset": float("inf")}, "offset must be finite, got inf"),
        ({"offset": 10**400}, "offset must be within"),
        ({"current_limit": 0.0}, "current_limit must be in"),
        ({"torque_limit": -5.0}, "torque_limit must be in"),
        ({"torque_limit": float("inf")}, "torque_limit must be finite"),
        ({"units_per_amp": 0.0}, "units_per_amp must be in"),
        ({"gear_ratio": True}, "gear_ratio must be a number, got True"),
    ],
)
def test_every_value_is_checked(kwargs: dict[str, object], message: str) -> None:
    args: dict[str, object] = {"gear_ratio": 100, "torque_constant": 0.1, **kwargs}
    with pytest.raises(dqg.InputError, match=message):
        dqg.Motor(**args)  # type: ignore[arg-type]


def test_values_are_stored_as_floats_and_motors_are_immutable() -> None:
    m = dqg.Motor(100, 1, 1, -1.0, 0, 3, 4)  # type: ignore[arg-type]
    assert m == dqg.Motor(100.0, 1.0, 1.0, -1, 0.0, 3.0, 4.0)
    assert type(m.direction) is int and type(m.gear_ratio) is float
    with pytest.raises(AttributeError):
        m.gear_ratio = 2.0  # type: ignore[misc]


def test_bad_motor_sequences_are_refused() -> None:
    tau = np.zeros((3, 2))
    with pytest.raises(dqg.InputError, match="motors has 1 entries for 2 joints"):
        dqg.torques_to_currents(tau, [None])
    with pytest.raises(dqg.InputError, match=r"motors\[1\] must be a Motor or None"):
        dqg.torques_to_currents(tau, [None, 3.0])  # type: ignore[list-item]
    with pytest.raises(dqg.InputError, match="motors must be a sequence"):
        dqg.torques_to_currents(tau, {"j": dqg.Motor(1, 1)})  # type: ignore[arg-type]
    with pytest.raises(dqg.InputError, match="tau must have shape"):
        dqg.torques_to_currents(1.0, [None])
    with pytest.raises(dqg.InputError, match="tau must be numbers"):
        dqg.Motor(1, 1).current("3")
