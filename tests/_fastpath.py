"""The compiled fast path against the NumPy reference, for any model a test loads.

``assert_fast_equals_reference(model, rng)`` compares ``gravity_torques``, ``centroids``,
``local_gravity`` and a ``compile()``-d kernel with the functions of
``dqgravity.reference.gravity`` (the dual-quaternion algebra used literally), at random
configurations, gravity vectors, base orientations and payloads, over the batch shapes
(), (k,) and (a, b). Agreement is to 1e-12 relative to the largest value compared.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import dqgravity as dqg
from dqgravity.reference import gravity as reference

#: Relative tolerance of the fast path against the reference.
RTOL = 1e-12


def assert_agree(fast: np.ndarray, reference: np.ndarray, what: str, rtol: float = RTOL) -> None:
    """``fast`` equals ``reference`` within ``rtol`` times the largest magnitude (at least 1)."""
    assert fast.shape == reference.shape, (what, fast.shape, reference.shape)
    scale = max(1.0, float(np.max(np.abs(reference), initial=0.0)))
    error = float(np.max(np.abs(fast - reference), initial=0.0))
    assert error <= rtol * scale, f"{what}: fast path differs by {error:.3g} (scale {scale:.3g})"


def random_pose(rng: np.random.Generator, model: dqg.Model) -> dict[str, Any]:
    """Random gravity, base orientation and a payload on one or two random links."""
    quat = rng.normal(size=4)
    links = rng.choice(len(model.link_names), size=min(2, len(model.link_names)), replace=False)
    payload = {
        model.link_names[int(i)]: [dqg.Centroid(float(rng.uniform(0, 3)), rng.normal(size=3) * 0.2)]
        for i in links
    }
    return {
        "gravity": tuple(float(x) for x in rng.normal(size=3) * 5),
        "base_orientation": tuple(float(x) for x in quat / np.linalg.norm(quat)),
        "payload": payload,
    }


def random_q(rng: np.random.Generator, model: dqg.Model, shape: tuple[int, ...]) -> np.ndarray:
    """Joint positions in (-2 pi, 2 pi) for rotations, (-1, 1) m for slides."""
    q = rng.uniform(-2 * np.pi, 2 * np.pi, size=shape + (model.n,))
    slides = np.asarray(model.joint_type) == dqg.JOINT_PRISMATIC
    q[..., slides] = rng.uniform(-1, 1, size=q[..., slides].shape)
    return q


def assert_fast_equals_reference(
    model: dqg.Model,
    rng: np.random.Generator,
    shapes: tuple[tuple[int, ...], ...] = ((), (3,), (2, 3)),
) -> None:
    """The public functions and ``model.compile()`` agree with the NumPy reference."""
    for shape in shapes:
        q = random_q(rng, model, shape)
        for pose in ({}, random_pose(rng, model)):
            for name, fast, oracle in (
                ("gravity_torques", model.gravity_torques, reference.gravity_torques),
                ("centroids", model.centroids, reference.centroids),
                ("local_gravity", model.local_gravity, reference.local_gravity),
            ):
                assert_agree(fast(q, **pose), oracle(model, q, **pose), f"{model.name} {name}")
    q = random_q(rng, model, (4,))
    pose = random_pose(rng, model)
    kernel = model.compile(**pose)
    expected = reference.gravity_torques(model, q, **pose)
    assert_agree(kernel(q), expected, f"{model.name} compiled batch")
    out = np.empty(model.n)
    assert kernel(q[1], out=out) is out
    assert_agree(out, expected[1], f"{model.name} compiled single")
