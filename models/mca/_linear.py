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
:mod:`models.mca`, the m-modality extension (section 6.3.4) in
:mod:`models.mca`. The numerical core is functions operating on centred arrays
in :mod:`models.mca` (:func:`mca_directions`, :func:`weakly_paired_directions`); the classes
validate, centre and store.
"""

from __future__ import annotations

import numpy as np

from models.mca._core import (
    annealing_schedule,
    check_n_components,
    check_weakly_paired,
    group_sums,
    mca_directions,
    weakly_paired_directions,
)
from models.persistence import load_model, save_model
from models.validation import check_array

__all__ = ["MCA", "MeanMCA", "WeaklyPairedMCA"]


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
        q = check_n_components(
            self.n_components, min(X.shape[0], X.shape[1], Y.shape[1]), "min(n, d, d')"
        )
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
            batch_sums = group_sums(data, idx, len(labels))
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
        q = check_n_components(
            self.n_components, min(int(complete.sum()), X.shape[1], Y.shape[1]),
            "uMCA: q <= min(g, d, d') with g groups having samples in both modalities",
        )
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
        q = check_n_components(
            self.n_components, min(X.shape[0], Y.shape[0], X.shape[1], Y.shape[1]),
            "WMCA: q <= min(n, n', d, d')",
        )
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
