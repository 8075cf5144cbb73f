"""The paper's worked example: Table IV from equation (37) and Table III, q_i = 0.1 i.

Values are written as printed; each is checked to every printed digit, that is to half a
unit in its last place.
"""

from __future__ import annotations

from decimal import Decimal

import numpy as np
import pytest

import dqgravity as dqg

Q = 0.1 * np.arange(1, 7)

TABLE_IV_CENTROIDS = [
    ("17.05", "0.642", "1.336", "6.973"),
    ("13.35", "0.473", "5.565", "1.328"),
    ("4.96", "1.740", "-0.043", "-0.377"),
    ("2.626", "0.151", "-0.017", "0.315"),
    ("1.407", "0", "0.035", "0.131"),
    ("0.188", "0", "0", "0.015"),
]
TABLE_IV_GRAVITY = [
    ("0", "0", "-9.81"),
    ("-1.95", "-9.61", "0"),
    ("-9.76", "0.98", "0"),
    ("-9.37", "2.90", "0"),
    ("2.54", "-1.39", "-9.37"),
    ("-7.39", "-6.30", "-1.39"),
]
TABLE_IV_TORQUES = ["0", "-6.29883", "-1.28212", "-0.27943", "0.089465", "0"]


def assert_printed(value: float, printed: str, what: str) -> None:
    """``value`` rounds to ``printed``: within half a unit of its last printed digit.

    A printed integer 0 means "zero to the table's precision": we allow 5e-4 there.
    """
    exponent = Decimal(printed).as_tuple().exponent
    assert isinstance(exponent, int)
    half_ulp = 0.5 * 10.0**exponent if exponent < 0 else 5e-4
    assert abs(value - float(printed)) <= half_ulp + 1e-12, f"{what}: {value!r} vs {printed}"


def test_table_iv_torques(ur5: dqg.Model) -> None:
    tau = ur5.gravity_torques(Q)
    for i, printed in enumerate(TABLE_IV_TORQUES):
        assert_printed(tau[i], printed, f"tau_{i + 1}")


def test_table_iv_accumulated_centroids(ur5: dqg.Model) -> None:
    a = ur5.centroids(Q)
    for i, row in enumerate(TABLE_IV_CENTROIDS):
        for k, printed in enumerate(row):
            assert_printed(a[i, k], printed, f"A_{i + 1}[{k}]")


def test_table_iv_local_gravity(ur5: dqg.Model) -> None:
    g = ur5.local_gravity(Q)
    for i, row in enumerate(TABLE_IV_GRAVITY):
        for k, printed in enumerate(row):
            assert_printed(g[i, k], printed, f"g_{i + 1}[{k}]")


def test_torques_agree_with_the_pinocchio_values_in_the_notes(ur5: dqg.Model) -> None:
    # Pinocchio's computeGeneralizedGravity on the same N_i, masses and centroids.
    expected = [0.0, -6.29883172, -1.28212049, -0.27943107, 0.08946496, 0.0]
    np.testing.assert_allclose(ur5.gravity_torques(Q), expected, atol=5e-9)


def test_first_accumulated_centroid_is_the_whole_moving_robot(ur5: dqg.Model) -> None:
    from dqgravity.model.builtin import UR5_LINKS

    masses = [m for m, _ in UR5_LINKS]
    assert ur5.centroids(Q)[0, 0] == pytest.approx(sum(masses), rel=1e-15)


def test_neutral_transforms_are_unit(ur5: dqg.Model) -> None:
    # r r^* = 1 and r p^* + p r^* = 0 for every N_i of eq. (37)
    n = ur5.joint_neutral
    prod = dqg.dqmul(n, dqg.dqconj(n))
    np.testing.assert_allclose(prod, np.tile(dqg.DQ_IDENTITY, (6, 1)), atol=1e-15)
