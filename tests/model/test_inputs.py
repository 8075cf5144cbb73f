"""Inputs that a cast would silently change are refused with the library's own error."""

from __future__ import annotations

import numpy as np
import pytest

import dqgravity as dqg

Q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]

BAD_ARRAYS = {
    "complex": (np.array(Q, dtype=complex) + 1e-3j, "is complex"),
    "masked": (np.ma.masked_array(Q, mask=[1, 0, 0, 0, 0, 0]), "is a masked array"),
    "string": ("0.1", "not the text"),
    "strings": ([str(x) for x in Q], "not text"),
    "unicode array": (np.array([str(x) for x in Q]), "not text"),
    "bytes": (b"0.1", "not the text"),
}


@pytest.mark.parametrize("case", sorted(BAD_ARRAYS))
def test_q_that_a_cast_would_change_is_refused(ur5: dqg.Model, case: str) -> None:
    value, message = BAD_ARRAYS[case]
    with pytest.raises(dqg.InputError, match=message):
        ur5.gravity_torques(value)
    with pytest.raises(dqg.InputError, match=message):
        ur5.compile()(value)
    with pytest.raises(dqg.InputError, match=message):
        ur5.compile()(value, np.empty(6))


@pytest.mark.parametrize("case", ["complex", "masked", "string"])
def test_gravity_and_base_orientation_are_checked_alike(ur5: dqg.Model, case: str) -> None:
    if case == "complex":
        gravity, base = np.array([0, 0, -9.81 + 1j]), np.array([1, 0, 0, 0 + 1j])
    elif case == "masked":
        gravity, base = np.ma.masked_array([0, 0, -9.81]), np.ma.masked_array([1.0, 0, 0, 0])
    else:
        gravity, base = "0 0 -9.81", "1 0 0 0"
    with pytest.raises(dqg.InputError, match="gravity"):
        ur5.gravity_torques(Q, gravity=gravity)
    with pytest.raises(dqg.InputError, match="base_orientation"):
        ur5.gravity_torques(Q, base_orientation=base)


def test_tau_that_a_cast_would_change_is_refused(ur5: dqg.Model) -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (10, 6))
    tau = ur5.gravity_torques(q, payload={"flange": dqg.Centroid(1.0, (0, 0, 0.05))})
    with pytest.raises(dqg.InputError, match="tau is complex"):
        dqg.identify_payload(ur5, q, tau.astype(complex), link="flange")
    with pytest.raises(dqg.InputError, match="tau must be numbers, not text"):
        dqg.identify_payload(ur5, q, tau.astype(str), link="flange")


def test_real_arrays_of_any_numeric_dtype_still_work(ur5: dqg.Model) -> None:
    expected = ur5.gravity_torques(np.array(Q))
    np.testing.assert_array_equal(ur5.gravity_torques(Q), expected)
    np.testing.assert_array_equal(
        ur5.gravity_torques(np.array(Q, dtype=np.float32)),
        ur5.gravity_torques(np.array(Q, dtype=np.float32).astype(float)),
    )
    np.testing.assert_array_equal(
        ur5.gravity_torques(np.zeros(6, dtype=np.int32)), ur5.gravity_torques(np.zeros(6))
    )
