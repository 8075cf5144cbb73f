"""Huge finite values are refused where they enter, naming the input: otherwise their
products overflow and finite inputs give NaN efforts (or generated C that does not
compile)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg

from .._urdf_helpers import urdf, urdf_joint, urdf_link, write


def _arm(tmp_path: Path, joint: str) -> Path:
    return write(tmp_path, urdf(urdf_link("base") + urdf_link("arm", 1.0) + joint))


def test_a_huge_origin_in_a_urdf_is_refused(tmp_path: Path) -> None:
    path = _arm(tmp_path, urdf_joint("j", "base", "arm", extra='<origin xyz="0 0 1e308"/>'))
    with pytest.raises(dqg.ParseError, match=r"origin xyz of joint 'j' .* is beyond 1e\+06 m"):
        dqg.load(path)


def test_a_huge_centre_of_mass_in_a_urdf_is_refused(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        urdf(
            urdf_link("base")
            + urdf_link("arm", 1.0, xyz="1e200 0 0")
            + urdf_joint("j", "base", "arm")
        ),
    )
    with pytest.raises(dqg.ParseError, match="centre of mass of link 'arm'"):
        dqg.load(path)


def test_a_huge_axis_is_normalised_without_overflow(tmp_path: Path) -> None:
    path = _arm(tmp_path, urdf_joint("j", "base", "arm", extra='<axis xyz="1e155 0 0"/>'))
    robot = dqg.load(path)
    np.testing.assert_array_equal(robot.joint_axis, [[1.0, 0.0, 0.0]])
    assert np.all(np.isfinite(robot.gravity_torques([0.3])))


@pytest.mark.parametrize(
    ("mass", "com", "message"),
    [
        (1e308, (0, 0, 0), r"centroid mass 1e\+308 kg is beyond"),
        (1.0, (0, 0, 1e300), r"beyond 1e\+06 m"),
    ],
)
def test_huge_payloads_are_refused(mass: float, com: tuple[float, ...], message: str) -> None:
    with pytest.raises(dqg.InputError, match=message):
        dqg.Centroid(mass, com)


def test_huge_gravity_is_refused(ur5: dqg.Model) -> None:
    with pytest.raises(dqg.InputError, match=r"gravity .* is beyond"):
        ur5.gravity_torques(np.zeros(6), gravity=(0, 0, -1e300))


def test_a_huge_mass_in_the_builder_is_refused() -> None:
    b = dqg.Builder("heavy")
    with pytest.raises(dqg.ModelError, match=r"mass of link 'a' is 1e\+300 kg"):
        b.add_link("a", mass=1e300)


def test_a_huge_dh_offset_is_refused() -> None:
    row = {"d": 1e300, "theta": 0.0, "a": 0.0, "alpha": 0.0, "mass": 1.0, "com": (0, 0, 0)}
    with pytest.raises(dqg.ModelError, match=r"translates by 1e\+300 m, beyond 1e\+06 m"):
        dqg.from_dh([row])
