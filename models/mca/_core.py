"""Numerical core of maximum covariance analysis (Kroemer thesis, sections 6.2-6.3).

Functions on centred arrays, samples as rows, used by the estimators of :mod:`models.mca`,
:mod:`models.mca` and :mod:`models.mca`:

- :func:`mca_directions`: the top ``q`` singular directions of a cross-covariance (Algorithm 3);
- :func:`annealing_schedule`: the ``eta`` levels of Algorithm 5's deterministic annealing;
- :func:`weakly_paired_directions`: WMCA's alternating maximisation over projections and per-group
  assignments (Algorithm 5);
- :func:`check_weakly_paired`: validation of two weakly paired data sets and their group labels.

Speed: when a modality has more dimensions than samples, the data are first expressed in an
orthonormal basis of their row space (one QR), so every SVD in the WMCA loop is of size
``min(n, d) x min(n', d')``; the learned weights are mapped back exactly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from models.validation import check_array

__all__ = [
    "annealing_schedule",
    "check_n_components",
    "check_weakly_paired",
    "group_sums",
    "mca_directions",
    "row_space_basis",
    "weakly_paired_directions",
]


def row_space_basis(X: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
    """``X = Z B'`` with ``B`` orthonormal (d, r), ``r = n`` when ``d > n``; else ``(None, X)``."""
    n, d = X.shape
    if d <= n:
        return None, X
    q, r = np.linalg.qr(X.T)  # X' = Q R  ->  X = R' Q'
    return q, r.T


def group_sums(data: np.ndarray, index: np.ndarray, n_groups: int) -> np.ndarray:
    """Row sums per group, shape (n_groups, d): one (g, n) one-hot product (faster than add.at)."""
    onehot = np.zeros((n_groups, data.shape[0]))
    onehot[index, np.arange(data.shape[0])] = 1.0
    return onehot @ data


def _top_svd(c: np.ndarray, q: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Top-``q`` singular triplets of ``c`` via the eigendecomposition of the smaller Gram matrix.

    About 4x faster than ``numpy.linalg.svd`` for the 65 x 58 matrices of the WMCA loop; falls back
    to the SVD when a kept singular value is tiny (relative 1e-7), where the Gram route loses
    accuracy.
    """
    tall = c.shape[0] >= c.shape[1]
    g = c.T @ c if tall else c @ c.T
    vals, vecs = np.linalg.eigh(g)
    vals, vecs = vals[::-1][:q], vecs[:, ::-1][:, :q]
    s = np.sqrt(np.maximum(vals, 0.0))
    if s.size == 0 or s[-1] <= 1e-7 * max(s[0], 1e-300):
        u, s_full, vt = np.linalg.svd(c, full_matrices=False)
        return u[:, :q], s_full[:q], vt[:q].T
    if tall:
        return (c @ vecs) / s, s, vecs
    return vecs, s, (c.T @ vecs) / s


def _sign_fix(U: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic signs: the largest-magnitude entry of each column of ``U`` is positive."""
    idx = np.argmax(np.abs(U), axis=0)
    s = np.sign(U[idx, np.arange(U.shape[1])])
    s[s == 0] = 1.0
    return U * s, V * s


def mca_directions(
    A: np.ndarray, B: np.ndarray, q: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Top-``q`` singular directions of the cross-covariance ``A' B`` (Algorithm 3).

    Parameters
    ----------
    A : numpy.ndarray, shape (k, d)
    B : numpy.ndarray, shape (k, d')
        Rows of ``A`` and ``B`` are paired (e.g. centred samples, or group means).
    q : int
        Number of directions, ``q <= min(k, d, d')``.

    Returns
    -------
    U : numpy.ndarray, shape (d, q), orthonormal columns
    V : numpy.ndarray, shape (d', q), orthonormal columns
    s : numpy.ndarray, shape (q,)
        Singular values; ``sum(s) = tr(U' A' B V)`` is the maximised objective.
    """
    qa, za = row_space_basis(A)
    qb, zb = row_space_basis(B)
    u, s, vt = np.linalg.svd(za.T @ zb, full_matrices=False)
    U, V = u[:, :q], vt[:q].T
    if qa is not None:
        U = qa @ U
    if qb is not None:
        V = qb @ V
    U, V = _sign_fix(U, V)
    return U, V, s[:q]


def annealing_schedule(n_steps: int, anneal_to_zero: bool = False) -> np.ndarray:
    """The values of ``eta`` of WMCA's deterministic annealing, shape (n_steps,).

    Algorithm 5 starts at ``eta = 1`` and runs the alternating maximisation *while eta > 0*,
    reducing ``eta`` after each run; the seed's ten-step cooling schedule from one to zero is thus
    ``1, 0.9, ..., 0.1`` (``1 - k / n_steps``), the last run at ``eta = 1 / n_steps``. With
    ``anneal_to_zero`` the ``n_steps`` levels are evenly spaced from 1 to 0 inclusive (a final run
    on the hard pairing); a single level is then ``eta = 0`` (no annealing).

    Raises
    ------
    ValueError
        ``n_steps`` is not an integer >= 1.
    """
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise ValueError(f"n_annealing_steps must be an integer >= 1, got {n_steps!r}")
    n = int(n_steps)
    if anneal_to_zero:
        return np.linspace(1.0, 0.0, n) if n > 1 else np.array([0.0])
    return 1.0 - np.arange(n) / n


def weakly_paired_directions(
    X: np.ndarray, Y: np.ndarray, x_group_index: np.ndarray, y_group_index: np.ndarray, q: int,
    schedule: Sequence[float], max_iter: int = 100, tol: float = 1e-10,
) -> dict[str, np.ndarray]:
    """WMCA with deterministic annealing (Algorithm 5) on centred data.

    For each ``eta`` of ``schedule`` the alternating maximisation of
    ``J(W, W', Pi) = tr(W' X' Pi Y W')`` with ``Pi = eta Pi_bar + (1 - eta) Pi_a`` runs until ``J``
    stops increasing (relative gain <= ``tol``) or ``max_iter`` rounds: step 1 sets ``W, W'`` by MCA
    on ``X' Pi Y``; step 2 sets the assignment ``Pi_a`` by a linear assignment per group maximising
    the projected covariance ``(X_h W)(Y_h W')'``. ``Pi_bar`` holds ``1 / min(n_h, n'_h)`` for every
    within-group pair. Both steps maximise the same ``J`` for a fixed ``eta``, so ``J`` never
    decreases within an annealing level.

    Parameters
    ----------
    X : numpy.ndarray, shape (n, d)
    Y : numpy.ndarray, shape (n', d')
        Centred samples.
    x_group_index : numpy.ndarray of int, shape (n,)
    y_group_index : numpy.ndarray of int, shape (n',)
        Group of each sample, in ``0 .. g-1``; every group occurs in both.
    q : int
    schedule : sequence of float
        Values of ``eta`` (:func:`annealing_schedule`); the projections returned are those of the
        last level's ``Pi = eta Pi_bar + (1 - eta) Pi_a``.
    max_iter : int
        Maximum alternating rounds per level.
    tol : float
        Relative objective gain under which a level stops.

    Returns
    -------
    dict with ``U`` (d, q), ``V`` (d', q), ``x_pairs`` and ``y_pairs`` (the final assignment
    ``Pi_a``, sample indices), ``objective`` (``J`` of ``U, V`` at the last level; the true
    objective when the schedule ends at ``eta = 0``), ``objective_trace`` and
    ``eta_trace`` (J after every half step, and the level it belongs to), ``n_iter`` per level.
    """
    qx, zx = row_space_basis(X)
    qy, zy = row_space_basis(Y)
    g = int(x_group_index.max()) + 1
    xs = [np.flatnonzero(x_group_index == h) for h in range(g)]
    ys = [np.flatnonzero(y_group_index == h) for h in range(g)]
    # Pi_bar part: X' Pi_bar Y = sum_h (1 / min(n_h, n'_h)) (sum_i x_hi)(sum_j y_hj)'.
    sx = np.vstack([zx[i].sum(axis=0) for i in xs])
    sy = np.vstack([zy[j].sum(axis=0) for j in ys])
    w = 1.0 / np.array([min(len(i), len(j)) for i, j in zip(xs, ys, strict=True)])
    c_bar = (sx * w[:, None]).T @ sy
    rows = np.zeros(0, dtype=int)
    cols = np.zeros(0, dtype=int)
    c_assign = np.zeros_like(c_bar)
    trace, etas, n_iter = [], [], []

    def objective(c: np.ndarray, u: np.ndarray, v: np.ndarray) -> float:
        return float(np.einsum("ij,ij->", u, c @ v))

    u = v = None
    for eta in schedule:
        eta = float(eta)
        it = 0
        prev = -np.inf
        while it < max_iter:
            it += 1
            # Step 1: W, W' by MCA on X' Pi Y.
            c = eta * c_bar + (1.0 - eta) * c_assign
            u, s, v = _top_svd(c, q)
            trace.append(float(s.sum()))
            etas.append(eta)
            # Step 2: per-group linear assignment on the projected covariance.
            px, py = zx @ u, zy @ v
            r_list, c_list = [], []
            for i, j in zip(xs, ys, strict=True):
                ri, ci = linear_sum_assignment(px[i] @ py[j].T, maximize=True)
                r_list.append(i[ri])
                c_list.append(j[ci])
            rows, cols = np.concatenate(r_list), np.concatenate(c_list)
            c_assign = zx[rows].T @ zy[cols]
            j_val = objective(eta * c_bar + (1.0 - eta) * c_assign, u, v)
            trace.append(j_val)
            etas.append(eta)
            if j_val - prev <= tol * max(abs(j_val), 1e-300):
                break
            prev = j_val
        n_iter.append(it)
    eta_last = float(schedule[-1])
    c_last = eta_last * c_bar + (1.0 - eta_last) * (zx[rows].T @ zy[cols])
    u, s, v = _top_svd(c_last, q)  # final W: step 1 on the last level's pairing
    U = u if qx is None else qx @ u
    V = v if qy is None else qy @ v
    U, V = _sign_fix(U, V)
    return {"U": U, "V": V, "x_pairs": rows, "y_pairs": cols, "objective": float(s.sum()),
            "objective_trace": np.array(trace), "eta_trace": np.array(etas),
            "n_iter": np.array(n_iter)}


# ----------------------------------------------------------------------------- input checks
def check_weakly_paired(
    X: object, Y: object, x_groups: object, y_groups: object
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Validate weakly paired data; return ``X, Y, x_index, y_index, labels``.

    ``labels`` are the sorted distinct group labels and ``x_index``/``y_index`` the position of each
    sample's group in ``labels``.

    Raises
    ------
    ValueError
        NaN or infinite values, wrong shapes, group label arrays of the wrong length, or a group
        that has samples in one modality only.
    """
    X = check_array(X, "X", ndim=2, min_rows=1)
    Y = check_array(Y, "Y", ndim=2, min_rows=1)
    gx = np.asarray(x_groups)
    gy = np.asarray(y_groups)
    if gx.shape != (X.shape[0],):
        raise ValueError(f"x_groups must have shape ({X.shape[0]},) (one label per row of X), "
                         f"got {gx.shape}")
    if gy.shape != (Y.shape[0],):
        raise ValueError(f"y_groups must have shape ({Y.shape[0]},) (one label per row of Y), "
                         f"got {gy.shape}")
    ux, uy = np.unique(gx), np.unique(gy)
    only_x = np.setdiff1d(ux, uy)
    only_y = np.setdiff1d(uy, ux)
    if len(only_x) or len(only_y):
        raise ValueError(
            "every group needs samples in both modalities: groups only in X: "
            f"{only_x.tolist()}, groups only in Y: {only_y.tolist()}"
        )
    return X, Y, np.searchsorted(ux, gx), np.searchsorted(ux, gy), ux


def check_n_components(q: object, bound: int, what: str) -> int:
    if not isinstance(q, (int, np.integer)) or isinstance(q, bool) or not 1 <= q <= bound:
        raise ValueError(f"n_components must be an integer in [1, {bound}] ({what}), got {q!r}")
    return int(q)
