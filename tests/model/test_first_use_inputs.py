"""Inputs a new user gets wrong first: a payload that is not a mapping of centroids, and a
mass or centre of mass given as text or as a truth value."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import dqgravity as dqg


@pytest.mark.parametrize("mass", ["1", "2.5", b"1", True, False, np.True_, np.array(True)])
def test_a_centroid_mass_of_text_or_truth_value_is_refused(mass: Any) -> None:
    with pytest.raises(dqg.InputError, match="centroid mass must be a number") as err:
        dqg.Centroid(mass, (0, 0, 0.1))
    assert repr(mass)[:10] in str(err.value) and type(mass).__name__ in str(err.value)


@pytest.mark.parametrize("value", ["0.1", True])
def test_a_centroid_com_of_text_or_truth_value_is_refused(value: Any) -> None:
    with pytest.raises(dqg.InputError, match=r"centroid com\[1\] must be a number"):
        dqg.Centroid(1.0, (0.0, value, 0.0))


@pytest.mark.parametrize(
    "mass", [2, 2.0, np.float64(2), np.float32(2), np.int64(2), np.int8(2), np.array(2.0)]
)
def test_numbers_of_every_kind_stay_accepted(mass: Any) -> None:
    c = dqg.Centroid(mass, (np.int32(0), np.float32(0.5), 0))
    assert c.mass == 2.0 and type(c.mass) is float and c.com == (0.0, 0.5, 0.0)


def test_array_fields_of_another_library_stay_accepted() -> None:
    torch = pytest.importorskip("torch")
    c = dqg.Centroid(torch.tensor(2.0, dtype=torch.float64), (0, 0, 0.1))
    assert c.is_array and float(c.as_compact()[3]) == pytest.approx(0.2)


def _calls(robot: dqg.Model) -> list[Any]:
    """Every route a payload takes: lists, NumPy arrays, batches, JAX-free array path."""
    return [
        lambda p: robot.gravity_torques([0.0] * 6, payload=p),
        lambda p: robot.gravity_torques(np.zeros((3, 6)), payload=p),
        lambda p: robot.centroids(np.zeros(6), payload=p),
        lambda p: robot.compile(payload=p),
        lambda p: dqg.calibrate(
            robot, np.zeros((4, 6)), np.zeros((4, 6)), known_payload=p, payload_mounted=np.ones(4)
        ),
    ]


def test_a_centroid_given_as_a_tuple_names_what_was_given(ur5: dqg.Model) -> None:
    for call in _calls(ur5):
        with pytest.raises(dqg.InputError) as err:
            call({"flange": (1, (0, 0, 0.05))})
        message = str(err.value)
        assert "got 1" not in message
        assert "tuple (1, (0, 0, 0.05))" in message, message
        assert "'flange'" in message and "Centroid(" in message, message


def test_a_payload_that_is_not_a_mapping_says_the_form_expected(ur5: dqg.Model) -> None:
    given = ("flange", dqg.Centroid(1.0, (0, 0, 0.05)))
    for call in _calls(ur5)[:3]:
        with pytest.raises(dqg.InputError) as err:
            call(given)
        message = str(err.value)
        assert "mapping {link_name: Centroid}" in message and "tuple ('flange'" in message


def test_the_array_api_path_says_the_same(ur5: dqg.Model) -> None:
    torch = pytest.importorskip("torch")
    q = torch.zeros(6, dtype=torch.float64, requires_grad=True)
    with pytest.raises(dqg.InputError, match=r"tuple \(1, \(0, 0, 0\.05\)\)"):
        ur5.gravity_torques(q, payload={"flange": (1, (0, 0, 0.05))})
