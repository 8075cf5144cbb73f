"""Every URDF of example-robot-data against Pinocchio's computeGeneralizedGravity.

A file is skipped only when Pinocchio itself cannot load it, or when it has a joint with
more than one degree of freedom other than the ones handled (continuous joints become
``(cos q, sin q)``, a root floating joint becomes Pinocchio's free-flyer). The skip
reasons appear in pytest's short summary (``-ra``).
"""

from __future__ import annotations

import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg

from .._urdf_helpers import pinocchio_gravity
from ..conftest import ROBOTS, URDFS, assert_close, random_q, random_unit_quaternion

FILES = URDFS


def test_example_robot_data_is_installed() -> None:
    assert ROBOTS is not None, "example-robot-data is not installed (extra 'test')"
    assert len(FILES) >= 60, FILES


def _pinocchio_model(path: Path) -> Any:
    import pinocchio as pin

    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        # nothing to compare with; the file must then be refused by dqgravity too
        with pytest.raises(dqg.ParseError) as ours:
            dqg.load(path)
        theirs = str(exc).replace(str(path), path.name)
        mine = str(ours.value).replace(str(path), path.name)
        pytest.skip(f"Pinocchio cannot load it ({theirs}); dqgravity refuses it too: {mine}")
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nv != 1 and jm.shortname() != "JointModelFreeFlyer":
            pytest.skip(f"joint {model.names[j]!r} is {jm.shortname()} with nv={jm.nv}")
    return model


def _load_both(relpath: str) -> tuple[Any, dqg.Model]:
    """Pinocchio's model of the file (or a skip, see ``_pinocchio_model``), and ours."""
    assert ROBOTS is not None
    path = ROBOTS / relpath
    return _pinocchio_model(path), dqg.load(path)


@pytest.mark.usefixtures("pin")
@pytest.mark.parametrize("relpath", FILES)
def test_gravity_agrees_with_pinocchio(relpath: str) -> None:
    pm, robot = _load_both(relpath)
    rng = np.random.default_rng(zlib.crc32(relpath.encode()))

    assert sorted(robot.joint_names) == sorted(
        pm.names[j] for j in range(1, pm.njoints) if pm.joints[j].nv == 1
    )
    # the whole robot's mass, links fixed to the base included (Pinocchio keeps those in
    # the universe's inertia)
    pin_mass = sum(pm.inertias[j].mass for j in range(pm.njoints))
    assert robot.total_mass == pytest.approx(pin_mass, rel=1e-12, abs=1e-12)

    # links behind a fixed joint on a moving body: carried by the body of their parent link
    behind_fixed = [
        k
        for k in range(1, len(robot.link_names))
        if robot.link_joint[k] >= 0
        and robot.link_joint[k] == robot.link_joint[robot.link_parent[k]]
    ]
    for trial in range(3):
        q = random_q(rng, robot, (2,), bound=2.5, slide_bound=None)
        gravity = rng.normal(size=3) * 9.81 / np.sqrt(3)
        base = random_unit_quaternion(rng) if trial else np.array([1.0, 0, 0, 0])
        if trial == 0 and behind_fixed:
            link = robot.link_names[behind_fixed[int(rng.integers(0, len(behind_fixed)))]]
        else:
            link = robot.link_names[int(rng.integers(0, len(robot.link_names)))]
        payload = {link: dqg.Centroid(rng.uniform(0.1, 5.0), rng.uniform(-0.3, 0.3, 3))}
        ours = robot.gravity_torques(q, gravity=gravity, base_orientation=base, payload=payload)
        theirs = pinocchio_gravity(
            pm, robot, q, gravity=gravity, base_orientation=base, payload=payload
        )
        assert_close(ours, theirs, rtol=1e-9)


@pytest.mark.usefixtures("pin")
@pytest.mark.parametrize("relpath", FILES)
def test_limits_agree_with_pinocchio(relpath: str) -> None:
    pm, robot = _load_both(relpath)
    for j in range(1, pm.njoints):
        jm = pm.joints[j]
        if jm.nq != 1:
            continue  # continuous (cos, sin) and free-flyer joints carry no angle limits
        i = robot.joint_index(pm.names[j])
        assert robot.joint_lower[i] == pm.lowerPositionLimit[jm.idx_q]
        assert robot.joint_upper[i] == pm.upperPositionLimit[jm.idx_q]
