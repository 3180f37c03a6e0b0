"""Per-face data of hydroelastic contact surfaces, read in bulk (numpy) or face by face (pybind).

pydrake 1.51 has no bulk accessor for a ``ContactSurface``: reading centroid, area and pressure
costs three pybind calls per face (~1.2-1.5 us per face). Drake's C++ ``ContactResultsToLcmSystem``
however copies every surface (vertices, per-vertex pressure, polygon index data, total force) into
an ``lcmt_contact_results_for_viz`` message, which the C++ serializer turns into one ``bytes``
object.
:func:`parse_contact_lcm` decodes those bytes with ``numpy.frombuffer`` and computes the polygons'
area centroids, areas, pressure at the centroids (exact for Drake's piecewise-linear pressure field,
which is linear on each planar polygon) and normals with vectorised fan triangulation: the cost is a
few microseconds per surface plus ~0.1 us per face.

:func:`read_surface_faces` reads centroids, areas and pressures face by face from a
``ContactSurface`` (the fallback when no message is available).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SurfaceFaces",
    "parse_contact_lcm",
    "polygon_moments",
    "polygon_starts",
    "read_surface_faces",
]

_FINGERPRINT = 8


@dataclass
class SurfaceFaces:
    """One contact surface's faces.

    Attributes
    ----------
    body1, body2 : tuple of str
        ``(model instance name, body name)`` of the two bodies (empty when unknown).
    centroids : ndarray, shape (F, 3)
        Face area centroids, world frame (m).
    areas : ndarray, shape (F,)
        Face areas (m^2).
    pressure : ndarray, shape (F,)
        Pressure at the centroids (Pa).
    normals : ndarray, shape (F, 3)
        Unit face normals (out of N, into M: the side ``force`` acts on).
    force : ndarray, shape (3,)
        ``F_Ac_W``'s force, on the body of M (N).
    """

    body1: tuple[str, str]
    body2: tuple[str, str]
    centroids: np.ndarray
    areas: np.ndarray
    pressure: np.ndarray
    normals: np.ndarray
    force: np.ndarray


def polygon_starts(poly_data) -> list[int]:
    """Positions of the vertex counts in Drake's polygon encoding (~0.1 us per polygon)."""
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
    centroids (F, 3), areas (F,), pressure (F,), normals (F, 3)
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


def _read_string(buf: bytes, offset: int) -> tuple[str, int]:
    (length,) = struct.unpack_from(">I", buf, offset)
    offset += 4
    return buf[offset : offset + length - 1].decode("utf-8", "replace"), offset + length


def parse_contact_lcm(buf: bytes, wanted=None) -> list[SurfaceFaces]:
    """Decode the hydroelastic surfaces of a serialised ``lcmt_contact_results_for_viz``.

    Parameters
    ----------
    buf : bytes
        The message as serialised by pydrake's C++ serializer (with its 8-byte fingerprint).
    wanted : callable, optional
        ``wanted(body1, body2) -> bool`` on the ``(model, body)`` name pairs; surfaces it rejects
        are skipped without decoding their arrays.

    Returns
    -------
    list of SurfaceFaces
        Point contacts in the message are skipped (read them from ``ContactResults``).
    """
    off = _FINGERPRINT + 8  # fingerprint, int64 timestamp
    (num_pp,) = struct.unpack_from(">i", buf, off)
    off += 4
    for _ in range(num_pp):
        off += 8  # timestamp
        _, off = _read_string(buf, off)
        _, off = _read_string(buf, off)
        off += 72  # contact point, force, normal
    (num_hydro,) = struct.unpack_from(">i", buf, off)
    off += 4
    keys, forces, chunks = [], [], []
    n_vertices = 0
    n_ints = 0
    for _ in range(num_hydro):
        _, off = _read_string(buf, off)  # geometry1 name
        body1, off = _read_string(buf, off)
        model1, off = _read_string(buf, off)
        off += 5  # body1_unique (int8), collision_count1 (int32)
        _, off = _read_string(buf, off)
        body2, off = _read_string(buf, off)
        model2, off = _read_string(buf, off)
        off += 5
        force = np.frombuffer(buf, ">f8", 3, off + 24).astype(float)  # after centroid_W
        off += 72
        (nq,) = struct.unpack_from(">i", buf, off)
        off += 4 + 72 * nq
        (nv,) = struct.unpack_from(">i", buf, off)
        off += 4
        v_off, p_off = off, off + 24 * nv
        off = p_off + 8 * nv
        (npd,) = struct.unpack_from(">i", buf, off)
        off += 4
        pd_off = off
        off += 4 * npd
        key1, key2 = (model1, body1), (model2, body2)
        if wanted is not None and not wanted(key1, key2):
            continue
        if nv == 0 or npd == 0:
            continue
        poly = np.frombuffer(buf, ">i4", npd, pd_off)
        starts = polygon_starts(poly)
        keys.append((key1, key2))
        forces.append(force)
        chunks.append((v_off, p_off, nv, poly, starts, n_vertices, n_ints))
        n_vertices += nv
        n_ints += npd
    if not chunks:
        return []
    # one vectorised pass over all wanted surfaces: indices shifted by each surface's vertex offset
    vertices = np.empty((n_vertices, 3))
    vertex_p = np.empty(n_vertices)
    poly_all = np.empty(n_ints, dtype=np.intp)
    starts_all = []
    for v_off, p_off, nv, poly, starts, v0, i0 in chunks:
        vertices[v0 : v0 + nv] = np.frombuffer(buf, ">f8", 3 * nv, v_off).reshape(nv, 3)
        vertex_p[v0 : v0 + nv] = np.frombuffer(buf, ">f8", nv, p_off)
        poly_all[i0 : i0 + len(poly)] = poly
        poly_all[i0 : i0 + len(poly)] += v0
        poly_all[[i0 + s for s in starts]] -= v0  # counts are not indices
        starts_all += [i0 + s for s in starts]
    centroids, areas, pressure, normals = polygon_moments(vertices, vertex_p, poly_all, starts_all)
    out = []
    f0 = 0
    for (key1, key2), force, chunk in zip(keys, forces, chunks, strict=True):
        f1 = f0 + len(chunk[4])
        out.append(SurfaceFaces(key1, key2, centroids[f0:f1], areas[f0:f1], pressure[f0:f1],
                                normals[f0:f1], force))
        f0 = f1
    return out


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
