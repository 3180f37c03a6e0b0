"""The compiled decoder of Drake's contact-results message against the numpy reference."""

import numpy as np
import pytest
from drake import (
    lcmt_contact_results_for_viz,
    lcmt_hydroelastic_contact_surface_for_viz,
    lcmt_point,
    lcmt_point_pair_contact_info_for_viz,
)
from numpy.testing import assert_allclose

from models.contact_kernel import weighted_moments
from systems.contact import body_name_table, message_surface_rows, polygon_moments

BODIES = [("WorldModelInstance", "world"), ("hand", "palm"), ("scene", "box"), ("scene", "table")]


def _polygons(rng, n_polygons, centre):
    """Convex polygons in random planes near ``centre``, each with its own vertices (as Drake)."""
    verts, poly = [], []
    v = 0
    for n in rng.integers(3, 8, size=n_polygons):
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        u, w = np.linalg.qr(rng.normal(size=(3, 3)))[0][:, :2].T
        c = centre + rng.normal(size=3) * 0.02
        verts.append(c + np.outer(np.cos(ang), u) * 0.004 + np.outer(np.sin(ang), w) * 0.002)
        poly += [int(n)] + list(range(v, v + n))
        v += n
    return np.vstack(verts), np.array(poly)


def _point(v):
    p = lcmt_point()
    p.x, p.y, p.z = (float(x) for x in v)
    return p


def _surface(body1, body2, V, pressure, poly, force):
    s = lcmt_hydroelastic_contact_surface_for_viz()
    s.geometry1_name, s.geometry2_name = f"{body1[1]}_collision", f"{body2[1]}_collision"
    s.model1_name, s.body1_name = body1
    s.model2_name, s.body2_name = body2
    s.body1_unique = s.body2_unique = True
    s.collision_count1 = s.collision_count2 = 1
    s.centroid_W = list(V.mean(axis=0))
    s.force_C_W = list(force)
    s.moment_C_W = [0.0, 0.0, 0.0]
    s.num_quadrature_points = 0
    s.quadrature_point_data = []
    s.num_vertices = len(V)
    s.p_WV = [_point(v) for v in V]
    s.pressure = list(pressure)
    s.poly_data_int_count = len(poly)
    s.poly_data = [int(i) for i in poly]
    return s


def _message(surfaces, point_pairs=0):
    m = lcmt_contact_results_for_viz()
    m.timestamp = 123
    m.point_pair_contact_info = []
    for _ in range(point_pairs):
        pp = lcmt_point_pair_contact_info_for_viz()
        pp.body1_name, pp.body2_name = "palm", "box"
        pp.contact_point, pp.contact_force, pp.normal = [0.0] * 3, [0.0] * 3, [0.0, 0.0, 1.0]
        m.point_pair_contact_info.append(pp)
    m.num_point_pair_contacts = point_pairs
    m.hydroelastic_contacts = surfaces
    m.num_hydroelastic_contacts = len(surfaces)
    return np.frombuffer(m.encode(), np.uint8)


def _masks():
    masks = np.zeros((4, 4), dtype=np.int64)
    masks[1, 2] = masks[2, 1] = 0b01  # pair 0: palm-box
    masks[2, 3] = masks[3, 2] = 0b10  # pair 1: box-table
    return masks


def test_rows_equal_the_numpy_reference_and_unwanted_surfaces_are_skipped():
    rng = np.random.default_rng(3)
    V1, poly1 = _polygons(rng, 30, np.array([0.1, 0.0, 0.2]))
    p1 = 1e5 + V1 @ [2e6, -1e6, 5e5]
    V2, poly2 = _polygons(rng, 12, np.array([0.0, 0.3, 0.0]))
    p2 = rng.uniform(-1e3, 1e4, size=len(V2))  # some faces with negative pressure: weight 0
    V3, poly3 = _polygons(rng, 5, np.zeros(3))
    b = _message([
        _surface(BODIES[1], BODIES[2], V1, p1, poly1, [0.0, 0.0, 3.0]),
        _surface(BODIES[3], BODIES[2], V2, p2, poly2, [1.0, 2.0, 2.0]),
        _surface(BODIES[1], BODIES[3], V3, np.ones(len(V3)), poly3, [0.0, 0.0, 1.0]),  # no pair
        _surface(("other", "thing"), BODIES[2], V3, np.ones(len(V3)), poly3, [0, 0, 1]),
    ], point_pairs=2)
    rows, masks, active, n_point = message_surface_rows(b, *body_name_table(BODIES), _masks())
    assert n_point == 2
    assert masks.tolist() == [1, 2, 0, 0] and active == 3
    assert np.all(rows[2:] == 0.0)
    for row, (V, p, poly, force) in zip(rows[:2], [(V1, p1, poly1, [0, 0, 3.0]),
                                                   (V2, p2, poly2, [1.0, 2, 2])], strict=True):
        c, a, pc, n = polygon_moments(V, p, poly)
        w = np.maximum(pc, 0.0) * a
        mean, cov = weighted_moments(c, w)
        assert row[0] == len(a)
        assert row[1] == pytest.approx(a.sum(), rel=1e-12)
        assert row[2] == pytest.approx(w.sum(), rel=1e-12)
        normal = (np.maximum(pc, 0.0) * a) @ n
        assert row[3] == pytest.approx(force @ normal / np.linalg.norm(normal), rel=1e-12)
        assert_allclose(row[4:7], mean, rtol=0, atol=1e-15)
        assert_allclose(row[7:].reshape(3, 3), cov, rtol=1e-9, atol=1e-20)


def test_reversed_winding_flips_the_normal_force():
    rng = np.random.default_rng(4)
    V, poly = _polygons(rng, 10, np.zeros(3))
    reversed_poly = poly.copy()
    i = 0
    while i < len(poly):
        c = poly[i]
        reversed_poly[i + 1 : i + 1 + c] = poly[i + 1 : i + 1 + c][::-1]
        i += c + 1
    rows = [message_surface_rows(_message([_surface(BODIES[1], BODIES[2], V, np.ones(len(V)), q,
                                                    [0.3, -0.2, 1.0])]),
                                 *body_name_table(BODIES), _masks())[0][0]
            for q in (poly, reversed_poly)]
    assert rows[0][3] == pytest.approx(-rows[1][3], rel=1e-12)
    assert_allclose(rows[0][4:], rows[1][4:], rtol=1e-12, atol=1e-18)


def test_truncated_or_malformed_messages_raise_value_error():
    rng = np.random.default_rng(5)
    V, poly = _polygons(rng, 4, np.zeros(3))
    b = _message([_surface(BODIES[1], BODIES[2], V, np.ones(len(V)), poly, [0, 0, 1.0])])
    tables = (*body_name_table(BODIES), _masks())
    with pytest.raises(ValueError, match="truncated"):
        message_surface_rows(b[:-9], *tables)
    bad = poly.copy()
    bad[1] = len(V) + 5  # a vertex index past the vertices
    b = _message([_surface(BODIES[1], BODIES[2], V, np.ones(len(V)), bad, [0, 0, 1.0])])
    with pytest.raises(ValueError, match="out of range"):
        message_surface_rows(b, *tables)
    empty = _message([])
    rows, masks, active, n_point = message_surface_rows(empty, *tables)
    assert rows.shape == (0, 16) and active == 0 and n_point == 0
