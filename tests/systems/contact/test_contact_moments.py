"""Surface rows and their pooling (numba) against weighted moments of all the faces at once."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from models.contact_kernel import weighted_moments
from systems.contact import ROW_SIZE, pool_surface_rows, weighted_row


def _row(points, weights, area=0.0, force=0.0):
    row = np.empty(ROW_SIZE)
    weighted_row(np.ascontiguousarray(points), np.ascontiguousarray(weights), area, force, row)
    return row


def _rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_weighted_row_matches_weighted_moments():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(40, 3)) * [0.02, 0.01, 0.001] + [0.4, -0.2, 0.8]
    weights = rng.uniform(0, 3, size=40)
    row = _row(points, weights, 0.01, 5.0)
    mean, cov = weighted_moments(points, weights)
    assert row[0] == 40 and row[1] == 0.01 and row[3] == 5.0
    assert row[2] == pytest.approx(weights.sum(), rel=1e-14)
    assert_allclose(row[4:7], mean, rtol=0, atol=1e-15)
    assert_allclose(row[7:].reshape(3, 3), cov, rtol=1e-12, atol=1e-20)


def test_zero_weights_fall_back_to_equal_weights_and_empty_is_zero():
    points = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 2, 0]])
    row = _row(points, np.zeros(3))
    assert row[2] == 0.0
    assert_allclose(row[4:7], [1 / 3, 2 / 3, 0], atol=1e-15)
    assert np.all(np.isfinite(row))
    empty = _row(np.zeros((0, 3)), np.zeros(0))
    assert np.all(empty == 0.0)


def test_pooling_equals_moments_of_all_faces_in_the_pair_frame():
    """Three surfaces; pair 0 pools surfaces 0 and 2, pair 1 holds surface 1, pair 2 none."""
    rng = np.random.default_rng(1)
    faces = [rng.normal(size=(n, 3)) * 0.03 + rng.normal(size=3) for n in (12, 7, 20)]
    weights = [rng.uniform(0.1, 2.0, size=len(f)) for f in faces]
    rows = np.array([_row(f, w, 0.001 * (i + 1), 2.0 * (i + 1))
                     for i, (f, w) in enumerate(zip(faces, weights, strict=True))])
    masks = np.array([0b001, 0b010, 0b001], dtype=np.int64)
    X = np.tile(np.eye(4), (3, 1, 1))
    R, p = _rotation(rng), rng.normal(size=3)
    X[0, :3, :3], X[0, :3, 3] = R, p
    out = pool_surface_rows(rows, masks, X)
    mean, cov = weighted_moments(np.vstack([faces[0], faces[2]]),
                                 np.concatenate([weights[0], weights[2]]))
    assert out[0, 0] == 1.0
    assert out[0, 1] == pytest.approx(2.0 + 6.0, rel=1e-14)  # normal forces add
    assert out[0, 2] == pytest.approx(0.001 + 0.003, rel=1e-14)  # areas add
    assert_allclose(out[0, 3:6], R.T @ (mean - p), rtol=0, atol=1e-13)
    assert_allclose(out[0, 6:].reshape(3, 3), R.T @ cov @ R, rtol=1e-10, atol=1e-16)
    assert_allclose(out[0, 6:].reshape(3, 3), out[0, 6:].reshape(3, 3).T, rtol=0, atol=0)
    mean1, cov1 = weighted_moments(faces[1], weights[1])
    assert_allclose(out[1, 3:6], mean1, atol=1e-14)  # world frame (identity)
    assert_allclose(out[1, 6:].reshape(3, 3), cov1, rtol=1e-10, atol=1e-16)
    assert np.all(out[2] == 0.0)


def test_pooling_all_zero_weights_weights_every_point_equally():
    a = np.array([[0.0, 0, 0], [2.0, 0, 0]])
    b = np.array([[0.0, 4, 0]])
    rows = np.array([_row(a, np.zeros(2)), _row(b, np.zeros(1))])
    out = pool_surface_rows(rows, np.array([1, 1], dtype=np.int64), np.eye(4)[None])
    assert_allclose(out[0, 3:6], [2 / 3, 4 / 3, 0], atol=1e-15)
    assert_allclose(out[0, 6:].reshape(3, 3), np.cov(np.vstack([a, b]).T, bias=True), atol=1e-14)
    # a zero-weight surface does not count once another surface of the pair carries weight
    rows[1] = _row(b, np.ones(1))
    out = pool_surface_rows(rows, np.array([1, 1], dtype=np.int64), np.eye(4)[None])
    assert_allclose(out[0, 3:6], [0, 4, 0], atol=1e-15)
