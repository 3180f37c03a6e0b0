"""Maximum covariance analysis for m >= 2 modalities (Kroemer thesis, section 6.3.4).

The objective is the sum of all pairwise covariances between the modalities,
``max tr(sum_{i != j} W_i' X_i' Pi_ij X_j W_j)``; for fixed pairings it is one symmetric eigenvalue
problem. With weak pairings (``pairing="weak"``) the pairings of every pair of modalities are
found by per-group linear assignments, alternating with the eigenvalue step under the same
deterministic annealing as :class:`models.mca.WeaklyPairedMCA` (0.5 m (m - 1) assignment
problems per group and round).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from models.mca._core import annealing_schedule, check_n_components, group_sums, row_space_basis
from models.validation import check_array

__all__ = ["MultiModalMCA"]


def _stacked_eig(blocks: dict, sizes: list[int], q: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Top-q eigenvectors of the symmetric block matrix with off-diagonal blocks ``blocks[i, j]``
    (i < j; the (j, i) block is the transpose), split per modality."""
    off = np.concatenate([[0], np.cumsum(sizes)])
    big = np.zeros((off[-1], off[-1]))
    for (i, j), c in blocks.items():
        big[off[i]:off[i + 1], off[j]:off[j + 1]] = c
        big[off[j]:off[j + 1], off[i]:off[i + 1]] = c.T
    vals, vecs = np.linalg.eigh(big)
    order = np.argsort(vals)[::-1][:q]
    return [vecs[off[i]:off[i + 1], order] for i in range(len(sizes))], vals[order]


class MultiModalMCA:
    """MCA, uMCA or WMCA for m >= 2 modalities (section 6.3.4).

    Maximises ``sum_{i != j} tr(W_i' C_ij W_j)`` over the stacked ``W = [W_1; ...; W_m]`` with
    ``W' W = I``. ``C_ij`` is the cross-covariance between modalities i and j: from row-paired
    samples (``pairing="full"``, MCA), from the group means (``"mean"``, uMCA) or ``X_i' Pi_ij X_j``
    with pairings ``Pi_ij`` inferred inside the groups (``"weak"``, WMCA with annealing). The
    stacked solution is the top-q eigenvectors of the block matrix of the ``C_ij`` (zero diagonal
    blocks); each block is scaled by sqrt(m), so for m = 2 the blocks are exactly MCA's orthonormal
    ``W`` and ``W'``. For m > 2 the blocks are orthogonal but not exactly unit-norm (a property of
    the stacked constraint).

    Parameters
    ----------
    n_components : int
    pairing : {"mean", "full", "weak"}
    n_annealing_steps, anneal_to_zero, max_iter, tol
        Annealing of ``"weak"``, as in :class:`models.mca.WeaklyPairedMCA`.

    Attributes
    ----------
    weights_ : list of numpy.ndarray, shapes (d_i, q)
    means_ : list of numpy.ndarray, shapes (d_i,)
    eigenvalues_ : numpy.ndarray, shape (q,)
    pairs_ : dict mapping (i, j), i < j, to (rows of X_i, rows of X_j)
        ``"weak"`` only: the inferred strong pairings.
    objective_trace_, eta_trace_ : numpy.ndarray
        ``"weak"`` only: the objective after every half step and its annealing level (never
        decreasing within a level).
    """

    def __init__(self, n_components: int = 2, pairing: str = "mean", n_annealing_steps: int = 10,
                 anneal_to_zero: bool = False, max_iter: int = 100, tol: float = 1e-10) -> None:
        self.n_components = n_components
        self.pairing = pairing
        self.n_annealing_steps = n_annealing_steps
        self.anneal_to_zero = anneal_to_zero
        self.max_iter = max_iter
        self.tol = tol

    @staticmethod
    def _group_index(Xs: list[np.ndarray], groups) -> tuple[np.ndarray, list[np.ndarray]]:
        if groups is None or len(groups) != len(Xs):
            raise ValueError("pairing 'mean' and 'weak' need groups: one label array per modality")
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
        return labels, [np.searchsorted(labels, np.asarray(g)) for g in groups]

    def fit(self, Xs: Sequence[np.ndarray], groups: Sequence[np.ndarray] | None = None
            ) -> MultiModalMCA:
        """Fit on ``Xs[i]`` of shape (n_i, d_i); ``groups[i]`` (n_i,) for ``"mean"``/``"weak"``."""
        if len(Xs) < 2:
            raise ValueError(f"Xs must hold at least 2 modalities, got {len(Xs)}")
        if self.pairing not in ("mean", "full", "weak"):
            raise ValueError(f"pairing must be 'mean', 'full' or 'weak', got {self.pairing!r}")
        Xs = [check_array(x, f"Xs[{i}]", ndim=2, min_rows=1) for i, x in enumerate(Xs)]
        m = len(Xs)
        self.means_ = [x.mean(axis=0) for x in Xs]
        cent = [x - mu for x, mu in zip(Xs, self.means_, strict=True)]
        dims = [x.shape[1] for x in Xs]
        if self.pairing == "full":
            if len({x.shape[0] for x in Xs}) != 1:
                raise ValueError(f"pairing='full' needs the same number of rows in every "
                                 f"modality, got {[x.shape[0] for x in Xs]}")
            rows, k = cent, Xs[0].shape[0]
        else:
            labels, idx = self._group_index(Xs, groups)
            if self.pairing == "mean":
                rows = [group_sums(x, ix, len(labels)) / np.bincount(ix, minlength=len(labels))
                        [:, None] for x, ix in zip(cent, idx, strict=True)]
                k = len(labels)
            else:
                rows, k = cent, min(x.shape[0] for x in Xs)
        q = check_n_components(self.n_components, min(k, *dims), "q <= min(number of pairs, d_i)")
        bases, coords = zip(*[row_space_basis(r) for r in rows], strict=True)
        sizes = [c.shape[1] for c in coords]
        pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]
        if self.pairing == "weak":
            ws, self.eigenvalues_ = self._anneal(coords, idx, len(labels), pairs, sizes, q)
        else:
            ws, self.eigenvalues_ = _stacked_eig(
                {(i, j): coords[i].T @ coords[j] for i, j in pairs}, sizes, q)
        self.weights_ = [w * np.sqrt(m) if b is None else b @ (w * np.sqrt(m))
                         for w, b in zip(ws, bases, strict=True)]
        return self

    def _anneal(self, z: tuple[np.ndarray, ...], idx: list[np.ndarray], g: int,
                pairs: list[tuple[int, int]], sizes: list[int], q: int):
        schedule = annealing_schedule(self.n_annealing_steps, bool(self.anneal_to_zero))
        members = [[np.flatnonzero(ix == h) for h in range(g)] for ix in idx]
        sums = [group_sums(zi, ix, g) for zi, ix in zip(z, idx, strict=True)]
        c_bar, c_assign, assign = {}, {}, {}
        for i, j in pairs:
            w = 1.0 / np.array([min(len(a), len(b))
                                for a, b in zip(members[i], members[j], strict=True)])
            c_bar[i, j] = (sums[i] * w[:, None]).T @ sums[j]
            c_assign[i, j] = np.zeros_like(c_bar[i, j])
        trace, etas = [], []

        def total(eta: float, ws: list[np.ndarray]) -> float:
            return 2.0 * sum(float(np.einsum("ij,ij->", ws[i], (eta * c_bar[i, j] + (1 - eta)
                                                              * c_assign[i, j]) @ ws[j]))
                             for i, j in pairs)

        for eta in map(float, schedule):
            prev = -np.inf
            for _ in range(int(self.max_iter)):
                blocks = {p: eta * c_bar[p] + (1 - eta) * c_assign[p] for p in pairs}
                ws, vals = _stacked_eig(blocks, sizes, q)
                trace.append(float(vals.sum()))
                etas.append(eta)
                proj = [zi @ wi for zi, wi in zip(z, ws, strict=True)]
                for i, j in pairs:
                    r_all, c_all = [], []
                    for a, b in zip(members[i], members[j], strict=True):
                        r, c = linear_sum_assignment(proj[i][a] @ proj[j][b].T, maximize=True)
                        r_all.append(a[r])
                        c_all.append(b[c])
                    assign[i, j] = (np.concatenate(r_all), np.concatenate(c_all))
                    c_assign[i, j] = z[i][assign[i, j][0]].T @ z[j][assign[i, j][1]]
                val = total(eta, ws)
                trace.append(val)
                etas.append(eta)
                if val - prev <= self.tol * max(abs(val), 1e-300):
                    break
                prev = val
        self.pairs_ = assign
        self.objective_trace_, self.eta_trace_ = np.array(trace), np.array(etas)
        eta_last = float(schedule[-1])  # final step 1 on the last level's pairing
        return _stacked_eig({p: eta_last * c_bar[p] + (1 - eta_last) * c_assign[p]
                             for p in pairs}, sizes, q)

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
