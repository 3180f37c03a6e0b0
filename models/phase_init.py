"""Initial phase labels for EM on phase models (k-means, contact patterns, segments, random).

Each function returns one (T,) int label array per sequence, values in [0, K). Pure numpy/scipy.
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.vq import kmeans2

__all__ = ["kmeans_labels", "contact_pattern_labels", "segment_labels", "random_block_labels",
           "perturb_labels"]


def kmeans_labels(states: list[np.ndarray], k: int, rng: np.random.Generator) -> list[np.ndarray]:
    """k-means (k-means++ seeding) on standardised ``[s_t, s_{t+1} - s_t]``; label of step t+1,
    the first step copies the second."""
    data = np.vstack([np.hstack([s[:-1], np.diff(s, axis=0)]) for s in states])
    scale = data.std(axis=0)
    data = data / np.where(scale > 0, scale, 1.0)
    _, lab = kmeans2(data, k, minit="++", seed=rng)
    cuts = np.cumsum([len(s) - 1 for s in states])[:-1]
    return [np.concatenate([p[:1], p]) for p in np.split(lab, cuts)]


def contact_pattern_labels(features: list[np.ndarray], columns: list[int], k: int):
    """Label each step by its contact-flag pattern ``features[:, columns] > 0.5``; the K most
    frequent patterns are phases, rarer ones join the nearest frequent one (Hamming)."""
    pats = []
    for f in features:
        if max(columns) >= f.shape[1] or min(columns) < -f.shape[1]:
            raise ValueError(f"contact_columns {columns} out of range for {f.shape[1]} features")
        pats.append(f[:, columns] > 0.5)
    uniq, counts = np.unique(np.vstack(pats), axis=0, return_counts=True)
    top = uniq[np.argsort(-counts, kind="stable")[:k]]
    return [np.argmin((p[:, None, :] != top[None]).sum(axis=2), axis=1) for p in pats]


def segment_labels(lengths: list[int], k: int) -> list[np.ndarray]:
    """K equal consecutive segments per sequence (suits left-to-right phase chains)."""
    return [np.minimum(np.arange(n) * k // n, k - 1) for n in lengths]


def random_block_labels(lengths: list[int], k: int, rng: np.random.Generator):
    """About 2K random blocks per sequence with random labels."""
    out = []
    for n in lengths:
        cuts = np.sort(rng.choice(np.arange(1, n), size=min(k * 2, n - 1), replace=False))
        labels = np.empty(n, dtype=np.int64)
        for seg in np.split(np.arange(n), cuts):
            labels[seg] = rng.integers(k)
        out.append(labels)
    return out


def perturb_labels(labels: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Relabel three random blocks of n/15 steps each (restart diversity)."""
    out = labels.copy()
    n = len(out)
    for _ in range(3):
        start = int(rng.integers(n))
        out[start : start + max(n // 15, 1)] = rng.integers(k)
    return out
