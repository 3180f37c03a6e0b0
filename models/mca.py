"""Maximum covariance analysis for weakly paired modalities (Kroemer thesis, sections 6.2-6.3).

- :class:`MCA` (Algorithm 3): fully paired samples, ``max tr(W' X' Y W')`` by an SVD.
- :class:`MeanMCA` (uMCA, Algorithm 4): MCA on the group means; ``partial_fit`` streams the means.
- :class:`WeaklyPairedMCA` (WMCA, Algorithm 5): alternates MCA on ``X' Pi Y`` with a per-group
  linear assignment for the pairing matrix ``Pi``, under deterministic annealing
  ``Pi <- eta Pi_bar + (1 - eta) Pi`` with ``eta`` falling from 1 towards 0. As Algorithm 5
  ("while eta > 0: run alternating maximisation; reduce eta"), the ten-step schedule is
  ``eta = 1, 0.9, ..., 0.1`` and the projections are those of the last level (``eta = 0.1``);
  ``anneal_to_zero=True`` instead spaces the levels from 1 to 0 inclusive and returns the
  projections of the hard pairing (``eta = 0``).

Samples are rows (the thesis writes them as columns). Kernel versions are in
:mod:`models.kernel_mca`, the m-modality extension (section 6.3.4) in
:mod:`models.multimodal_mca`. The numerical core is functions operating on centred arrays
(:func:`mca_directions`, :func:`weakly_paired_directions`); the classes validate, centre and store.

Speed: when a modality has more dimensions than samples, the data are first expressed in an
orthonormal basis of their row space (one QR), so every SVD in the WMCA loop is of size
``min(n, d) x min(n', d')``; the learned weights are mapped back exactly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from models.persistence import load_model, save_model
from models.validation import check_array

__all__ = [
    "mca_directions",
    "annealing_schedule",
    "weakly_paired_directions",
    "check_weakly_paired",
    "MCA",
    "MeanMCA",
    "WeaklyPairedMCA",
]


# ----------------------------------------------------------------------------- numerical core
def _row_space(X: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
    """``X = Z B'`` with ``B`` orthonormal (d, r), ``r = n`` when ``d > n``; else ``(None, X)``."""
    n, d = X.shape
    if d <= n:
        return None, X
    q, r = np.linalg.qr(X.T)  # X' = Q R  ->  X = R' Q'
    return q, r.T


def _group_sums(data: np.ndarray, index: np.ndarray, n_groups: int) -> np.ndarray:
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
    qa, za = _row_space(A)
    qb, zb = _row_space(B)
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
    qx, zx = _row_space(X)
    qy, zy = _row_space(Y)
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


def _check_q(q: object, bound: int, what: str) -> int:
    if not isinstance(q, (int, np.integer)) or isinstance(q, bool) or not 1 <= q <= bound:
        raise ValueError(f"n_components must be an integer in [1, {bound}] ({what}), got {q!r}")
    return int(q)


# ----------------------------------------------------------------------------- estimators
class _LinearProjection:
    """Shared ``transform``/``save``/``load`` of the two-view linear projections."""

    _KIND = ""
    _SCHEMA = 1

    def _check_fitted(self) -> None:
        if not hasattr(self, "x_weights_"):
            raise ValueError(f"{type(self).__name__} is not fitted: call fit first")

    def transform(self, X: np.ndarray, Y: np.ndarray | None = None):
        """Project ``X`` (n, d) to (n, q); with ``Y`` (n', d') also return Y's (n', q)."""
        self._check_fitted()
        X = check_array(X, "X", shape=(None, self.x_weights_.shape[0]))
        xs = (X - self.x_mean_) @ self.x_weights_
        if Y is None:
            return xs
        Y = check_array(Y, "Y", shape=(None, self.y_weights_.shape[0]))
        return xs, (Y - self.y_mean_) @ self.y_weights_

    def _extra_arrays(self) -> dict[str, np.ndarray]:
        return {}

    def save(self, path: str) -> None:
        """Write the projection (npz + JSON, :func:`models.persistence.save_model`)."""
        self._check_fitted()
        arrays = {"x_weights": self.x_weights_, "y_weights": self.y_weights_,
                  "x_mean": self.x_mean_, "y_mean": self.y_mean_, **self._extra_arrays()}
        save_model(path, self._KIND, self._SCHEMA, arrays,
                   {"n_components": int(self.n_components)})

    @classmethod
    def load(cls, path: str):
        arrays, meta = load_model(path, cls._KIND, cls._SCHEMA)
        obj = cls(n_components=meta["n_components"])
        for k, v in arrays.items():
            setattr(obj, k + "_", v)
        return obj


class MCA(_LinearProjection):
    """Maximum covariance analysis of fully paired data (Algorithm 3).

    Parameters
    ----------
    n_components : int
        Output dimensionality q, ``q <= min(n, d, d')``.

    Attributes
    ----------
    x_weights_ : numpy.ndarray, shape (d, q)
    y_weights_ : numpy.ndarray, shape (d', q)
        Orthonormal projection matrices W and W'.
    x_mean_, y_mean_ : numpy.ndarray, shapes (d,), (d',)
    singular_values_ : numpy.ndarray, shape (q,)
        Covariances of the projected pairs (times n).
    """

    _KIND = "MCA"

    def __init__(self, n_components: int = 2) -> None:
        self.n_components = n_components

    def fit(self, X: np.ndarray, Y: np.ndarray) -> MCA:
        """Fit on paired rows ``X`` (n, d) and ``Y`` (n, d')."""
        X = check_array(X, "X", ndim=2, min_rows=1)
        Y = check_array(Y, "Y", ndim=2, min_rows=1)
        if X.shape[0] != Y.shape[0]:
            raise ValueError(f"MCA needs paired rows: X has {X.shape[0]} rows, Y has {Y.shape[0]}")
        q = _check_q(self.n_components, min(X.shape[0], X.shape[1], Y.shape[1]), "min(n, d, d')")
        self.x_mean_, self.y_mean_ = X.mean(axis=0), Y.mean(axis=0)
        self.x_weights_, self.y_weights_, self.singular_values_ = mca_directions(
            X - self.x_mean_, Y - self.y_mean_, q)
        return self

    def _extra_arrays(self) -> dict[str, np.ndarray]:
        return {"singular_values": self.singular_values_}


class MeanMCA(_LinearProjection):
    """uMCA: MCA on weakly paired groups' means (Algorithm 4), with streaming ``partial_fit``.

    The data are centred by their overall means; each group is represented by the mean of its
    centred samples in each modality, and the group means are paired. Every group weighs the same.

    Parameters
    ----------
    n_components : int
        Output dimensionality q, ``q <= min(g, d, d')`` (g groups).

    Attributes
    ----------
    x_weights_, y_weights_ : numpy.ndarray, shapes (d, q), (d', q)
    x_mean_, y_mean_ : numpy.ndarray
        Overall means of all samples seen.
    groups_ : numpy.ndarray, shape (g,)
        Group labels seen (sorted).
    x_group_means_, y_group_means_ : numpy.ndarray, shapes (g, d), (g, d')
        Running (uncentred) group means.
    x_group_counts_, y_group_counts_ : numpy.ndarray of int, shape (g,)
    pending_groups_ : numpy.ndarray
        Groups seen in one modality only (left out of the projection; ``partial_fit`` only).
    singular_values_ : numpy.ndarray, shape (q,)
    """

    _KIND = "MeanMCA"

    def __init__(self, n_components: int = 2) -> None:
        self.n_components = n_components

    def fit(self, X: np.ndarray, Y: np.ndarray, x_groups: np.ndarray,
            y_groups: np.ndarray) -> MeanMCA:
        """Fit from scratch on ``X`` (n, d), ``Y`` (n', d') with group labels (n,), (n',)."""
        check_array(X, "X", ndim=2, min_rows=1)
        check_array(Y, "Y", ndim=2, min_rows=1)
        for name in ("groups_", "x_group_means_", "x_weights_"):
            if hasattr(self, name):
                delattr(self, name)
        return self._update(X, Y, x_groups, y_groups, strict=True)

    def partial_fit(self, X: np.ndarray, Y: np.ndarray, x_groups: np.ndarray,
                    y_groups: np.ndarray) -> MeanMCA:
        """Add a batch of samples (new or known groups) and recompute the projection.

        The running means are updated exactly (``mean += (x - mean) / count`` summed over the
        batch), so the memory is O(g (d + d')) whatever the number of samples. While streaming, a
        group seen so far in one modality only is *pending* (``pending_groups_``): it is kept but
        left out of the projection until the other modality's samples arrive (``fit`` instead
        raises for such a group). Raises if fewer than ``n_components`` groups are complete.
        """
        return self._update(X, Y, x_groups, y_groups, strict=False)

    def _update(self, X: np.ndarray, Y: np.ndarray, x_groups: np.ndarray,
                y_groups: np.ndarray, strict: bool) -> MeanMCA:
        X = check_array(X, "X", ndim=2)
        Y = check_array(Y, "Y", ndim=2)
        gx, gy = np.asarray(x_groups), np.asarray(y_groups)
        if gx.shape != (X.shape[0],):
            raise ValueError(f"x_groups must have shape ({X.shape[0]},), got {gx.shape}")
        if gy.shape != (Y.shape[0],):
            raise ValueError(f"y_groups must have shape ({Y.shape[0]},), got {gy.shape}")
        if hasattr(self, "groups_"):
            dx, dy = self.x_group_means_.shape[1], self.y_group_means_.shape[1]
            if X.shape[1] != dx or Y.shape[1] != dy:
                raise ValueError(
                    f"X and Y must keep {self.x_group_means_.shape[1]} and "
                    f"{self.y_group_means_.shape[1]} columns, got {X.shape[1]} and {Y.shape[1]}")
            labels = np.union1d(self.groups_, np.union1d(gx, gy))
        else:
            labels = np.union1d(gx, gy)
        stats = {}
        for side, data, g in (("x", X, gx), ("y", Y, gy)):
            counts = np.zeros(len(labels), dtype=np.int64)
            means = np.zeros((len(labels), data.shape[1]))
            total = np.zeros(data.shape[1])
            n_total = 0
            if hasattr(self, "groups_"):
                pos = np.searchsorted(labels, self.groups_)
                counts[pos] = getattr(self, f"{side}_group_counts_")
                means[pos] = getattr(self, f"{side}_group_means_")
                n_total = int(counts.sum())
                total = getattr(self, f"{side}_mean_") * n_total
            idx = np.searchsorted(labels, g)
            batch_counts = np.bincount(idx, minlength=len(labels))
            batch_sums = _group_sums(data, idx, len(labels))
            new_counts = counts + batch_counts
            upd = new_counts > 0
            means[upd] = (means[upd] * counts[upd, None] + batch_sums[upd]) / new_counts[upd, None]
            stats[side] = (new_counts, means, (total + data.sum(axis=0)) / (n_total + len(data)))
        complete = (stats["x"][0] > 0) & (stats["y"][0] > 0)
        if strict and not np.all(complete):
            bad_x = labels[stats["y"][0] == 0]
            bad_y = labels[stats["x"][0] == 0]
            raise ValueError("every group needs samples in both modalities: groups only in X: "
                             f"{bad_x.tolist()}, groups only in Y: {bad_y.tolist()}")
        q = _check_q(self.n_components, min(int(complete.sum()), X.shape[1], Y.shape[1]),
                     "uMCA: q <= min(g, d, d') with g groups having samples in both modalities")
        self.groups_ = labels
        self.x_group_counts_, self.x_group_means_, self.x_mean_ = stats["x"]
        self.y_group_counts_, self.y_group_means_, self.y_mean_ = stats["y"]
        self.pending_groups_ = labels[~complete]
        self.x_weights_, self.y_weights_, self.singular_values_ = mca_directions(
            self.x_group_means_[complete] - self.x_mean_,
            self.y_group_means_[complete] - self.y_mean_, q)
        return self

    def _extra_arrays(self) -> dict[str, np.ndarray]:
        return {"singular_values": self.singular_values_, "groups": self.groups_,
                "x_group_means": self.x_group_means_, "y_group_means": self.y_group_means_,
                "x_group_counts": self.x_group_counts_, "y_group_counts": self.y_group_counts_}


class WeaklyPairedMCA(_LinearProjection):
    """WMCA with deterministic annealing (Algorithm 5).

    Parameters
    ----------
    n_components : int
        Output dimensionality q, ``q <= min(n, n', d, d')``.
    n_annealing_steps : int
        Number of ``eta`` levels (seed: ten, ``eta = 1, 0.9, ..., 0.1``; see
        :func:`annealing_schedule`).
    anneal_to_zero : bool
        Space the levels from 1 to 0 inclusive and return the projections of the hard pairing
        (not the seed's Algorithm 5, which stops once ``eta`` reaches 0).
    max_iter : int
        Maximum alternating rounds per annealing level.
    tol : float
        Relative objective gain under which a level stops.

    Attributes
    ----------
    x_weights_, y_weights_ : numpy.ndarray, shapes (d, q), (d', q)
    x_mean_, y_mean_ : numpy.ndarray
    x_pairs_, y_pairs_ : numpy.ndarray of int, shape (n_pairs,)
        Inferred strong pairings: row ``x_pairs_[k]`` of X with row ``y_pairs_[k]`` of Y.
    objective_ : float
        ``tr(W' X' Pi Y W')`` at the last annealing level, ``Pi = eta Pi_bar + (1 - eta) Pi_a``
        (the hard pairing's objective when ``anneal_to_zero``).
    objective_trace_ : numpy.ndarray
        The objective after every half step (step 1 and step 2) of the alternating maximisation.
    eta_trace_ : numpy.ndarray
        The annealing level of each entry of ``objective_trace_``; within a level the trace never
        decreases.
    n_iter_ : numpy.ndarray of int
        Alternating rounds per level.
    """

    _KIND = "WeaklyPairedMCA"

    def __init__(self, n_components: int = 2, n_annealing_steps: int = 10,
                 anneal_to_zero: bool = False, max_iter: int = 100, tol: float = 1e-10) -> None:
        self.n_components = n_components
        self.n_annealing_steps = n_annealing_steps
        self.anneal_to_zero = anneal_to_zero
        self.max_iter = max_iter
        self.tol = tol

    def fit(self, X: np.ndarray, Y: np.ndarray, x_groups: np.ndarray,
            y_groups: np.ndarray) -> WeaklyPairedMCA:
        """Fit on ``X`` (n, d), ``Y`` (n', d') with group labels (n,), (n',)."""
        X, Y, ix, iy, _ = check_weakly_paired(X, Y, x_groups, y_groups)
        q = _check_q(self.n_components, min(X.shape[0], Y.shape[0], X.shape[1], Y.shape[1]),
                     "WMCA: q <= min(n, n', d, d')")
        schedule = annealing_schedule(self.n_annealing_steps, bool(self.anneal_to_zero))
        self.x_mean_, self.y_mean_ = X.mean(axis=0), Y.mean(axis=0)
        res = weakly_paired_directions(X - self.x_mean_, Y - self.y_mean_, ix, iy, q, schedule,
                                       int(self.max_iter), float(self.tol))
        self.x_weights_, self.y_weights_ = res["U"], res["V"]
        self.x_pairs_, self.y_pairs_ = res["x_pairs"], res["y_pairs"]
        self.objective_ = res["objective"]
        self.objective_trace_, self.eta_trace_ = res["objective_trace"], res["eta_trace"]
        self.n_iter_ = res["n_iter"]
        return self

    def _extra_arrays(self) -> dict[str, np.ndarray]:
        return {"x_pairs": self.x_pairs_, "y_pairs": self.y_pairs_}
