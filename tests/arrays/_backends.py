"""Array libraries for the array-API tests: conversion to and from each, and the robots.

JAX runs with 64-bit floats enabled (``jax_enable_x64``) so that float64 can be compared
with the NumPy reference to 1e-12; float32 arrays are made explicitly.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import dqgravity as dqg

from .._trees import random_tree
from ..conftest import example_robot, random_q, random_unit_quaternion

#: The functions of the issue: name -> does it take a payload?
FUNCTIONS = {
    "gravity_torques": True,
    "centroids": True,
    "local_gravity": True,
    "potential_energy": True,
    "center_of_mass": True,
    "gravity_regressor": False,
}

#: Batch shapes every function is tried with.
SHAPES = ((), (3,), (2, 3))

#: Example-robot-data URDFs (relative to its ``robots`` folder).
PANDA_URDF = "panda_description/urdf/panda.urdf"
TALOS_URDF = "talos_data/robots/talos_reduced.urdf"


def jax_module() -> Any:
    """``jax`` with 64-bit floats; the test is skipped without it."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    return jax


def backend(name: str) -> tuple[Callable[..., Any], Callable[[Any], np.ndarray]]:
    """``(to, back)`` for a library: ``to(array, dtype)`` makes its array from NumPy,
    ``back(x)`` returns NumPy; the test is skipped when the library is missing."""
    if name == "jax":
        jnp = jax_module().numpy
        return (lambda a, dtype="float64": jnp.asarray(a, dtype=dtype)), np.asarray
    if name == "torch":
        torch = pytest.importorskip("torch")
        return (
            lambda a, dtype="float64": torch.asarray(np.array(a), dtype=getattr(torch, dtype))
        ), (lambda x: x.detach().cpu().numpy())
    if name == "strict":
        xps = pytest.importorskip("array_api_strict")
        return (
            lambda a, dtype="float64": xps.asarray(np.array(a), dtype=getattr(xps, dtype))
        ), np.from_dlpack
    raise ValueError(name)


def tree_robots(seeds: tuple[int, ...] = (0, 1, 2, 3)) -> list[dqg.Model]:
    """Random trees with every joint kind (prismatic and helical included)."""
    out = []
    for seed in seeds:
        robot = random_tree(np.random.default_rng(seed), n_links=10).build(f"tree{seed}")
        if robot.n:
            out.append(robot)
    return out


def urdf_robot(relpath: str) -> dqg.Model:
    return dqg.load(example_robot(relpath))


def chain_robot(n: int, name: str = "chain") -> dqg.Model:
    """A chain of ``n`` joints, revolute, prismatic and helical in turn."""
    b = dqg.Builder(name)
    b.add_link("l0", mass=1.0, com=(0.0, 0.0, 0.1))
    kinds = ("revolute", "prismatic", "revolute", "helical")
    for i in range(n):
        b.add_link(f"l{i + 1}", mass=0.5 + 0.01 * i, com=(0.05, 0.01, 0.02))
        b.add_joint(
            f"j{i}",
            f"l{i}",
            f"l{i + 1}",
            kinds[i % 4],
            xyz=(0.0, 0.01, 0.05),
            rpy=(0.1, 0.2 * (i % 3), 0.3),
            axis=(0.0, 1.0, 1.0),
            pitch=0.02,
        )
    return b.build()


def pose_arrays(
    rng: np.random.Generator, model: dqg.Model
) -> tuple[dict[str, Any], Callable[[Callable[..., Any], str], dict[str, Any]]]:
    """A random pose as NumPy arguments, and a function that makes the same pose of
    another library: ``convert(to, dtype)`` (gravity, base orientation and the payload's
    mass and com as that library's arrays)."""
    gravity = rng.normal(size=3) * 4.0
    base = random_unit_quaternion(rng)
    link = model.link_names[int(rng.integers(len(model.link_names)))]
    mass, com = float(rng.uniform(0.2, 2.0)), rng.normal(size=3) * 0.1
    numpy_pose = {
        "gravity": gravity,
        "base_orientation": base,
        "payload": {link: dqg.Centroid(mass, com)},
    }

    def convert(to: Callable[..., Any], dtype: str = "float64") -> dict[str, Any]:
        return {
            "gravity": to(gravity, dtype),
            "base_orientation": to(base, dtype),
            "payload": {link: dqg.Centroid(to(np.array(mass), dtype), to(com, dtype))},
        }

    return numpy_pose, convert


def call(model: dqg.Model, name: str, q: Any, pose: dict[str, Any]) -> Any:
    """``model.<name>(q, **pose)``, without the payload for the regressor."""
    kwargs = dict(pose)
    if not FUNCTIONS[name]:
        kwargs.pop("payload", None)
    return getattr(model, name)(q, **kwargs)


__all__ = [
    "FUNCTIONS",
    "PANDA_URDF",
    "SHAPES",
    "TALOS_URDF",
    "backend",
    "call",
    "chain_robot",
    "jax_module",
    "pose_arrays",
    "random_q",
    "tree_robots",
    "urdf_robot",
]
