"""Bad input to the array-API calls: the library's errors, eagerly and under a trace.

Shape and dtype errors are raised under ``jax.jit`` too (they are static); value checks
(finite numbers, unit base orientation, non-negative payload mass) run on concrete arrays
only, and are skipped while tracing.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import dqgravity as dqg

from ._backends import jax_module

jax = jax_module()
jnp = jax.numpy


def test_shape_errors_eagerly_and_under_jit(ur5: dqg.Model) -> None:
    for run in (ur5.gravity_torques, jax.jit(ur5.gravity_torques)):
        with pytest.raises(dqg.InputError, match=r"q has shape \(5,\), expected \(\.\.\., 6\)"):
            run(jnp.zeros(5))
    for name in ("centroids", "local_gravity", "potential_energy", "center_of_mass"):
        with pytest.raises(dqg.InputError, match="q has shape"):
            jax.jit(getattr(ur5, name))(jnp.zeros((2, 7)))
    with pytest.raises(dqg.InputError, match="q has shape"):
        jax.jit(ur5.gravity_regressor)(jnp.zeros(()))
    with pytest.raises(dqg.InputError, match="gravity must have shape"):
        jax.jit(lambda g: ur5.gravity_torques(jnp.zeros(6), gravity=g))(jnp.zeros(2))
    with pytest.raises(dqg.InputError, match="base_orientation must have"):
        jax.jit(lambda b: ur5.gravity_torques(jnp.zeros(6), base_orientation=b))(jnp.ones(3))
    with pytest.raises(dqg.InputError, match="centroid com must have shape"):
        dqg.Centroid(jnp.asarray(1.0), jnp.zeros(2))
    with pytest.raises(dqg.InputError, match="centroid mass must be a scalar"):
        dqg.Centroid(jnp.ones(2), jnp.zeros(3))


def test_dtype_errors(ur5: dqg.Model) -> None:
    with pytest.raises(dqg.InputError, match="complex"):
        ur5.gravity_torques(jnp.zeros(6, dtype=jnp.complex128))
    with pytest.raises(dqg.InputError, match="complex"):
        jax.jit(ur5.gravity_torques)(jnp.zeros(6, dtype=jnp.complex128))


def test_value_errors_on_concrete_arrays(ur5: dqg.Model) -> None:
    q = np.zeros((2, 6))
    q[1, 3] = np.nan
    with pytest.raises(dqg.InputError, match=r"q\[1, 3\] is nan"):
        ur5.gravity_torques(jnp.asarray(q))
    with pytest.raises(dqg.InputError, match=r"gravity\[0\] is inf"):
        ur5.gravity_torques(jnp.zeros(6), gravity=jnp.asarray([np.inf, 0.0, 0.0]))
    with pytest.raises(dqg.InputError, match="beyond"):
        ur5.gravity_torques(jnp.zeros(6), gravity=jnp.asarray([0.0, 0.0, -1e9]))
    with pytest.raises(dqg.InputError, match="not a unit quaternion"):
        ur5.gravity_torques(jnp.zeros(6), base_orientation=jnp.asarray([2.0, 0.0, 0.0, 0.0]))
    with pytest.raises(dqg.InputError, match="must be >= 0"):
        dqg.Centroid(jnp.asarray(-1.0), jnp.zeros(3))
    with pytest.raises(dqg.InputError, match="unknown link"):
        ur5.gravity_torques(
            jnp.zeros(6), payload={"nowhere": dqg.Centroid(jnp.asarray(1.0), jnp.zeros(3))}
        )
    with pytest.raises(dqg.InputError, match="payload must be a mapping"):
        ur5.gravity_torques(jnp.zeros(6), payload=[dqg.Centroid(1.0)])


def test_value_checks_are_skipped_under_a_trace(ur5: dqg.Model) -> None:
    """A NaN reaches the result instead of an error; a non-unit quaternion is normalised."""
    out = jax.jit(ur5.gravity_torques)(jnp.full(6, jnp.nan))
    assert np.all(np.isnan(np.asarray(out)))
    tilted = jax.jit(lambda b: ur5.gravity_torques(jnp.zeros(6), base_orientation=b))
    expected = ur5.gravity_torques(np.zeros(6))
    np.testing.assert_allclose(
        np.asarray(tilted(jnp.asarray([2.0, 0, 0, 0]))), expected, atol=1e-12
    )


def test_the_joint_limit_warning_on_concrete_arrays(ur5: dqg.Model) -> None:
    q = np.zeros(6)
    q[1] = 100.0
    with pytest.warns(dqg.JointLimitWarning, match="degrees given for radians"):
        ur5.gravity_torques(jnp.asarray(q))


def test_arrays_of_two_libraries_are_refused(ur5: dqg.Model) -> None:
    torch = pytest.importorskip("torch")
    with pytest.raises(dqg.InputError, match="mix arrays of different libraries"):
        ur5.gravity_torques(jnp.zeros(6), gravity=torch.asarray([0.0, 0.0, -9.81]))


def test_numpy_calls_import_no_array_library() -> None:
    """The NumPy path stays as it was: no array_api_compat, JAX or PyTorch imported."""
    code = (
        "import sys, numpy as np, dqgravity as d\n"
        "m = d.load('ur5')\n"
        "m.gravity_torques(np.zeros(6)); m.gravity_torques([0.0] * 6, gravity=(0, 0, -9.8))\n"
        "m.centroids(np.zeros((2, 6))); m.potential_energy(np.zeros(6))\n"
        "m.gravity_regressor(np.zeros(6)); m.center_of_mass([0.0] * 6)\n"
        "m.gravity_torques(np.zeros(6), payload={'flange': d.Centroid(1.0)})\n"
        "bad = [k for k in ('array_api_compat', 'jax', 'torch', 'dqgravity.arrays.api')"
        " if k in sys.modules]\n"
        "assert not bad, bad\n"
        "assert type(m.gravity_torques(np.zeros(6))) is np.ndarray\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
