"""The Model itself: its fields are checked (ModelError naming the field), frozen, and what
it derives from them (body centroids, the kernels' plan, sizes, look-ups) is consistent."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import dqgravity as dqg

from .._trees import random_tree


@pytest.mark.parametrize(
    ("changes", "pattern"),
    [
        (
            {"joint_axis": np.zeros((6, 2))},
            r"Model\.joint_axis has shape \(6, 2\), expected \(6, 3\)",
        ),
        ({"joint_pitch": ["a"] * 6}, r"Model\.joint_pitch must be an array of numbers"),
        (
            {"joint_neutral": np.full((6, 8), np.nan)},
            r"Model\.joint_neutral holds non-finite values",
        ),
        ({"joint_lower": np.full(6, np.nan)}, r"Model\.joint_lower holds non-finite values"),
        ({"joint_kinds": ("revolute",) * 5}, r"Model\.joint_kinds has 5 entries, expected 6"),
        ({"joint_names": ("j",) * 6}, r"Model\.joint_names holds a name twice"),
        ({"joint_type": [0, 0, 7, 0, 0, 0]}, r"Model\.joint_type\[2\] is 7; expected one of"),
        ({"joint_parent": [-1, 0, 2, 2, 3, 4]}, r"Model\.joint_parent\[2\] is 2: not in topo"),
        ({"joint_parent": [-1, -2, 1, 2, 3, 4]}, r"Model\.joint_parent\[1\] is -2"),
        (
            {"link_joint": [-1, 0, 1, 2, 3, 4, 6, 5]},
            r"Model\.link_joint\[6\] is 6; expected -1 \.\. 5",
        ),
        (
            {"joint_axis": np.tile([0.0, 0.0, 2.0], (6, 1))},
            r"Model\.joint_axis\[0\] has norm .*; it must be a unit vector",
        ),
    ],
)
def test_fields_are_checked(ur5: dqg.Model, changes: dict[str, object], pattern: str) -> None:
    with pytest.raises(dqg.ModelError, match=pattern):
        replace(ur5, **changes)  # type: ignore[arg-type]


def test_a_model_needs_its_base_link(ur5: dqg.Model) -> None:
    with pytest.raises(dqg.ModelError, match=r"Model\.link_names is empty"):
        replace(
            ur5,
            link_names=(),
            link_parent=[],
            link_joint=[],
            link_placement=np.zeros((0, 8)),
            link_centroid=np.zeros((0, 4)),
        )


def test_infinite_limits_are_allowed_and_fields_are_private_copies(ur5: dqg.Model) -> None:
    lower = np.full(6, -math.inf)
    free = replace(ur5, joint_lower=lower)
    lower[0] = 0.0  # the model keeps its own copy
    assert np.all(np.isinf(free.joint_lower))
    assert not free.joint_lower.flags.writeable
    np.testing.assert_array_equal(
        free.gravity_torques(np.full(6, 0.3)), ur5.gravity_torques(np.full(6, 0.3))
    )


def test_body_and_base_centroids_sum_the_links(rng: np.random.Generator) -> None:
    """Every link's mass lands in exactly one body (or the base); nothing is lost."""
    robot = random_tree(rng, n_links=10).build()
    assert robot.total_mass == pytest.approx(float(robot.link_centroid[:, 0].sum()), abs=0)
    bodies = robot.body_centroid[:, 0].sum() + robot.base_centroid[0]
    assert bodies == pytest.approx(robot.total_mass, rel=1e-14)
    for i in range(robot.n):
        on_joint = robot.link_joint == i
        assert robot.body_centroid[i, 0] == pytest.approx(robot.link_centroid[on_joint, 0].sum())
    assert not robot.body_centroid.flags.writeable and not robot.base_centroid.flags.writeable


def test_plan_is_computed_once_and_read_only(ur5: dqg.Model) -> None:
    from dqgravity.fast.plan import PLAN_COLUMNS, make_plan

    robot = replace(ur5)  # a fresh model: nothing cached yet
    plan = robot.plan
    assert robot.plan is plan
    assert plan.shape == (robot.n + 1, PLAN_COLUMNS) and not plan.flags.writeable
    np.testing.assert_array_equal(plan, make_plan(robot))


def test_sizes_look_ups_and_repr(ur5: dqg.Model) -> None:
    assert ur5.n == 6 and len(ur5.link_names) == 8
    assert repr(ur5) == "Model('ur5', joints=6, links=8)"
    assert [ur5.link_index(name) for name in ur5.link_names] == list(range(8))
    assert [ur5.joint_index(name) for name in ur5.joint_names] == list(range(6))
    with pytest.raises(dqg.InputError, match=r"unknown link 'hand' in model 'ur5'; links: base"):
        ur5.link_index("hand")


def test_long_name_lists_are_cut_in_messages() -> None:
    b = dqg.Builder("comb")
    b.add_link("base")
    for k in range(20):
        b.add_link(f"tooth{k}", mass=0.1)
        b.add_joint(f"j{k}", "base", f"tooth{k}")
    robot = b.build()
    with pytest.raises(dqg.InputError, match=r"movable joints: j0, .*, j11, \.\.\. \(20 in all\)$"):
        robot.joint_index("j20")
