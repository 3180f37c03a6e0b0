"""Kernel MCA, uMCA and WMCA [1]_.

The kernelised objective ``max tr(A' K Pi K' A')`` subject to ``A' K A = I`` and
``A'' K' A' = I`` is solved exactly by running the linear MCA / uMCA / WMCA core on the empirical
kernel maps ``Z`` (``Z Z' = K``, the centred kernel matrix) and mapping the directions back to
dual coefficients ``A``; a new sample is projected as ``f(x) = A' k_c(x)`` with its centred kernel
vector ``k_c(x)``. With linear kernels the results equal the linear methods (``W = X' A``). The
derivation is in "Maximum covariance analysis (MCA, uMCA, WMCA)" of ``docs/methods.md``.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 6.3.3.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from models.mca._core import check_n_components, group_sums, mca_directions
from models.mca._weak_pairing import _WeaklyPairedBase, check_weakly_paired
from models.validation import check_array

__all__ = ["linear_kernel", "rbf_kernel", "center_kernel", "KernelMCA", "KernelMeanMCA",
           "KernelWeaklyPairedMCA"]

def linear_kernel(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Linear kernel ``k(a, b) = a . b`` between the rows of two arrays.

    Parameters
    ----------
    A : numpy.ndarray, shape (n_a, d)
    B : numpy.ndarray, shape (n_b, d)

    Returns
    -------
    numpy.ndarray, shape (n_a, n_b)
        ``A B'``.

    Examples
    --------
    >>> import numpy as np
    >>> from models.mca import linear_kernel
    >>> A = np.arange(6.0).reshape(3, 2)
    >>> linear_kernel(A, A[:2])
    array([[ 1.,  3.],
           [ 3., 13.],
           [ 5., 23.]])
    """
    return A @ B.T


def rbf_kernel(A: np.ndarray, B: np.ndarray, gamma: float) -> np.ndarray:
    """Gaussian (RBF) kernel ``k(a, b) = exp(-gamma |a - b|^2)`` between the rows of two arrays.

    Parameters
    ----------
    A : numpy.ndarray, shape (n_a, d)
    B : numpy.ndarray, shape (n_b, d)
    gamma : float
        Inverse squared length scale, in 1 / (feature unit)^2, ``> 0``.

    Returns
    -------
    numpy.ndarray, shape (n_a, n_b)
        Values in (0, 1], 1 on identical rows.

    Examples
    --------
    >>> import numpy as np
    >>> from models.mca import rbf_kernel
    >>> A = np.arange(6.0).reshape(3, 2)
    >>> rbf_kernel(A, A[:2], gamma=0.1)
    array([[1.    , 0.4493],
           [0.4493, 1.    ],
           [0.0408, 0.4493]])
    """
    sq = (A * A).sum(1)[:, None] + (B * B).sum(1)[None, :] - 2.0 * A @ B.T
    return np.exp(-gamma * np.maximum(sq, 0.0))


def center_kernel(K: np.ndarray) -> np.ndarray:
    """Centre a kernel matrix in feature space (the kernel of zero-mean feature vectors).

    Parameters
    ----------
    K : numpy.ndarray, shape (n, n)
        Kernel matrix of n samples.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        ``K - 1_n K / n - K 1_n / n + 1_n K 1_n / n^2``; rows and columns sum to zero.

    Examples
    --------
    >>> import numpy as np
    >>> from models.mca import center_kernel, linear_kernel
    >>> A = np.arange(6.0).reshape(3, 2)
    >>> center_kernel(linear_kernel(A, A))
    array([[ 8.,  0., -8.],
           [ 0.,  0.,  0.],
           [-8.,  0.,  8.]])
    """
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
        """Centred kernel vectors ``k_c(x)`` of the rows of ``Xnew`` (m, d), shape (m, n)."""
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
        """Project new samples: ``A' k_c(x)`` for each row.

        Parameters
        ----------
        X : array_like, shape (m, d)
        Y : array_like, shape (m', d'), optional

        Returns
        -------
        numpy.ndarray, shape (m, q)
            The projection of ``X``; with ``Y``, a tuple with Y's (m', q) projection too.
        """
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
        Output dimensionality q, at most the rank of either centred kernel matrix.
    kernel : {"rbf", "linear"} or callable
        The kernel of both modalities; a callable ``k(A, B)`` returns the (n_a, n_b) matrix.
    gamma : float, optional
        RBF parameter in 1 / (feature unit)^2 (default ``1 / n_features``).
    eig_tol : float
        Relative eigenvalue threshold of the centred kernels.

    Attributes
    ----------
    x_dual_coef_, y_dual_coef_ : numpy.ndarray, shape (n, q)
        ``A`` and ``A'``, with ``A' K A = I``.
    singular_values_ : numpy.ndarray, shape (q,)
        Covariances of the projected pairs (times n).

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
       PhD thesis, TU Darmstadt, 2015, section 6.3.3.

    Examples
    --------
    ``Y`` sees ``t^2`` where ``X`` sees ``t``: an RBF kernel finds the shared signal, linear MCA
    does not.

    >>> import numpy as np
    >>> from models.mca import MCA, KernelMCA
    >>> rng = np.random.default_rng(0)
    >>> t = rng.uniform(-2, 2, 60)
    >>> X = np.c_[t, rng.standard_normal(60)]
    >>> Y = np.c_[t ** 2 + 0.05 * rng.standard_normal(60), rng.standard_normal(60)]
    >>> km = KernelMCA(n_components=1, gamma=0.5).fit(X, Y)
    >>> xs, ys = km.transform(X, Y)
    >>> km.x_dual_coef_.shape, xs.shape
    ((60, 1), (60, 1))
    >>> round(float(abs(np.corrcoef(xs[:, 0], ys[:, 0])[0, 1])), 2)
    0.89
    >>> lx, ly = MCA(n_components=1).fit(X, Y).transform(X, Y)
    >>> round(float(abs(np.corrcoef(lx[:, 0], ly[:, 0])[0, 1])), 2)
    0.23
    """

    def fit(self, X: np.ndarray, Y: np.ndarray) -> KernelMCA:
        """Fit on paired rows ``X`` (n, d) and ``Y`` (n, d'), ``n >= 2``; return ``self``."""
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

    Parameters
    ----------
    n_components : int
        Output dimensionality q, at most the number of groups g and the kernels' ranks.
    kernel, gamma, eig_tol
        As in :class:`KernelMCA`.

    Attributes
    ----------
    x_dual_coef_, y_dual_coef_ : numpy.ndarray, shapes (n, q), (n', q)
        ``A`` and ``A'``, with ``A' K A = I``.
    singular_values_ : numpy.ndarray, shape (q,)
        Covariances of the projected group means (times g).

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
       PhD thesis, TU Darmstadt, 2015, section 6.3.3.

    Examples
    --------
    Twelve groups of five samples, each group with its own value ``t_g``: ``X`` sees ``t_g``,
    ``Y`` sees ``t_g^2``.

    >>> import numpy as np
    >>> from models.mca import KernelMeanMCA
    >>> rng = np.random.default_rng(0)
    >>> t = rng.uniform(-2, 2, 12)
    >>> gx = np.repeat(np.arange(12), 5)
    >>> gy = rng.permutation(gx)
    >>> X = np.c_[t[gx] + 0.1 * rng.standard_normal(60), rng.standard_normal(60)]
    >>> Y = np.c_[t[gy] ** 2 + 0.1 * rng.standard_normal(60), rng.standard_normal(60)]
    >>> ku = KernelMeanMCA(n_components=1, gamma=0.5).fit(X, Y, gx, gy)
    >>> xs, ys = ku.transform(X, Y)
    >>> ku.x_dual_coef_.shape, xs.shape
    ((60, 1), (60, 1))
    >>> same_group = np.argsort(gx, kind="stable"), np.argsort(gy, kind="stable")
    >>> round(float(abs(np.corrcoef(xs[same_group[0], 0], ys[same_group[1], 0])[0, 1])), 2)
    0.81
    """

    def fit(self, X: np.ndarray, Y: np.ndarray, x_groups: np.ndarray,
            y_groups: np.ndarray) -> KernelMeanMCA:
        """Fit on ``X`` (n, d) and ``Y`` (n', d') with group labels (n,) and (n',); ``self``."""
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


class KernelWeaklyPairedMCA(_WeaklyPairedBase, _KernelProjection):
    """Kernel WMCA: weakly paired MCA in two kernel feature spaces, with annealing.

    The alternation of Algorithm 5 of [1]_ run on the empirical kernel maps, which solves the
    kernelised objective (eq. 6.3 of [1]_) exactly; see "Maximum covariance analysis (MCA, uMCA,
    WMCA)" in ``docs/methods.md``.

    Parameters
    ----------
    n_components : int
        Output dimensionality q, at most the rank of either centred kernel matrix.
    kernel : {"rbf", "linear"} or callable
        As in :class:`KernelMCA`.
    gamma : float, optional
        RBF parameter in 1 / (feature unit)^2 (default ``1 / n_features``).
    eig_tol : float
        Relative eigenvalue threshold of the centred kernels.
    n_annealing_steps, anneal_to_zero, max_iter, tol
        Annealing, as in :class:`~models.mca.WeaklyPairedMCA`.

    Attributes
    ----------
    x_dual_coef_, y_dual_coef_ : numpy.ndarray, shapes (n, q), (n', q)
        ``A`` and ``A'``, with ``A' K A = I``.
    x_pairs_, y_pairs_, objective_, objective_trace_, eta_trace_, n_iter_
        As in :class:`~models.mca.WeaklyPairedMCA`.

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
       PhD thesis, TU Darmstadt, 2015, section 6.3.3.

    Examples
    --------
    Eight groups of three samples; ``Y`` depends non-linearly on ``X`` and its rows are shuffled
    within each group:

    >>> import numpy as np
    >>> from models.mca import KernelWeaklyPairedMCA
    >>> rng = np.random.default_rng(1)
    >>> X = rng.standard_normal((24, 3))
    >>> Y = np.tanh(2.0 * X[:, :2]) + 0.05 * rng.standard_normal((24, 2))
    >>> groups = np.repeat(np.arange(8), 3)
    >>> perm = np.concatenate([rng.permutation(np.flatnonzero(groups == h)) for h in range(8)])
    >>> kw = KernelWeaklyPairedMCA(2, gamma=0.25).fit(X, Y[perm], groups, groups[perm])
    >>> kw.x_dual_coef_.shape, kw.transform(X[:3]).shape
    ((24, 2), (3, 2))
    >>> partner = np.argsort(perm)  # row i of X belongs with row partner[i] of Y[perm]
    >>> float(np.mean(partner[kw.x_pairs_] == kw.y_pairs_))
    1.0
    """

    def __init__(self, n_components: int = 2, kernel: str | Callable = "rbf",
                 gamma: float | None = None, eig_tol: float = 1e-10, n_annealing_steps: int = 10,
                 anneal_to_zero: bool = False, max_iter: int = 100, tol: float = 1e-10) -> None:
        super().__init__(n_components, n_annealing_steps, anneal_to_zero, max_iter, tol)
        self.kernel = kernel
        self.gamma = gamma
        self.eig_tol = eig_tol

    def fit(self, X: np.ndarray, Y: np.ndarray, x_groups: np.ndarray,
            y_groups: np.ndarray) -> KernelWeaklyPairedMCA:
        """Fit on ``X`` (n, d) and ``Y`` (n', d') with group labels (n,) and (n',); ``self``."""
        X, Y, ix, iy, _ = check_weakly_paired(X, Y, x_groups, y_groups)
        self._views(X, Y)
        zx, zy = self.x_view_.Z, self.y_view_.Z
        res = self._fit_two_views(zx, zy, ix, iy, min(zx.shape[1], zy.shape[1]),
                                  "rank of the kernels")
        self._set_duals(res["U"], res["V"])
        return self
