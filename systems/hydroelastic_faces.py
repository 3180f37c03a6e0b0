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
    "scan_contact_lcm",
    "sequential_polygon_moments",
    "surface_face_moments",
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


def sequential_polygon_moments(
    X: np.ndarray, counts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Moments of convex planar polygons that own consecutive vertices (Drake's contact surfaces).

    Drake's ``PolyMeshBuilder`` gives every contact polygon its own vertices, in order: polygon
    ``f`` is vertices ``o_f .. o_f + counts[f] - 1`` with ``o_f = sum(counts[:f])``. The fan
    triangles ``(o_f, k, next(k))`` (``next`` cyclic within the polygon) then need no index
    arithmetic per triangle: the first and last vertex give zero-area triangles, all others the
    fan of :func:`polygon_moments`. Rows, not columns, hold the coordinates so that every numpy
    operation runs on contiguous memory (a handful of ~0.5 us operations for ~200 vertices).

    Parameters
    ----------
    X : ndarray, shape (4, V)
        Vertex positions (rows 0-2) and a field linear on each polygon (row 3), C-contiguous.
    counts : ndarray of int, shape (F,)
        Vertices per polygon (>= 3), ``sum(counts) == V``.

    Returns
    -------
    centroids : ndarray, shape (F, 3)
        Area centroids (a transposed view).
    areas : ndarray, shape (F,)
    field : ndarray, shape (F,)
        The field at the centroids.
    area_vectors : ndarray, shape (F, 3)
        ``sum_t (b - a) x (c - a)`` over the fan: ``2 A_f n_f`` (unit normal ``n_f``).
    """
    F = len(counts)
    V = X.shape[1]
    first = np.zeros(F, dtype=np.intp)
    np.cumsum(counts[:-1], out=first[1:])
    owner = np.repeat(first, counts)
    nxt = np.arange(1, V + 1)
    nxt[first + counts - 1] = first
    Xo = X.take(owner, axis=1)
    Xn = X.take(nxt, axis=1)
    e1 = X[:3] - Xo[:3]
    e2 = Xn[:3] - Xo[:3]
    rows = np.empty((8, V))
    rows[5:] = e1.take(_CYCLE_1, axis=0) * e2.take(_CYCLE_2, axis=0)
    rows[5:] -= e1.take(_CYCLE_2, axis=0) * e2.take(_CYCLE_1, axis=0)
    cross = rows[5:]
    double_area = np.sqrt((cross * cross).sum(axis=0))
    rows[0] = double_area
    # triangle area x (sum of its 3 vertices) / 3 = area x centroid (and x mean field value)
    Xo += X
    Xo += Xn
    np.multiply(Xo, double_area * (1.0 / 6.0), out=rows[1:5])
    sums = np.add.reduceat(rows, first, axis=1)
    areas = 0.5 * sums[0]
    moments = sums[1:5] / np.where(areas > 0, areas, 1.0)
    return moments[:3].T, areas, moments[3], sums[5:].T


_CYCLE_1 = np.array([1, 2, 0])
_CYCLE_2 = np.array([2, 0, 1])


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
    chunks = scan_contact_lcm(buf, wanted)
    if not chunks:
        return []
    centroids, areas, pressure, area_vectors, counts = surface_face_moments(buf, chunks)
    norm = np.sqrt(np.einsum("ij,ij->i", area_vectors, area_vectors))
    normals = area_vectors / np.where(norm > 0, norm, 1.0)[:, None]
    out = []
    f0 = 0
    for chunk, n in zip(chunks, counts, strict=True):
        f1 = f0 + n
        force = np.frombuffer(buf, ">f8", 3, chunk[2]).astype(float)
        out.append(SurfaceFaces(chunk[0], chunk[1], centroids[f0:f1], areas[f0:f1],
                                pressure[f0:f1], normals[f0:f1], force))
        f0 = f1
    return out


_INT = struct.Struct(">i")


def scan_contact_lcm(buf: bytes, wanted=None, cache: dict | None = None) -> list[tuple]:
    """Locate the hydroelastic surfaces of a serialised ``lcmt_contact_results_for_viz``.

    Only the lengths are read; a surface's six name strings are decoded once per distinct
    geometry pair when ``cache`` (a dict kept by the caller) is given.

    Parameters
    ----------
    buf : bytes
        The serialised message (with its 8-byte fingerprint).
    wanted : callable, optional
        ``wanted(body1, body2) -> bool`` on ``(model, body)`` name pairs.
    cache : dict, optional
        Raw name bytes -> ``(body1, body2, accepted)``, filled on the way.

    Returns
    -------
    list of tuple
        ``(body1, body2, force_offset, vertex_offset, n_vertices, poly_offset, n_poly_ints)`` of
        each accepted, non-empty surface (byte offsets into ``buf``).
    """
    unpack = _INT.unpack_from
    off = _FINGERPRINT + 8  # fingerprint, int64 timestamp
    (num_pp,) = unpack(buf, off)
    off += 4
    for _ in range(num_pp):
        off += 8
        off += 4 + unpack(buf, off)[0]
        off += 4 + unpack(buf, off)[0]
        off += 72
    (num_hydro,) = unpack(buf, off)
    off += 4
    out = []
    for _ in range(num_hydro):
        start = off
        off += 4 + unpack(buf, off)[0]
        off += 4 + unpack(buf, off)[0]
        off += 4 + unpack(buf, off)[0]
        off += 5  # body1_unique (int8), collision_count1 (int32)
        off += 4 + unpack(buf, off)[0]
        off += 4 + unpack(buf, off)[0]
        off += 4 + unpack(buf, off)[0]
        off += 5
        names = buf[start:off]
        entry = cache.get(names) if cache is not None else None
        if entry is None:
            o = start
            _, o = _read_string(buf, o)
            body1, o = _read_string(buf, o)
            model1, o = _read_string(buf, o)
            _, o = _read_string(buf, o + 5)
            body2, o = _read_string(buf, o)
            model2, o = _read_string(buf, o)
            key1, key2 = (model1, body1), (model2, body2)
            entry = (key1, key2, wanted is None or bool(wanted(key1, key2)))
            if cache is not None:
                cache[names] = entry
        force_off = off + 24  # after centroid_W
        off += 72
        off += 4 + 72 * unpack(buf, off)[0]  # quadrature points
        (nv,) = unpack(buf, off)
        off += 4
        v_off = off
        off += 32 * nv  # positions (3 doubles) then pressure (1 double) per vertex
        (npd,) = unpack(buf, off)
        off += 4
        if entry[2] and nv and npd:
            out.append((entry[0], entry[1], force_off, v_off, nv, off, npd))
        off += 4 * npd
    return out


def _sequential_counts(pd: list, n_vertices: int) -> tuple[list, bool] | None:
    """Vertex counts of Drake's polygon encoding if every polygon owns consecutive vertices.

    Drake's ``PolyMeshBuilder`` gives polygon ``f`` the vertices ``o_f .. o_f + n_f - 1``, listed
    in increasing order, or all in decreasing order when the surface's winding is reversed (its
    normals flipped). Checks the first and last index of each polygon against the running vertex
    count, one winding for the whole surface, and that all ``n_vertices`` are used. Returns
    ``(counts, reversed)``, or ``None`` for any other layout (e.g. triangles sharing vertices).
    """
    counts = []
    i = 0
    v = 0
    n = len(pd)
    if n < 4 or n < pd[0] + 1:
        return None
    backwards = pd[1] != 0
    while i < n:
        c = pd[i]
        if c < 3 or i + c >= n:
            return None
        lo, hi = (pd[i + c], pd[i + 1]) if backwards else (pd[i + 1], pd[i + c])
        if lo != v or hi != v + c - 1:
            return None
        counts.append(c)
        v += c
        i += c + 1
    return (counts, backwards) if v == n_vertices else None


def surface_face_moments(buf: bytes, chunks: list[tuple], fast: bool = True) -> tuple:
    """Face moments of the surfaces located by :func:`scan_contact_lcm`, in one batch.

    ``fast`` (default) uses :func:`sequential_polygon_moments` when every surface has Drake's
    one-block-per-polygon vertex layout; ``False`` forces the general fan of
    :func:`polygon_moments` (same numbers to rounding; for benchmarks and tests).

    Returns
    -------
    centroids : ndarray, shape (F, 3)
        Face area centroids, world frame (m), all surfaces concatenated.
    areas : ndarray, shape (F,)
        Face areas (m^2).
    pressure : ndarray, shape (F,)
        Pressure at the centroids (Pa).
    area_vectors : ndarray, shape (F, 3)
        Twice the area times the unit normal of each face (m^2).
    face_counts : list of int
        Faces per surface (to split the arrays).
    """
    n_vertices = sum(c[4] for c in chunks)
    X = np.empty((4, n_vertices))
    polys, face_counts, all_counts, backwards = [], [], [], []
    sequential = fast
    v0 = 0
    for chunk in chunks:
        v_off, nv, pd_off, npd = chunk[3:7]
        X[:3, v0 : v0 + nv] = np.frombuffer(buf, ">f8", 3 * nv, v_off).reshape(nv, 3).T
        X[3, v0 : v0 + nv] = np.frombuffer(buf, ">f8", nv, v_off + 24 * nv)
        poly = np.frombuffer(buf, ">i4", npd, pd_off)
        layout = _sequential_counts(poly.tolist(), nv) if sequential else None
        if layout is None:
            sequential = False
            face_counts.append(len(polygon_starts(poly)))
        else:
            all_counts += layout[0]
            face_counts.append(len(layout[0]))
            backwards.append(layout[1])
        polys.append((poly, v0))
        v0 += nv
    if sequential:
        centroids, areas, pressure, area_vectors = sequential_polygon_moments(
            X, np.array(all_counts, dtype=np.intp)
        )
        if any(backwards):  # the fan ran forwards: flip the reversed surfaces' area vectors
            area_vectors = area_vectors.copy()
            f0 = 0
            for nf, flip in zip(face_counts, backwards, strict=True):
                if flip:
                    area_vectors[f0 : f0 + nf] *= -1.0
                f0 += nf
        return centroids, areas, pressure, area_vectors, face_counts
    # general layout: vertex indices shifted by each surface's vertex offset
    poly_all = np.concatenate([poly.astype(np.intp) for poly, _ in polys])
    starts_all = []
    i0 = 0
    for poly, v0 in polys:
        S = np.asarray(polygon_starts(poly), dtype=np.intp) + i0
        poly_all[i0 : i0 + len(poly)] += v0
        poly_all[S] -= v0  # counts are not indices
        starts_all.append(S)
        i0 += len(poly)
    centroids, areas, pressure, normals = polygon_moments(
        X[:3].T, X[3], poly_all, np.concatenate(starts_all)
    )
    return centroids, areas, pressure, normals * (2.0 * areas)[:, None], face_counts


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
