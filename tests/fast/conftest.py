"""The models on which each way of computing gravity (the C kernels, the plain-Python
fallback) is checked against the NumPy reference."""

from __future__ import annotations

import numpy as np
import pytest

import dqgravity as dqg

from .._trees import random_tree

#: Random trees of every joint kind, by seed; then trees of one kind each.
TREE_SEEDS = range(12)
ONE_KIND = ("revolute", "prismatic", "helical")


@pytest.fixture(params=["ur5", *(f"tree{s}" for s in TREE_SEEDS), *ONE_KIND])
def checked_model(
    request: pytest.FixtureRequest, ur5: dqg.Model
) -> tuple[dqg.Model, np.random.Generator]:
    """A model, and the generator that drew it, for the configurations and poses: the
    built-in UR5; a random tree of 2 to 15 links by every joint kind; or a tree of 10 links
    by one kind."""
    name: str = request.param
    if name == "ur5":
        return ur5, np.random.default_rng(1)
    if name in ONE_KIND:
        rng = np.random.default_rng(8)
        model = random_tree(rng, n_links=10, kinds=(name,)).build(name)
        assert set(model.joint_kinds) == {name}
        return model, rng
    rng = np.random.default_rng(300 + int(name.removeprefix("tree")))
    return random_tree(rng, n_links=int(rng.integers(2, 16))).build(name), rng
