"""Bulk polygon moments (pure numpy) against closed forms."""

import numpy as np
from numpy.testing import assert_allclose

from systems.contact import polygon_moments, polygon_starts


def test_square_triangle_and_hexagon_with_a_linear_field():
    # a unit square in z = 0 (CCW about +z), a right triangle in x = 2 (CCW about +x) and a regular
    # hexagon of radius 1 centred at (5, 5, 1) in a z = 1 plane; field p = 1 + 2x + 3y + 4z
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    tri = np.array([[2, 0, 0], [2, 1, 0], [2, 0, 1]], float)
    ang = np.arange(6) * np.pi / 3
    hexagon = np.column_stack([5 + np.cos(ang), 5 + np.sin(ang), np.ones(6)])
    V = np.vstack([square, tri, hexagon])
    p = 1 + V @ [2.0, 3.0, 4.0]
    poly = np.array([4, 0, 1, 2, 3, 3, 4, 5, 6, 6, 7, 8, 9, 10, 11, 12])
    assert polygon_starts(poly) == [0, 5, 9]
    c, a, pc, n = polygon_moments(V, p, poly)
    assert_allclose(a, [1.0, 0.5, 1.5 * np.sqrt(3)], rtol=1e-12)
    assert_allclose(c, [[0.5, 0.5, 0], [2, 1 / 3, 1 / 3], [5, 5, 1]], atol=1e-12)
    assert_allclose(pc, 1 + c @ [2.0, 3.0, 4.0], rtol=1e-12)  # linear field: value at centroid
    assert_allclose(n, [[0, 0, 1], [1, 0, 0], [0, 0, 1]], atol=1e-12)


def test_degenerate_polygon_gives_zero_area_and_no_nan():
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    c, a, pc, n = polygon_moments(V, np.ones(3), np.array([3, 0, 1, 2]))
    assert a[0] == 0.0
    assert np.all(np.isfinite(c)) and np.all(np.isfinite(pc)) and np.all(np.isfinite(n))
