"""The plain-Python passes of ``dqgravity.fast.fallback`` (what runs without the C core)
against the NumPy reference, called directly in this process: every model, every joint
kind, payloads, gravity and base orientations, one configuration and batches, and the same
errors and warnings as the reference."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.fast import fallback
from dqgravity.fast.plan import make_plan
from dqgravity.model.validate import payload_bodies
from dqgravity.reference import gravity as reference

from ..conftest import assert_close, example_robot, random_pose, random_q

#: One configuration, batches row by row (up to 16 rows) and by columns (more), nested
#: batch shapes and an empty one.
SHAPES = ((), (1,), (5,), (16,), (17,), (40,), (2, 3), (3, 7), (0,))


def assert_fallback_equals_reference(model: dqg.Model, rng: np.random.Generator) -> None:
    for shape in SHAPES:
        q = random_q(rng, model, shape)
        for pose in ({}, random_pose(rng, model)):
            what = f"{model.name} {shape} {'pose' if pose else 'defaults'}"
            expected = reference.passes(model, q, **pose)
            found = fallback.passes(model, q, **pose)
            for name, a, b in zip(
                ("efforts", "centroids", "gravity"), found, expected, strict=True
            ):
                assert a.dtype == np.float64
                assert_close(a, b, what=f"{what} {name}")
            tau = fallback.gravity_torques(model, q, **pose)
            assert_close(tau, expected[0], what=f"{what} gravity_torques")


def test_equals_the_reference(checked_model: tuple[dqg.Model, np.random.Generator]) -> None:
    assert_fallback_equals_reference(*checked_model)


@pytest.mark.parametrize(
    "relpath", ["panda_description/urdf/panda.urdf", "talos_data/robots/talos_full_v2.urdf"]
)
def test_example_robot_data(relpath: str) -> None:
    model = dqg.load(example_robot(relpath))
    assert_fallback_equals_reference(model, np.random.default_rng(2))


def test_a_model_without_movable_joints() -> None:
    b = dqg.Builder("still")
    b.add_link("base", mass=1.0)
    model = b.build()
    assert model.n == 0
    for shape in ((), (3,)):
        q = np.zeros(shape + (0,))
        for a, e in zip(fallback.passes(model, q), reference.passes(model, q), strict=True):
            assert a.shape == e.shape


def test_kernel_state_of_a_plan(ur5: dqg.Model) -> None:
    """A kernel's state (the plan with its payload and ``g_0``) gives the reference's
    efforts for that gravity, base orientation and payload, written into ``out``."""
    rng = np.random.default_rng(9)
    for _ in range(3):
        pose = random_pose(rng, ur5)
        g0 = reference.checked_base_gravity(pose["gravity"], pose["base_orientation"])
        plan = make_plan(ur5, payload_bodies(ur5, pose["payload"]), g0)
        state = fallback.state_of_plan(plan)
        for shape in ((), (3,), (30,)):
            q = random_q(rng, ur5, shape)
            out = np.full(q.shape, np.nan)
            fallback.kernel_efforts(state, q, out)
            assert_close(out, reference.gravity_torques(ur5, q, **pose), what=f"kernel {shape}")


def test_the_model_state_is_kept_and_immutable(ur5: dqg.Model) -> None:
    q = np.full(6, 0.3)
    fallback.gravity_torques(ur5, q)
    state = fallback._MODEL_STATES[ur5]
    fallback.gravity_torques(ur5, q, gravity=(0.0, 0.0, -1.0), payload={"flange": dqg.Centroid(2)})
    assert fallback._MODEL_STATES[ur5] is state  # a call's own pose leaves the kept one alone
    for joints in (state.down, state.up, state.bodies):
        assert isinstance(joints, tuple) and all(isinstance(j, tuple) for j in joints)
    assert all(type(x) is float for j in state.down for x in j[:-1])
    assert all(type(x) is float for j in state.up for x in j[:6])


def _outcome(call: Any, *args: Any, **kwargs: Any) -> tuple[str, list[tuple[str, str]]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            call(*args, **kwargs)
            error = ""
        except Exception as exc:  # the type and message are compared
            error = f"{type(exc).__name__}: {exc}"
    return error, [(w.category.__name__, str(w.message)) for w in caught]


BAD_CALLS: list[tuple[Any, dict[str, Any]]] = [
    ([0.0] * 5, {}),
    ([[0.0] * 6, [0.0] * 5], {}),
    ([0, 0, float("nan"), 0, 0, 0], {}),
    (np.array([[0.0] * 6, [0, 0, 0, 0, np.inf, 0]]), {}),
    (np.array([0, 0, 0, np.nan, 0, 0]), {}),
    (np.array([np.inf, -np.inf, 0, 0, 0, 0]), {}),
    (np.full(6, 1e308), {}),  # finite, although their sum is not
    ("0 0 0 0 0 0", {}),
    (np.zeros(6, complex), {}),
    (np.zeros(6), {"gravity": (0.0, 9.8)}),
    (np.zeros(6), {"gravity": (0.0, 0.0, np.nan)}),
    (np.zeros(6), {"base_orientation": (1.0, 0.0, 0.0, 0.5)}),
    (np.zeros(6), {"payload": {"nowhere": dqg.Centroid(1.0)}}),
    (np.zeros(6), {"payload": {"flange": 1.0}}),
    (np.zeros(6), {"payload": [dqg.Centroid(1.0)]}),
    (np.full(6, 400.0), {}),  # degrees for radians: whatever the reference says, the same
]


@pytest.mark.parametrize("q, pose", BAD_CALLS)
def test_errors_and_warnings_are_the_references(ur5: dqg.Model, q: Any, pose: Any) -> None:
    for name in ("gravity_torques", "passes"):
        found = _outcome(getattr(fallback, name), ur5, q, **pose)
        expected = _outcome(getattr(reference, name), ur5, q, **pose)
        assert found == expected, name
