"""Surface rows decoded from Drake's serialised ``lcmt_contact_results_for_viz`` message (numba).

pydrake has no bulk accessor for the faces of a ``ContactSurface`` (three pybind calls per face).
Drake's C++ ``ContactResultsToLcmSystem`` however copies every hydroelastic surface (vertices,
per-vertex pressure, polygon index data, total spatial force) into one LCM message, which pydrake's
C++ serializer turns into one ``bytes`` object. :func:`message_surface_rows` walks those bytes
once, compiled: for each surface it finds the two bodies by their ``(model, body)`` names, skips
surfaces of no configured pair, fan-triangulates the polygons (area centroid, area, pressure at the
centroid -- exact for Drake's pressure field, linear on each planar polygon -- and area vector) and
reduces them to a surface row of :mod:`systems.contact`.

Message layout (LCM big-endian encoding, after the 8-byte fingerprint): ``int64 timestamp``,
``int32 num_point_pair_contacts`` and the point pairs (``int64``, two strings, 9 doubles), then
``int32 num_hydroelastic_contacts`` and per surface: six strings and two ``(int8, int32)`` pairs
(geometry, body and model name of each side), ``centroid_W``, ``force_C_W``, ``moment_C_W``
(3 doubles each), the quadrature points (``int32`` count, 9 doubles each), ``int32 num_vertices``,
the vertex positions (3 doubles each) and pressures (1 double each), ``int32 poly_data_int_count``
and the polygons as ``[count, v_0, ..., v_count-1, count, ...]``. A string is an ``int32`` length
(with its terminating NUL), then its bytes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from systems.contact._moments import ROW_SIZE, weighted_row

__all__ = ["body_name_table", "message_surface_rows"]

_FINGERPRINT = 8


def body_name_table(keys) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Encode ``(model instance name, body name)`` pairs for :func:`message_surface_rows`.

    Parameters
    ----------
    keys : sequence of (str, str)
        One key per body, in body-index order.

    Returns
    -------
    model_chars, model_start, body_chars, body_start : ndarray
        UTF-8 bytes of all model (body) names, concatenated (uint8), and the start of each name,
        shape (B + 1,) int64 (name ``j`` is ``chars[start[j]:start[j + 1]]``).
    """
    tables = []
    for side in (0, 1):
        names = [key[side].encode("utf-8") for key in keys]
        start = np.zeros(len(names) + 1, dtype=np.int64)
        np.cumsum([len(n) for n in names], out=start[1:])
        tables += [np.frombuffer(b"".join(names) or b"\0", dtype=np.uint8).copy(), start]
    return tables[0], tables[1], tables[2], tables[3]


@njit(cache=True)
def _int32(b, o):
    if o + 4 > b.shape[0]:
        raise ValueError("contact_results_lcm: the message is truncated")
    v = (np.int64(b[o]) << 24) | (np.int64(b[o + 1]) << 16) | (np.int64(b[o + 2]) << 8)
    v |= np.int64(b[o + 3])
    return v - ((v >> 31) << 32)


_M32 = np.uint64(0x00000000FFFFFFFF)
_M16 = np.uint64(0x0000FFFF0000FFFF)
_M8 = np.uint64(0x00FF00FF00FF00FF)
_N16 = np.uint32(0x0000FFFF)
_N8 = np.uint32(0x00FF00FF)


@njit(cache=True)
def _float64s(b, o, n):
    """``n`` big-endian doubles at byte ``o``, as a new array (byte swaps compile to ``bswap``)."""
    if o + 8 * n > b.shape[0]:
        raise ValueError("contact_results_lcm: the message is truncated")
    src = b[o : o + 8 * n].view(np.uint64)
    out = np.empty(n)
    u = out.view(np.uint64)
    for i in range(n):
        x = src[i]
        x = ((x & _M32) << np.uint64(32)) | ((x >> np.uint64(32)) & _M32)
        x = ((x & _M16) << np.uint64(16)) | ((x >> np.uint64(16)) & _M16)
        u[i] = ((x & _M8) << np.uint64(8)) | ((x >> np.uint64(8)) & _M8)
    return out


@njit(cache=True)
def _int32s(b, o, n):
    """``n`` big-endian int32 at byte ``o``, as a new int32 array."""
    if o + 4 * n > b.shape[0]:
        raise ValueError("contact_results_lcm: the message is truncated")
    src = b[o : o + 4 * n].view(np.uint32)
    out = np.empty(n, dtype=np.int32)
    u = out.view(np.uint32)
    for i in range(n):
        x = src[i]
        x = ((x & _N16) << np.uint32(16)) | ((x >> np.uint32(16)) & _N16)
        u[i] = ((x & _N8) << np.uint32(8)) | ((x >> np.uint32(8)) & _N8)
    return out


@njit(cache=True)
def _skip_string(b, o):
    n = _int32(b, o)
    if n < 0:
        raise ValueError("contact_results_lcm: negative string length")
    return o + 4 + n


@njit(cache=True)
def _same_bytes(b, o, n, chars, start, j):
    if start[j + 1] - start[j] != n:
        return False
    c0 = start[j]
    for k in range(n):
        if b[o + k] != chars[c0 + k]:
            return False
    return True


@njit(cache=True)
def _find_body(b, o, model_chars, model_start, body_chars, body_start):
    """Index of the body whose (body, model) name strings start at byte ``o``; -1 if unknown."""
    nb = _int32(b, o) - 1  # body name, without its NUL
    o_model = o + 4 + nb + 1
    nm = _int32(b, o_model) - 1
    for j in range(model_start.shape[0] - 1):
        if _same_bytes(b, o + 4, nb, body_chars, body_start, j) and _same_bytes(
            b, o_model + 4, nm, model_chars, model_start, j
        ):
            return j
    return -1


@njit(cache=True)
def _polygon_faces(pd, P, pressure, centroids, weights, area_vector):
    """Fan-triangulate the polygons; fill centroids (F, 3) and weights (F,); return (F, area).

    ``area_vector`` (3) receives ``sum_f max(p_f, 0) sum_t (v1 - v0) x (v2 - v0)``, the direction
    of the surface's pressure-weighted mean normal.
    """
    nv = P.shape[0]
    npd = pd.shape[0]
    area_vector[:] = 0.0
    total_area = 0.0
    f = 0
    i = 0
    while i < npd:
        c = pd[i]
        if c < 3 or i + c >= npd:
            raise ValueError("contact_results_lcm: malformed polygon data")
        a = pd[i + 1]
        prev = pd[i + 2]
        if a < 0 or a >= nv or prev < 0 or prev >= nv:
            raise ValueError("contact_results_lcm: polygon vertex index out of range")
        A = 0.0
        cx = cy = cz = 0.0
        pA = 0.0
        nx = ny = nz = 0.0
        for k in range(3, c + 1):
            nxt = pd[i + k]
            if nxt < 0 or nxt >= nv:
                raise ValueError("contact_results_lcm: polygon vertex index out of range")
            e1x = P[prev, 0] - P[a, 0]
            e1y = P[prev, 1] - P[a, 1]
            e1z = P[prev, 2] - P[a, 2]
            e2x = P[nxt, 0] - P[a, 0]
            e2y = P[nxt, 1] - P[a, 1]
            e2z = P[nxt, 2] - P[a, 2]
            qx = e1y * e2z - e1z * e2y
            qy = e1z * e2x - e1x * e2z
            qz = e1x * e2y - e1y * e2x
            t = 0.5 * np.sqrt(qx * qx + qy * qy + qz * qz)
            A += t
            t3 = t / 3.0
            cx += t3 * (P[a, 0] + P[prev, 0] + P[nxt, 0])
            cy += t3 * (P[a, 1] + P[prev, 1] + P[nxt, 1])
            cz += t3 * (P[a, 2] + P[prev, 2] + P[nxt, 2])
            pA += t3 * (pressure[a] + pressure[prev] + pressure[nxt])
            nx += qx
            ny += qy
            nz += qz
            prev = nxt
        if A > 0.0:
            centroids[f, 0] = cx / A
            centroids[f, 1] = cy / A
            centroids[f, 2] = cz / A
            p_pos = max(pA / A, 0.0)
        else:  # degenerate polygon: its vertices' mean, no weight
            centroids[f, :] = 0.0
            for k in range(1, c + 1):
                centroids[f, :] += P[pd[i + k]] / c
            p_pos = 0.0
        weights[f] = p_pos * A
        area_vector[0] += p_pos * nx
        area_vector[1] += p_pos * ny
        area_vector[2] += p_pos * nz
        total_area += A
        f += 1
        i += c + 1
    return f, total_area


@njit(cache=True)
def _surface_row(b, force_off, v_off, nv, pd_off, npd, row):
    X = _float64s(b, v_off, 4 * nv)  # positions (3 per vertex), then pressures
    P = X[: 3 * nv].reshape(nv, 3)
    pressure = X[3 * nv :]
    force = _float64s(b, force_off, 3)
    pd = _int32s(b, pd_off, npd)
    max_faces = npd // 4 + 1
    centroids = np.empty((max_faces, 3))
    weights = np.empty(max_faces)
    n = np.empty(3)
    nf, area = _polygon_faces(pd, P, pressure, centroids, weights, n)
    norm = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    fn = (force[0] * n[0] + force[1] * n[1] + force[2] * n[2]) / norm if norm > 0.0 else 0.0
    weighted_row(centroids[:nf], weights[:nf], area, fn, row)


@njit(cache=True)
def message_surface_rows(b, model_chars, model_start, body_chars, body_start, pair_masks):
    """Surface rows of the hydroelastic surfaces of the configured pairs, from the message bytes.

    Parameters
    ----------
    b : ndarray of uint8, shape (L,)
        The serialised message (with its fingerprint), e.g. ``np.frombuffer(bytes, np.uint8)``.
    model_chars, model_start, body_chars, body_start : ndarray
        The plant's body names, from :func:`body_name_table` (body ``j`` = plant body index ``j``).
    pair_masks : ndarray of int64, shape (B, B)
        ``pair_masks[i, j]``: bit ``k`` set when a contact between bodies ``i`` and ``j`` belongs to
        pair ``k`` (symmetric).

    Returns
    -------
    rows : ndarray, shape (S, 16)
        One surface row per hydroelastic surface of the message (zeros where skipped).
    masks : ndarray of int64, shape (S,)
        The pairs of each row (0 where skipped: unknown bodies, no pair, no faces).
    active : int
        The bitwise or of ``masks``: the pairs in contact.
    n_point_pairs : int
        Point contacts in the message (read them from ``ContactResults``).

    Raises
    ------
    ValueError
        When the message is truncated or its polygon data is malformed.
    """
    off = _FINGERPRINT + 8
    n_pp = _int32(b, off)
    off += 4
    for _ in range(n_pp):
        off = _skip_string(b, off + 8)
        off = _skip_string(b, off)
        off += 72
    n_h = _int32(b, off)
    off += 4
    rows = np.zeros((max(n_h, 0), ROW_SIZE))
    masks = np.zeros(max(n_h, 0), dtype=np.int64)
    active = np.int64(0)
    for s in range(n_h):
        body1 = _skip_string(b, off)  # after geometry1_name: body1_name, model1_name
        i1 = _find_body(b, body1, model_chars, model_start, body_chars, body_start)
        off = _skip_string(b, _skip_string(b, body1)) + 5
        body2 = _skip_string(b, off)
        i2 = _find_body(b, body2, model_chars, model_start, body_chars, body_start)
        off = _skip_string(b, _skip_string(b, body2)) + 5
        force_off = off + 24  # after centroid_W
        off += 72
        off += 4 + 72 * _int32(b, off)  # quadrature points
        nv = _int32(b, off)
        off += 4
        v_off = off
        off += 32 * nv
        npd = _int32(b, off)
        off += 4
        pd_off = off
        off += 4 * npd
        if off > b.shape[0]:
            raise ValueError("contact_results_lcm: the message is truncated")
        if i1 < 0 or i2 < 0 or nv <= 0 or npd <= 0:
            continue
        mask = pair_masks[i1, i2]
        if mask == 0:
            continue
        masks[s] = mask
        active |= mask
        _surface_row(b, force_off, v_off, nv, pd_off, npd, rows[s])
    return rows, masks, active, n_pp
