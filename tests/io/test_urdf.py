"""URDF loading: semantics as the URDF specification and Pinocchio read them.

Pinocchio (``pin.buildModelFromUrdf``) is the oracle on random trees with every joint
type; the defaults come from the URDF specification; memory is measured in a subprocess.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg

from .._urdf_helpers import (
    opened_files,
    pinocchio_gravity,
    random_tree_urdf,
    urdf,
    urdf_joint,
    urdf_link,
    write,
    write_chain_urdf,
)
from ..conftest import assert_close, random_q, random_unit_quaternion

LIMIT = '<limit lower="-3" upper="3" effort="1" velocity="1"/>'


def _compare(path: Path, rng: np.random.Generator, robot: dqg.Model | None = None) -> None:
    """``robot`` (loaded from ``path`` if None) against Pinocchio's model of the same file."""
    import pinocchio as pin

    robot = dqg.load(path) if robot is None else robot
    pm = pin.buildModelFromUrdf(str(path))
    for _ in range(3):
        q = random_q(rng, robot, (3,), bound=2.5, slide_bound=None)
        gravity = rng.normal(size=3) * 6.0
        base = random_unit_quaternion(rng)
        link = robot.link_names[int(rng.integers(0, len(robot.link_names)))]
        payload = {link: dqg.Centroid(rng.uniform(0.1, 4.0), rng.uniform(-0.5, 0.5, 3))}
        kwargs = {"gravity": gravity, "base_orientation": base, "payload": payload}
        theirs = pinocchio_gravity(pm, robot, q, **kwargs)
        assert_close(robot.gravity_torques(q, **kwargs), theirs, rtol=1e-9)


# -- against Pinocchio --------------------------------------------------------------------
@pytest.mark.usefixtures("pin")
@pytest.mark.parametrize("floating", [False, True], ids=["fixed_base", "floating_base"])
@pytest.mark.parametrize("seed", range(8))
def test_random_trees_agree_with_pinocchio(tmp_path: Path, seed: int, floating: bool) -> None:
    rng = np.random.default_rng(seed)
    path = write(tmp_path, random_tree_urdf(rng, 14, floating=floating))
    robot = dqg.load(path)
    kinds = set(robot.joint_kinds)
    assert kinds <= {"revolute", "continuous", "prismatic"}
    _compare(path, rng, robot)


@pytest.mark.parametrize("seed", range(4))
def test_random_tree_structure_matches_pinocchio(pin: Any, tmp_path: Path, seed: int) -> None:
    """Placements N_i, body centroids C_i and limits, joint by joint, in Pinocchio's terms."""
    rng = np.random.default_rng(100 + seed)
    path = write(tmp_path, random_tree_urdf(rng, 14))
    robot = dqg.load(path)
    pm = pin.buildModelFromUrdf(str(path))
    assert pm.njoints - 1 == robot.n
    for j in range(1, pm.njoints):
        i = robot.joint_index(pm.names[j])
        parent = pm.parents[j]
        assert robot.joint_parent[i] == (-1 if parent == 0 else robot.joint_index(pm.names[parent]))
        placement = pm.jointPlacements[j]
        neutral = robot.joint_neutral[i]
        np.testing.assert_allclose(dqg.qto_matrix(neutral[:4]), placement.rotation, atol=1e-12)
        np.testing.assert_allclose(dqg.dqtranslation(neutral), placement.translation, atol=1e-12)
        inertia = pm.inertias[j]
        body = robot.body_centroid[i]
        np.testing.assert_allclose(body[0], inertia.mass, rtol=1e-12)
        np.testing.assert_allclose(body[1:], inertia.mass * inertia.lever, atol=1e-12)
    np.testing.assert_allclose(robot.base_centroid[0], pm.inertias[0].mass, rtol=1e-12)


@pytest.mark.usefixtures("pin")
def test_chain_writer_agrees_with_pinocchio(tmp_path: Path) -> None:
    path = tmp_path / "chain.urdf"
    write_chain_urdf(path, 40)
    robot = dqg.load(path)
    assert robot.n == 40 and robot.link_names[0] == "link0"
    _compare(path, np.random.default_rng(7), robot)


@pytest.mark.usefixtures("pin")
def test_first_origin_wins_as_in_pinocchio(tmp_path: Path) -> None:
    """urdfdom reads the first <origin> of a joint; so does the loader."""
    body = "\n".join(
        [
            urdf_link("a", 1.0),
            urdf_link("b", 2.0, xyz="0.3 0.1 0"),
            urdf_joint(
                "j",
                "a",
                "b",
                extra='<origin xyz="0.5 0 0" rpy="0.3 0.2 0.1"/><axis xyz="0 1 0"/>'
                '<origin xyz="9 9 9"/>' + LIMIT,
            ),
        ]
    )
    _compare(write(tmp_path, urdf(body)), np.random.default_rng(3))


# -- the specification's defaults and rules -----------------------------------------------
def test_defaults(tmp_path: Path) -> None:
    body = "\n".join(
        [
            urdf_link("base"),
            urdf_link("a", 1.0),
            urdf_link("b", 1.0),
            urdf_link("c", 1.0),
            urdf_link("d", 1.0),
            urdf_joint("no_origin_no_axis_no_limit", "base", "a"),
            urdf_joint("limit_without_bounds", "a", "b", extra='<limit effort="1" velocity="1"/>'),
            urdf_joint("continuous", "b", "c", "continuous", extra='<limit lower="-1" upper="1"/>'),
            urdf_joint(
                "prismatic", "c", "d", "prismatic", extra='<limit lower="-0.2" upper="0.3"/>'
            ),
        ]
    )
    robot = dqg.load(write(tmp_path, urdf(body)))
    assert robot.joint_names == (
        "no_origin_no_axis_no_limit",
        "limit_without_bounds",
        "continuous",
        "prismatic",
    )
    np.testing.assert_array_equal(robot.joint_axis, np.tile([1.0, 0.0, 0.0], (4, 1)))
    np.testing.assert_array_equal(robot.joint_neutral[0], dqg.DQ_IDENTITY)
    assert robot.joint_lower.tolist() == [-math.inf, 0.0, -math.inf, -0.2]
    assert robot.joint_upper.tolist() == [math.inf, 0.0, math.inf, 0.3]
    assert robot.joint_kinds == ("revolute", "revolute", "continuous", "prismatic")
    assert robot.link_centroid[0].tolist() == [0.0, 0.0, 0.0, 0.0]  # no <inertial>: massless


def test_axis_is_normalised(tmp_path: Path) -> None:
    body = "\n".join(
        [
            urdf_link("a"),
            urdf_link("b", 1.0),
            urdf_joint("j", "a", "b", extra='<axis xyz="0 3 4"/>'),
        ]
    )
    robot = dqg.load(write(tmp_path, urdf(body)))
    np.testing.assert_allclose(robot.joint_axis[0], [0.0, 0.6, 0.8], rtol=0, atol=1e-15)


def test_inertial_origin_places_the_centroid_and_its_rpy_does_not(tmp_path: Path) -> None:
    body = "\n".join([urdf_link("a", 2.0, xyz="0.1 -0.2 0.3", rpy="1 2 3")])
    robot = dqg.load(write(tmp_path, urdf(body)))
    np.testing.assert_allclose(robot.link_centroid[0], [2.0, 0.2, -0.4, 0.6], rtol=1e-15)


@pytest.mark.usefixtures("pin")
def test_fixed_joints_fold_and_their_links_stay_addressable(tmp_path: Path) -> None:
    body = "\n".join(
        [
            urdf_link("base"),
            urdf_link("arm", 1.0, xyz="0.2 0 0"),
            urdf_link("tool", 0.5, xyz="0 0 0.05"),
            urdf_joint("shoulder", "base", "arm", extra='<axis xyz="0 1 0"/>' + LIMIT),
            urdf_joint(
                "mount", "arm", "tool", "fixed", extra='<origin xyz="0.4 0 0" rpy="0 1.5 0"/>'
            ),
        ]
    )
    path = write(tmp_path, urdf(body))
    robot = dqg.load(path)
    assert robot.joint_names == ("shoulder",)
    assert robot.link_names == ("base", "arm", "tool")
    assert robot.link_joint[robot.link_index("tool")] == 0
    assert robot.total_mass == pytest.approx(1.5)
    _compare(path, np.random.default_rng(11), robot)


@pytest.mark.usefixtures("pin")
def test_mimic_joints_are_independent(tmp_path: Path) -> None:
    travel = '<limit lower="0" upper="0.04" effort="1" velocity="1"/>'  # both fingers'
    mirrored = f'<axis xyz="0 -1 0"/>{travel}<mimic joint="left_finger"/>'
    body = "\n".join(
        [
            urdf_link("palm", 0.3),
            urdf_link("left", 0.1, xyz="0 0.02 0.05"),
            urdf_link("right", 0.1, xyz="0 -0.02 0.05"),
            urdf_joint("left_finger", "palm", "left", "prismatic", travel),
            urdf_joint("right_finger", "palm", "right", "prismatic", mirrored),
        ]
    )
    path = write(tmp_path, urdf(body))
    robot = dqg.load(path)
    assert robot.joint_names == ("left_finger", "right_finger")
    _compare(path, np.random.default_rng(5), robot)


@pytest.mark.usefixtures("pin")
def test_floating_root_makes_its_child_the_base(tmp_path: Path) -> None:
    arm = [
        urdf_link("pelvis", 5.0, xyz="0 0 0.1"),
        urdf_link("thigh", 2.0, xyz="0 0 -0.2"),
        urdf_joint("hip", "pelvis", "thigh", extra='<origin xyz="0 0.1 0" rpy="0.2 0 0"/>' + LIMIT),
    ]
    floating = [
        urdf_link("world"),
        urdf_joint("float", "world", "pelvis", "floating", '<origin xyz="1 2 3" rpy="0.5 0 1"/>'),
    ]
    robot = dqg.load(write(tmp_path, urdf("\n".join(floating + arm)), "floating.urdf"))
    fixed = dqg.load(write(tmp_path, urdf("\n".join(arm)), "fixed.urdf"))
    assert robot.link_names == ("pelvis", "thigh") and robot.joint_names == ("hip",)
    rng = np.random.default_rng(2)
    q, base = random_q(rng, robot, (4,), bound=2.5, slide_bound=None), random_unit_quaternion(rng)
    # the floating joint's origin plays no part: the base frame is the pelvis frame
    np.testing.assert_array_equal(
        robot.gravity_torques(q, base_orientation=base),
        fixed.gravity_torques(q, base_orientation=base),
    )
    _compare(tmp_path / "floating.urdf", rng, robot)


def test_elements_outside_links_and_joints_are_skipped(tmp_path: Path) -> None:
    body = "\n".join(
        [
            urdf_link("a"),
            urdf_link("b", 1.0),
            urdf_joint("j", "a", "b"),
            '<transmission name="t"><type>SimpleTransmission</type>'
            '<joint name="j"><hardwareInterface>Effort</hardwareInterface></joint>'
            '<actuator name="m"/></transmission>',
            '<gazebo reference="b"><link name="b"/><joint name="j" type="planar"/></gazebo>',
            '<material name="blue"><color rgba="0 0 1 1"/></material>',
        ]
    )
    robot = dqg.load(write(tmp_path, urdf(body)))
    assert robot.joint_names == ("j",) and robot.link_names == ("a", "b")


def test_robot_name_and_path_types(tmp_path: Path) -> None:
    body = urdf_link("a") + urdf_link("b", 1.0) + urdf_joint("j", "a", "b")
    named = write(tmp_path, urdf(body, name="arm7"))
    assert dqg.load(named).name == "arm7"
    assert dqg.load(str(named)).name == "arm7"
    assert dqg.load_urdf(named).name == "arm7"
    unnamed = write(tmp_path, urdf(body).replace(' name="r"', "", 1), "my_robot.urdf")
    assert dqg.load(unnamed).name == "my_robot"


def test_meshes_and_packages_are_never_opened(tmp_path: Path) -> None:
    mesh = tmp_path / "link.stl"
    mesh.write_bytes(b"solid nothing\nendsolid nothing\n")
    body = "\n".join(
        [
            f'<link name="a"><visual><geometry><mesh filename="{mesh}"/></geometry></visual>'
            f'<collision><geometry><mesh filename="file://{mesh}"/></geometry></collision></link>',
            '<link name="b"><visual><geometry><mesh filename="package://robot/meshes/b.dae"/>'
            "</geometry></visual></link>",
            urdf_joint("j", "a", "b"),
        ]
    )
    path = write(tmp_path, urdf(body))
    with opened_files() as opened:
        dqg.load(path)
    assert opened == [str(path)]


# -- scale --------------------------------------------------------------------------------
# The peak is this process's own: on Linux VmHWM of /proc/self/status, which starts afresh
# at exec, while ru_maxrss keeps the high-water mark of the forked parent (a test process
# that has grown, e.g. by compiling JAX functions, would count).
_MEASURE = """
import json, resource, sys, time
import dqgravity as dqg
start = time.perf_counter()
robot = dqg.load(sys.argv[1])
seconds = time.perf_counter() - start
try:
    status = open("/proc/self/status").read().split("VmHWM:")[1]
    peak = int(status.split()[0])
except (OSError, IndexError, ValueError):
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({
    "n": robot.n, "links": len(robot.link_names), "last": robot.joint_names[-1],
    "peak_kib": peak, "seconds": seconds,
}))
"""


@pytest.mark.slow
def test_100000_joint_chain_loads_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "chain.urdf"
    write_chain_urdf(path, 100_000)
    run = subprocess.run(
        [sys.executable, "-c", _MEASURE, str(path)],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    result = json.loads(run.stdout)
    assert result["n"] == 100_000 and result["links"] == 100_001
    assert result["last"] == "joint100000"
    # in KiB: the whole process, interpreter and NumPy included
    assert result["peak_kib"] < 1024 * 1024, result
