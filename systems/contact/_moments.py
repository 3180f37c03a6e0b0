"""Weighted moments of contact faces and their pooling into one distribution per body pair (numba).

Both extraction paths of :class:`systems.contact.ContactDistributions` reduce each
contact surface (or point contact) to one *surface row* of :data:`ROW_SIZE` numbers::

    [n_points, area_m2, weight_N, normal_force_N, mean (3), cov (3x3 row-major)]

- ``weight = sum_f w_f`` with ``w_f = max(p_f, 0) A_f`` (pressure at the face centroid x face area);
  ``mean`` and ``cov`` are the ``w``-weighted moments of the face centroids (world frame), or the
  equally weighted moments when every ``w_f`` is 0 (a surface whose pressure is not yet positive).
- A point contact is a row with one point, area 0 and weight = normal force.

:func:`pool_surface_rows` then merges the rows of each pair (a bit mask per row says which pairs it
belongs to) with the parallel-axis rule and expresses the result in the pair's frame, giving the
15-vector ``[active, normal_force_N, area_m2, mean (3), cov (3x3)]`` of ``docs/ports.md``. Pooling
rows is exact: it equals the moments of all the pooled faces at once (to rounding), including the
equal-weight fallback when every pooled weight is 0.

The functions are compiled with numba (``cache=True``: compiled once, then loaded from
``__pycache__``), so that a contact-distribution evaluation is a handful of Python calls instead
of a long sequence of small numpy calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ROW_SIZE", "pool_surface_rows", "weighted_row"]

ROW_SIZE = 16
MAX_PAIRS = 62  # one bit per pair in an int64 mask


@njit(cache=True)
def weighted_row(centroids, weights, area, normal_force, row):
    """Fill ``row`` (16) with the moments of one surface's faces.

    Parameters
    ----------
    centroids : ndarray, shape (F, 3)
        Face centroids, world frame (m); only the first ``F = len(weights)`` rows are read.
    weights : ndarray, shape (F,)
        Non-negative face weights ``max(p_f, 0) A_f`` (N).
    area : float
        Total face area (m^2).
    normal_force : float
        The surface's normal force (N).
    row : ndarray, shape (16,)
        Output surface row (see the module docstring); all zeros when ``F == 0``.

    Examples
    --------
    Two faces 2 cm apart along x, the second carrying three times the weight:

    >>> import numpy as np
    >>> from systems.contact import ROW_SIZE, weighted_row
    >>> row = np.empty(ROW_SIZE)
    >>> weighted_row(np.array([[0.0, 0, 0], [0.02, 0, 0]]), np.array([1.0, 3.0]), 4e-4, 4.0, row)
    >>> row[:5]  # points, area (m^2), weight (N), normal force (N), mean x (m)
    array([2.    , 0.0004, 4.    , 4.    , 0.015 ])
    """
    row[:] = 0.0
    n = weights.shape[0]
    if n == 0:
        return
    total = 0.0
    for f in range(n):
        total += weights[f]
    mx = my = mz = 0.0
    for f in range(n):
        w = weights[f] / total if total > 0.0 else 1.0 / n
        mx += w * centroids[f, 0]
        my += w * centroids[f, 1]
        mz += w * centroids[f, 2]
    sxx = sxy = sxz = syy = syz = szz = 0.0
    for f in range(n):
        w = weights[f] / total if total > 0.0 else 1.0 / n
        dx = centroids[f, 0] - mx
        dy = centroids[f, 1] - my
        dz = centroids[f, 2] - mz
        sxx += w * dx * dx
        sxy += w * dx * dy
        sxz += w * dx * dz
        syy += w * dy * dy
        syz += w * dy * dz
        szz += w * dz * dz
    row[0] = n
    row[1] = area
    row[2] = total
    row[3] = normal_force
    row[4] = mx
    row[5] = my
    row[6] = mz
    row[7] = sxx
    row[8] = sxy
    row[9] = sxz
    row[10] = sxy
    row[11] = syy
    row[12] = syz
    row[13] = sxz
    row[14] = syz
    row[15] = szz


@njit(cache=True)
def pool_surface_rows(rows, masks, X_WF):
    """Pool the surface rows of each pair and express them in the pair's frame.

    Parameters
    ----------
    rows : ndarray, shape (S, 16)
        Surface rows (rows with ``n_points == 0`` are ignored).
    masks : ndarray of int64, shape (S,)
        Bit ``k`` set when row ``s`` belongs to pair ``k``.
    X_WF : ndarray, shape (K, 4, 4)
        Homogeneous pose of each pair's frame in the world (identity for the world frame; m).

    Returns
    -------
    ndarray, shape (K, 15)
        One 15-vector per pair, all zeros for a pair without contact.

    Examples
    --------
    Two single-point rows of pair 0 (weights 1 N and 3 N), none of pair 1:

    >>> import numpy as np
    >>> from systems.contact import ROW_SIZE, pool_surface_rows
    >>> rows = np.zeros((2, ROW_SIZE))
    >>> rows[:, 0], rows[:, 2], rows[:, 3] = 1.0, [1.0, 3.0], [1.0, 3.0]
    >>> rows[1, 4] = 0.02
    >>> out = pool_surface_rows(rows, np.array([1, 1]), np.tile(np.eye(4), (2, 1, 1)))
    >>> out[0, :4]  # active, normal force (N), area (m^2), mean x (m)
    array([1.   , 4.   , 0.   , 0.015])
    >>> print(f"cov xx {out[0, 6]:.2e} m^2; pair 1 active: {bool(out[1, 0])}")
    cov xx 7.50e-05 m^2; pair 1 active: False
    """
    n_pairs = X_WF.shape[0]
    out = np.zeros((n_pairs, 15))
    mean = np.empty(3)
    cov = np.empty((3, 3))
    d = np.empty(3)
    for k in range(n_pairs):
        bit = np.int64(1) << k
        weight = 0.0
        points = 0.0
        for s in range(rows.shape[0]):
            if masks[s] & bit and rows[s, 0] > 0:
                weight += rows[s, 2]
                points += rows[s, 0]
        if points == 0.0:
            continue
        force = 0.0
        area = 0.0
        mean[:] = 0.0
        for s in range(rows.shape[0]):
            if masks[s] & bit and rows[s, 0] > 0:
                share = rows[s, 2] / weight if weight > 0.0 else rows[s, 0] / points
                mean += share * rows[s, 4:7]
                force += rows[s, 3]
                area += rows[s, 1]
        cov[:, :] = 0.0
        for s in range(rows.shape[0]):
            if masks[s] & bit and rows[s, 0] > 0:
                share = rows[s, 2] / weight if weight > 0.0 else rows[s, 0] / points
                d[:] = rows[s, 4:7] - mean
                for i in range(3):
                    for j in range(3):
                        cov[i, j] += share * (rows[s, 7 + 3 * i + j] + d[i] * d[j])
        R = X_WF[k, :3, :3]
        d[:] = mean - X_WF[k, :3, 3]
        out[k, 0] = 1.0
        out[k, 1] = force
        out[k, 2] = area
        for i in range(3):  # mean_F = R' (mean - p)
            out[k, 3 + i] = R[0, i] * d[0] + R[1, i] * d[1] + R[2, i] * d[2]
        for i in range(3):  # cov_F = R' cov R, symmetrised
            for j in range(i, 3):
                c = 0.0
                for a in range(3):
                    for b in range(3):
                        c += R[a, i] * cov[a, b] * R[b, j]
                out[k, 6 + 3 * i + j] = c
                out[k, 6 + 3 * j + i] = c
    return out
