"""Batch shapes (), (k,), (a, b) agree with one-at-a-time evaluation."""

from __future__ import annotations

import numpy as np
import pytest

import dqgravity as dqg

from .._trees import random_tree


@pytest.fixture(scope="module", params=["ur5", "tree"])
def model(request: pytest.FixtureRequest) -> dqg.Model:
    if request.param == "ur5":
        return dqg.load("ur5")
    return random_tree(np.random.default_rng(7), n_links=9).build()


@pytest.mark.parametrize("shape", [(), (5,), (2, 3)])
@pytest.mark.parametrize("method", ["gravity_torques", "centroids", "local_gravity"])
def test_batch_equals_one_at_a_time(model: dqg.Model, shape: tuple[int, ...], method: str) -> None:
    rng = np.random.default_rng(3)
    q = rng.uniform(-3, 3, size=shape + (model.n,))
    kwargs = {
        "gravity": (1.0, -2.0, -9.0),
        "base_orientation": (0.5, 0.5, 0.5, 0.5),
        "payload": {model.link_names[-1]: dqg.Centroid(1.5, (0.1, 0.0, 0.2))},
    }
    fn = getattr(model, method)
    batched = fn(q, **kwargs)
    tail = {"gravity_torques": (model.n,), "centroids": (model.n, 4), "local_gravity": (model.n, 3)}
    assert batched.shape == shape + tail[method]
    for idx in np.ndindex(*shape):
        np.testing.assert_allclose(batched[idx], fn(q[idx], **kwargs), rtol=0, atol=1e-12)


def test_lists_and_tuples_are_accepted() -> None:
    robot = dqg.load("ur5")
    q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    np.testing.assert_array_equal(robot.gravity_torques(q), robot.gravity_torques(tuple(q)))


def test_an_empty_batch_gives_an_empty_result() -> None:
    robot = dqg.load("ur5")
    assert robot.gravity_torques(np.zeros((0, 6))).shape == (0, 6)
