"""Properties of the quaternion, dual-quaternion and centroid algebra (paper II, III-A)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import dqgravity as dqg

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False, width=64)
vectors = arrays(np.float64, (3,), elements=finite)
masses = st.floats(0.0, 100.0, allow_nan=False, allow_infinity=False)
# quaternion components bounded away from the zero quaternion, then normalised
raw_quaternions = arrays(np.float64, (4,), elements=finite).filter(
    lambda v: float(np.linalg.norm(v)) > 1e-3
)


@st.composite
def rigid_transforms(draw: st.DrawFn) -> np.ndarray:
    r = draw(raw_quaternions)
    return dqg.dqfrom_rt(r / np.linalg.norm(r), draw(vectors))


@st.composite
def centroids(draw: st.DrawFn) -> np.ndarray:
    return dqg.centroid_dq(draw(masses), draw(vectors))


@given(rigid_transforms(), centroids(), centroids())
def test_transforming_a_sum_is_summing_the_transforms(
    b: np.ndarray, c1: np.ndarray, c2: np.ndarray
) -> None:
    lhs = dqg.centroid_transform(b, c1 + c2)
    rhs = dqg.centroid_transform(b, c1) + dqg.centroid_transform(b, c2)
    np.testing.assert_allclose(lhs, rhs, atol=1e-9 * (1 + np.abs(lhs).max()))


@given(rigid_transforms(), centroids())
def test_transform_keeps_mass_and_moves_the_location_like_a_point(
    b: np.ndarray, c: np.ndarray
) -> None:
    moved = dqg.centroid_transform(b, c)
    # mass: unchanged up to the rounding of |r|^2 = 1
    assert abs(moved[0] - c[0]) <= 1e-14 * c[0] + 1e-300
    np.testing.assert_allclose(moved[1:4], 0.0, atol=1e-9 * (1 + c[0]))
    if c[0] > 1e-6:
        expected = dqg.dqtransform_point(b, dqg.centroid_location(c))
        np.testing.assert_allclose(dqg.centroid_location(moved), expected, atol=1e-8)


@given(rigid_transforms(), rigid_transforms(), centroids())
def test_composing_two_transforms_equals_applying_both(
    b1: np.ndarray, b2: np.ndarray, c: np.ndarray
) -> None:
    both = dqg.centroid_transform(b2, dqg.centroid_transform(b1, c))
    composed = dqg.centroid_transform(dqg.dqmul(b2, b1), c)
    np.testing.assert_allclose(both, composed, atol=1e-8 * (1 + np.abs(both).max()))


@given(rigid_transforms())
def test_unit_transform_times_its_conjugate_is_one(b: np.ndarray) -> None:
    np.testing.assert_allclose(dqg.dqmul(b, dqg.dqconj(b)), dqg.DQ_IDENTITY, atol=1e-12 * 100)


@given(rigid_transforms(), vectors)
def test_point_transform_is_rotation_then_translation(b: np.ndarray, p: np.ndarray) -> None:
    r, t = dqg.dqrotation(b), dqg.dqtranslation(b)
    expected = dqg.qto_matrix(r) @ p + t
    np.testing.assert_allclose(dqg.dqtransform_point(b, p), expected, atol=1e-9)


@given(raw_quaternions, vectors)
def test_rotation_matrix_agrees_with_the_sandwich_product(r: np.ndarray, v: np.ndarray) -> None:
    r = r / np.linalg.norm(r)
    np.testing.assert_allclose(dqg.qto_matrix(r) @ v, dqg.qrotate(r, v), atol=1e-9)
    np.testing.assert_allclose(dqg.qrotate_inverse(r, dqg.qrotate(r, v)), v, atol=1e-9)


@given(raw_quaternions)
def test_matrix_round_trip(r: np.ndarray) -> None:
    r = r / np.linalg.norm(r)
    back = dqg.qfrom_matrix(dqg.qto_matrix(r))
    assert min(np.abs(back - r).max(), np.abs(back + r).max()) < 1e-9


@given(st.lists(st.tuples(masses, vectors), min_size=1, max_size=6))
def test_sum_of_centroids_is_the_mass_weighted_mean(parts: list[tuple[float, np.ndarray]]) -> None:
    total = sum(dqg.centroid_dq(m, c) for m, c in parts)
    mass = sum(m for m, _ in parts)
    assert dqg.centroid_mass(total) == np.float64(mass) or abs(total[0] - mass) < 1e-9
    if mass > 1e-6:
        mean = sum(m * c for m, c in parts) / mass
        np.testing.assert_allclose(dqg.centroid_location(total), mean, atol=1e-8)


@settings(max_examples=50)
@given(
    arrays(np.float64, (2, 3, 4), elements=finite).filter(
        lambda a: bool(np.all(np.linalg.norm(a, axis=-1) > 1e-3))
    ),
    arrays(np.float64, (2, 3, 4), elements=finite),
)
def test_quaternion_product_broadcasts_over_batches(a: np.ndarray, b: np.ndarray) -> None:
    batched = dqg.qmul(a, b)
    for idx in np.ndindex(2, 3):
        np.testing.assert_array_equal(batched[idx], dqg.qmul(a[idx], b[idx]))


def test_quaternion_axioms() -> None:
    one, i, j, k = np.eye(4)
    for unit in (i, j, k):
        np.testing.assert_array_equal(dqg.qmul(unit, unit), -one)
    np.testing.assert_array_equal(dqg.qmul(dqg.qmul(i, j), k), -one)
    np.testing.assert_array_equal(dqg.qmul(i, j), k)


def test_zero_mass_centroid_has_the_origin_as_location() -> None:
    c = dqg.centroid_dq(0.0, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(dqg.centroid_location(c), [0.0, 0.0, 0.0])
    assert not np.any(np.isnan(dqg.centroid_location(np.zeros((5, 4)))))


def test_centroid_class_round_trip_and_addition() -> None:
    a = dqg.Centroid(2.0, (1.0, 0.0, 0.0))
    b = dqg.Centroid(2.0, (0.0, 1.0, 0.0))
    s = a + b
    assert s.mass == 4.0
    np.testing.assert_allclose(s.com, (0.5, 0.5, 0.0))
    np.testing.assert_allclose(a.as_dual_quaternion(), [2, 0, 0, 0, 0, 2, 0, 0])
    np.testing.assert_allclose(dqg.Centroid.from_compact(a.as_compact()).com, a.com)
