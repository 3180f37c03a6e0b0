"""Per-face data of hydroelastic contact surfaces: a numpy reference and the face-by-face reader.

:func:`polygon_moments` computes the area centroids, areas, pressures at the centroids (exact for
Drake's piecewise-linear pressure field, linear on each planar polygon) and unit normals of polygons
in Drake's encoding with vectorised fan triangulation. It is the readable reference that the
compiled decoder of :mod:`systems.contact` is tested against.

:func:`read_surface_faces` reads centroids, areas and pressures face by face from a pydrake
``ContactSurface`` (the path of ``ContactDistributions`` without the bulk message input).
"""

from __future__ import annotations

import numpy as np

__all__ = ["polygon_moments", "polygon_starts", "read_surface_faces"]


def polygon_starts(poly_data) -> list[int]:
    """Positions of the vertex counts in Drake's polygon encoding ``[c_0, v_00, ..., c_1, ...]``.

    Examples
    --------
    >>> from systems.contact import polygon_starts
    >>> polygon_starts([3, 0, 1, 2, 4, 0, 2, 3, 4])  # a triangle, then a quadrilateral
    [0, 4]
    """
    pd = poly_data.tolist() if isinstance(poly_data, np.ndarray) else list(poly_data)
    starts = []
    i = 0
    n = len(pd)
    while i < n:
        starts.append(i)
        i += pd[i] + 1
    return starts


def polygon_moments(
    vertices: np.ndarray,
    vertex_pressure: np.ndarray,
    poly_data: np.ndarray,
    starts: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Area centroids, areas, centroid pressures and unit normals of convex planar polygons.

    Parameters
    ----------
    vertices : ndarray, shape (V, 3)
        Vertex positions.
    vertex_pressure : ndarray, shape (V,)
        A field linear on each polygon, sampled at the vertices.
    poly_data : ndarray of int, shape (L,)
        Drake's encoding ``[c_0, v_00, ..., c_1, v_10, ...]`` (count, then that many vertex indices,
        counter-clockwise about the face normal).
    starts : ndarray of int, optional
        Positions of the counts (:func:`polygon_starts`), if already known.

    Returns
    -------
    centroids : ndarray, shape (F, 3)
        Area centroids (units of ``vertices``).
    areas : ndarray, shape (F,)
        Polygon areas.
    pressure : ndarray, shape (F,)
        The field at the centroids.
    normals : ndarray, shape (F, 3)
        Unit normals (right-hand rule on the vertex order; zero for a degenerate polygon).

    Examples
    --------
    A unit square in the plane z = 0 with a pressure rising along x:

    >>> import numpy as np
    >>> from systems.contact import polygon_moments
    >>> vertices = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    >>> c, a, p, n = polygon_moments(vertices, np.array([0.0, 2, 2, 0]), np.array([4, 0, 1, 2, 3]))
    >>> c, a, p, n
    (array([[0.5, 0.5, 0. ]]), array([1.]), array([1.]), array([[0., 0., 1.]]))
    """
    if starts is None:
        starts = polygon_starts(poly_data)
    S = np.asarray(starts, dtype=np.intp)
    F = len(S)
    T = poly_data[S] - 2  # fan triangles per polygon (>= 1)
    first_tri = np.zeros(F, dtype=np.intp)
    np.cumsum(T[:-1], out=first_tri[1:])
    tri_poly = np.repeat(np.arange(F), T)
    j = np.arange(tri_poly.size) - first_tri[tri_poly] + 1
    base = S[tri_poly] + 1
    a = poly_data[base]
    b = poly_data[base + j]
    c = poly_data[base + j + 1]
    Va = vertices[a]
    e1 = vertices[b] - Va
    e2 = vertices[c] - Va
    # per triangle: [area, area * centroid (3), area * pressure, 2 area * normal (3)], summed per
    # polygon in one reduceat (the triangles of a polygon are contiguous)
    rows = np.empty((len(a), 8))
    rows[:, 5] = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
    rows[:, 6] = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
    rows[:, 7] = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    tri_area = 0.5 * np.sqrt(np.einsum("ij,ij->i", rows[:, 5:], rows[:, 5:]))
    rows[:, 0] = tri_area
    rows[:, 1:4] = (3.0 * Va + e1 + e2) * (tri_area / 3.0)[:, None]
    rows[:, 4] = tri_area * (vertex_pressure[a] + vertex_pressure[b] + vertex_pressure[c]) / 3.0
    sums = np.add.reduceat(rows, first_tri, axis=0)
    areas = sums[:, 0]
    safe = np.where(areas > 0, areas, 1.0)
    centroids = sums[:, 1:4] / safe[:, None]
    pressure = sums[:, 4] / safe
    normal_sum = sums[:, 5:]
    norm = np.sqrt(np.einsum("ij,ij->i", normal_sum, normal_sum))
    normals = normal_sum / np.where(norm > 0, norm, 1.0)[:, None]
    return centroids, areas, pressure, normals


def read_surface_faces(surface) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face data of a pydrake ``ContactSurface`` read face by face (3 pybind calls per face).

    Parameters
    ----------
    surface : pydrake.geometry.ContactSurface
        A polygon or triangle surface with ``F >= 0`` faces.

    Returns
    -------
    centroids : ndarray, shape (F, 3)
        Face centroids, world frame (m).
    areas : ndarray, shape (F,)
        Face areas (m^2).
    pressure : ndarray, shape (F,)
        Pressure at the centroids (Pa).
    """
    nf = surface.num_faces()
    faces = range(nf)
    centroids = list(map(surface.centroid, faces))
    field = surface.tri_e_MN() if surface.is_triangle() else surface.poly_e_MN()
    pressure = np.fromiter(map(field.EvaluateCartesian, faces, centroids), float, nf)
    areas = np.fromiter(map(surface.area, faces), float, nf)
    return np.array(centroids).reshape(nf, 3), areas, pressure
