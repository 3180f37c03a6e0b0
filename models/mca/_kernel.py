"""Kernel MCA, uMCA and WMCA (Kroemer thesis, section 6.3.3).

The kernelised objective is ``max tr(A' K Pi K' A')`` subject to ``A' K A = I`` and
``A'' K' A' = I`` (eq. 6.3), with ``K``, ``K'`` the centred kernel matrices. Writing
``K = E S E'`` (eigendecomposition, eigenvalues below ``eig_tol * max`` dropped) and
``Z = E S^(1/2)`` (so ``Z Z' = K``: the empirical kernel map), ``B = S^(1/2) E' A`` is orthonormal
and the objective becomes ``tr(B' Z' Pi Z' B')``: exactly the linear problem on ``Z``. So this
module solves the generalised eigenproblem (6.4) *exactly* by running the linear MCA / uMCA / WMCA
core on ``Z`` and mapping back ``A = E S^(-1/2) B``. A new sample is projected as
``f(x) = A' k_c(x)`` with the centred kernel vector ``k_c(x)``. With linear kernels the result
equals the linear methods (``W = X' A``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from models.mca._core import (
    annealing_schedule,
    check_n_components,
    check_weakly_paired,
    group_sums,
    mca_directions,
    weakly_paired_directions,
)
from models.validation import check_array

__all__ = ["linear_kernel", "rbf_kernel", "center_kernel", "KernelMCA", "KernelMeanMCA",
           "KernelWeaklyPairedMCA"]


def linear_kernel(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A B'``, shape (n_a, n_b)."""
    return A @ B.T


def rbf_kernel(A: np.ndarray, B: np.ndarray, gamma: float) -> np.ndarray:
    """``exp(-gamma |a - b|^2)``, shape (n_a, n_b)."""
    sq = (A * A).sum(1)[:, None] + (B * B).sum(1)[None, :] - 2.0 * A @ B.T
    return np.exp(-gamma * np.maximum(sq, 0.0))


def center_kernel(K: np.ndarray) -> np.ndarray:
    """``K - 1_n K / n - K 1_n / n + 1_n K 1_n / n^2`` (zero-mean feature vectors)."""
    return K - K.mean(axis=0, keepdims=True) - K.mean(axis=1, keepdims=True) + K.mean()


class _KernelView:
    """One modality's kernel, its centring statistics and its empirical kernel map ``Z``."""

    def __init__(self, kernel: Callable[[np.ndarray, np.ndarray], np.ndarray], X: np.ndarray,
                 eig_tol: float) -> None:
        self.kernel = kernel
        self.X = X
        K = kernel(X, X)
        self.col_mean = K.mean(axis=0)
        self.all_mean = K.mean()
        vals, vecs = np.linalg.eigh(center_kernel(K))
        keep = vals > eig_tol * max(vals.max(), 1e-300)
        self.vecs, self.vals = vecs[:, keep], vals[keep]
        self.Z = self.vecs * np.sqrt(self.vals)

    def dual(self, B: np.ndarray) -> np.ndarray:
        """``A = E S^(-1/2) B``, shape (n, q)."""
        return self.vecs @ (B / np.sqrt(self.vals)[:, None])

    def centred_kernel_rows(self, Xnew: np.ndarray) -> np.ndarray:
        k = self.kernel(Xnew, self.X)
        return k - k.mean(axis=1, keepdims=True) - self.col_mean[None, :] + self.all_mean


class _KernelProjection:
    """Shared kernel construction and ``transform``."""

    def __init__(self, n_components: int = 2, kernel: str | Callable = "rbf",
                 gamma: float | None = None, eig_tol: float = 1e-10) -> None:
        self.n_components = n_components
        self.kernel = kernel
        self.gamma = gamma
        self.eig_tol = eig_tol

    def _kernel_fn(self, X: np.ndarray) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        if callable(self.kernel):
            return self.kernel
        if self.kernel == "linear":
            return linear_kernel
        if self.kernel == "rbf":
            gamma = 1.0 / X.shape[1] if self.gamma is None else float(self.gamma)
            if gamma <= 0:
                raise ValueError(f"gamma must be > 0, got {self.gamma}")
            return lambda a, b: rbf_kernel(a, b, gamma)
        raise ValueError(f"kernel must be 'linear', 'rbf' or a callable, got {self.kernel!r}")

    def _views(self, X: np.ndarray, Y: np.ndarray) -> None:
        self.x_view_ = _KernelView(self._kernel_fn(X), X, self.eig_tol)
        self.y_view_ = _KernelView(self._kernel_fn(Y), Y, self.eig_tol)

    def _set_duals(self, B: np.ndarray, Bp: np.ndarray) -> None:
        self.x_dual_coef_ = self.x_view_.dual(B)
        self.y_dual_coef_ = self.y_view_.dual(Bp)

    def transform(self, X: np.ndarray, Y: np.ndarray | None = None):
        """``A' k_c(x)`` for each row: (n, q); with ``Y`` also its (n', q) projection."""
        if not hasattr(self, "x_dual_coef_"):
            raise ValueError(f"{type(self).__name__} is not fitted: call fit first")
        X = check_array(X, "X", shape=(None, self.x_view_.X.shape[1]))
        xs = self.x_view_.centred_kernel_rows(X) @ self.x_dual_coef_
        if Y is None:
            return xs
        Y = check_array(Y, "Y", shape=(None, self.y_view_.X.shape[1]))
        return xs, self.y_view_.centred_kernel_rows(Y) @ self.y_dual_coef_


class KernelMCA(_KernelProjection):
    """Kernel MCA of fully paired samples (``Pi = I``).

    Parameters
    ----------
    n_components : int
    kernel : {"rbf", "linear"} or callable ``k(A, B) -> (n_a, n_b)``
    gamma : float, optional
        RBF width (default ``1 / n_features``).
    eig_tol : float
        Relative eigenvalue threshold of the centred kernels.

    Attributes
    ----------
    x_dual_coef_, y_dual_coef_ : numpy.ndarray, shapes (n, q)
        ``A`` and ``A'``, with ``A' K A = I``.
    singular_values_ : numpy.ndarray, shape (q,)
    """

    def fit(self, X: np.ndarray, Y: np.ndarray) -> KernelMCA:
        X = check_array(X, "X", ndim=2, min_rows=2)
        Y = check_array(Y, "Y", ndim=2, min_rows=2)
        if X.shape[0] != Y.shape[0]:
            raise ValueError(f"KernelMCA needs paired rows: X has {X.shape[0]}, Y {Y.shape[0]}")
        self._views(X, Y)
        zx, zy = self.x_view_.Z, self.y_view_.Z
        q = check_n_components(
            self.n_components, min(zx.shape[1], zy.shape[1]), "rank of the kernels"
        )
        B, Bp, self.singular_values_ = mca_directions(zx, zy, q)
        self._set_duals(B, Bp)
        return self


class KernelMeanMCA(_KernelProjection):
    """Kernel uMCA: MCA between the groups' means in the two feature spaces.

    Same parameters and attributes as :class:`KernelMCA`; ``q <= g`` and the kernels' ranks.
    """

    def fit(self, X: np.ndarray, Y: np.ndarray, x_groups: np.ndarray,
            y_groups: np.ndarray) -> KernelMeanMCA:
        X, Y, ix, iy, labels = check_weakly_paired(X, Y, x_groups, y_groups)
        self._views(X, Y)
        g = len(labels)
        zx, zy = self.x_view_.Z, self.y_view_.Z
        q = check_n_components(self.n_components, min(g, zx.shape[1], zy.shape[1]),
                               "kernel uMCA: q <= g and the kernels' ranks")
        mx = group_sums(zx, ix, g) / np.bincount(ix, minlength=g)[:, None]
        my = group_sums(zy, iy, g) / np.bincount(iy, minlength=g)[:, None]
        B, Bp, self.singular_values_ = mca_directions(mx, my, q)
        self._set_duals(B, Bp)
        return self


class KernelWeaklyPairedMCA(_KernelProjection):
    """Kernel WMCA with deterministic annealing (eq. 6.3 solved by the alternation of Algorithm 5).

    Extra parameters ``n_annealing_steps``, ``anneal_to_zero``, ``max_iter``, ``tol`` as in
    :class:`models.mca.WeaklyPairedMCA`; extra attributes ``x_pairs_``, ``y_pairs_``,
    ``objective_``, ``objective_trace_``, ``eta_trace_``.
    """

    def __init__(self, n_components: int = 2, kernel: str | Callable = "rbf",
                 gamma: float | None = None, eig_tol: float = 1e-10, n_annealing_steps: int = 10,
                 anneal_to_zero: bool = False, max_iter: int = 100, tol: float = 1e-10) -> None:
        super().__init__(n_components, kernel, gamma, eig_tol)
        self.n_annealing_steps = n_annealing_steps
        self.anneal_to_zero = anneal_to_zero
        self.max_iter = max_iter
        self.tol = tol

    def fit(self, X: np.ndarray, Y: np.ndarray, x_groups: np.ndarray,
            y_groups: np.ndarray) -> KernelWeaklyPairedMCA:
        X, Y, ix, iy, _ = check_weakly_paired(X, Y, x_groups, y_groups)
        self._views(X, Y)
        zx, zy = self.x_view_.Z, self.y_view_.Z
        q = check_n_components(
            self.n_components, min(zx.shape[1], zy.shape[1]), "rank of the kernels"
        )
        schedule = annealing_schedule(self.n_annealing_steps, bool(self.anneal_to_zero))
        res = weakly_paired_directions(zx, zy, ix, iy, q, schedule, int(self.max_iter),
                                       float(self.tol))
        self._set_duals(res["U"], res["V"])
        self.x_pairs_, self.y_pairs_ = res["x_pairs"], res["y_pairs"]
        self.objective_ = res["objective"]
        self.objective_trace_, self.eta_trace_ = res["objective_trace"], res["eta_trace"]
        return self
