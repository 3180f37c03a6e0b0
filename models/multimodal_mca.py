"""Maximum covariance analysis for m >= 2 modalities (Kroemer thesis, section 6.3.4).

The objective is the sum of all pairwise covariances between the modalities,
``max tr(sum_{i != j} W_i' Xbar_i' Xbar_j W_j)``, solved as one symmetric eigenvalue problem.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.mca import _check_q, _group_sums, _row_space
from models.validation import check_array

__all__ = ["MultiModalMCA"]


class MultiModalMCA:
    """MCA/uMCA for m >= 2 modalities (section 6.3.4): ``max sum_{i != j} tr(W_i' C_ij W_j)``.

    ``C_ij = Xbar_i' Xbar_j`` is the cross-covariance between modalities i and j, from the group
    means (``pairing="mean"``, uMCA) or from row-paired samples (``pairing="full"``, MCA). The
    stacked ``W = [W_1; ...; W_m]`` are the top-q eigenvectors of the symmetric block matrix with
    blocks ``C_ij`` (zero diagonal blocks), under ``W' W = I``; each block is scaled by sqrt(m) so
    that for m = 2 the blocks are exactly MCA's orthonormal ``W`` and ``W'``. For m > 2 the blocks
    are orthogonal but not exactly unit-norm (a property of the stacked constraint).

    Parameters
    ----------
    n_components : int
    pairing : {"mean", "full"}

    Attributes
    ----------
    weights_ : list of numpy.ndarray, shapes (d_i, q)
    means_ : list of numpy.ndarray, shapes (d_i,)
    eigenvalues_ : numpy.ndarray, shape (q,)
    """

    def __init__(self, n_components: int = 2, pairing: str = "mean") -> None:
        self.n_components = n_components
        self.pairing = pairing

    def fit(self, Xs: Sequence[np.ndarray], groups: Sequence[np.ndarray] | None = None
            ) -> MultiModalMCA:
        """Fit on ``Xs[i]`` of shape (n_i, d_i); ``groups[i]`` (n_i,) needed for ``"mean"``."""
        if len(Xs) < 2:
            raise ValueError(f"Xs must hold at least 2 modalities, got {len(Xs)}")
        Xs = [check_array(x, f"Xs[{i}]", ndim=2, min_rows=1) for i, x in enumerate(Xs)]
        self.means_ = [x.mean(axis=0) for x in Xs]
        cent = [x - m for x, m in zip(Xs, self.means_, strict=True)]
        if self.pairing == "mean":
            if groups is None or len(groups) != len(Xs):
                raise ValueError("pairing='mean' needs groups: one label array per modality")
            labels = None
            for i, (x, g) in enumerate(zip(Xs, groups, strict=True)):
                g = np.asarray(g)
                if g.shape != (x.shape[0],):
                    raise ValueError(f"groups[{i}] must have shape ({x.shape[0]},), got {g.shape}")
                u = np.unique(g)
                if labels is not None and not np.array_equal(u, labels):
                    raise ValueError("every group needs samples in every modality: groups[0] has "
                                     f"{labels.tolist()}, groups[{i}] has {u.tolist()}")
                labels = u
            rows = []
            for x, g in zip(cent, groups, strict=True):
                idx = np.searchsorted(labels, np.asarray(g))
                s = _group_sums(x, idx, len(labels))
                rows.append(s / np.bincount(idx, minlength=len(labels))[:, None])
            k = len(labels)
        elif self.pairing == "full":
            n = {x.shape[0] for x in Xs}
            if len(n) != 1:
                raise ValueError(f"pairing='full' needs the same number of rows in every "
                                 f"modality, got {[x.shape[0] for x in Xs]}")
            rows, k = cent, Xs[0].shape[0]
        else:
            raise ValueError(f"pairing must be 'mean' or 'full', got {self.pairing!r}")
        dims = [x.shape[1] for x in Xs]
        q = _check_q(self.n_components, min(k, *dims), "q <= min(number of pairs, d_i)")
        # Work in each modality's row-space coordinates: blocks of size <= k.
        bases, coords = zip(*[_row_space(r) for r in rows], strict=True)
        sizes = [c.shape[1] for c in coords]
        off = np.concatenate([[0], np.cumsum(sizes)])
        big = np.zeros((off[-1], off[-1]))
        for i in range(len(rows)):
            for j in range(len(rows)):
                if i != j:
                    big[off[i]:off[i + 1], off[j]:off[j + 1]] = coords[i].T @ coords[j]
        vals, vecs = np.linalg.eigh(big)
        order = np.argsort(vals)[::-1][:q]
        self.eigenvalues_ = vals[order]
        m = len(rows)
        self.weights_ = []
        for i in range(m):
            w = vecs[off[i]:off[i + 1], order] * np.sqrt(m)
            self.weights_.append(w if bases[i] is None else bases[i] @ w)
        return self

    def transform(self, Xs: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Project each modality: list of (n_i, q) arrays (``None`` entries are skipped)."""
        if not hasattr(self, "weights_"):
            raise ValueError("MultiModalMCA is not fitted: call fit first")
        out = []
        for i, x in enumerate(Xs):
            if x is None:
                out.append(None)
                continue
            x = check_array(x, f"Xs[{i}]", shape=(None, self.weights_[i].shape[0]))
            out.append((x - self.means_[i]) @ self.weights_[i])
        return out
