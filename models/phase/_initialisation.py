"""Initial phase labels for EM on phase models (k-means, contact patterns, contact kernel,
segments, random).

Each function returns one (T,) int label array per sequence, values in [0, K). Pure numpy/scipy.
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.vq import kmeans2

from models.validation import check_array

__all__ = ["INIT_METHODS", "initial_labels", "kmeans_labels", "contact_pattern_labels",
           "contact_kernel_labels", "segment_labels", "random_block_labels", "perturb_labels"]

INIT_METHODS = ("kmeans", "contacts", "kernel", "segments", "random")


def initial_labels(init, seqs: list, k: int, rng: np.random.Generator, restart: int,
                   contact_columns=None) -> list[np.ndarray]:
    """Labels for one EM restart; ``init`` is a method name or one label array per sequence."""
    feats = [q[2] if len(q) == 3 else q[0] for q in seqs]
    if not isinstance(init, str):
        labels = [check_array(lab, "init labels", ndim=1, dtype=int) for lab in init]
        if len(labels) != len(seqs) or any(
            len(lab) != len(q[0]) for lab, q in zip(labels, seqs, strict=False)
        ):
            raise ValueError("init labels must be one (T,) array per sequence")
        if any(lab.min() < 0 or lab.max() >= k for lab in labels):
            raise ValueError(f"init labels must lie in [0, {k})")
    elif init == "kmeans":
        labels = kmeans_labels([q[0] for q in seqs], k, rng)
    elif init == "segments":
        labels = segment_labels([len(q[0]) for q in seqs], k)
    elif init == "contacts":
        labels = contact_pattern_labels(feats, list(contact_columns), k)
    elif init == "kernel":
        labels = contact_kernel_labels(feats, list(contact_columns), k, rng)
    else:
        labels = random_block_labels([len(q[0]) for q in seqs], k, rng)
    if restart > 0 and (not isinstance(init, str) or init in ("contacts", "segments")):
        labels = [perturb_labels(lab, k, rng) for lab in labels]
    return labels


def contact_kernel_labels(features: list[np.ndarray], starts: list[int], k: int,
                          rng: np.random.Generator, n_sub: int = 800,
                          n_iter: int = 20) -> list[np.ndarray]:
    """Kernel k-medoids of the steps' contact distributions.

    Each step's contact state is the set of 15-number contact distributions starting at the
    feature columns ``starts``; two steps are compared with the product over pairs of the
    normalised contact-distribution kernel (``models.contact_kernel``, PSD, 1 for identical
    states). Medoids are found on a random subsample of ``n_sub`` steps (distance
    ``2 - 2 k``, k-means++-style seeding), then every step joins its most similar medoid.
    """
    from models.contact_kernel import contact_gram_from_vectors

    allf = np.vstack(features)
    if max(starts) + 15 > allf.shape[1] or min(starts) < 0:
        raise ValueError(f"contact_columns {starts}: each needs 15 feature columns")

    def gram(rows_a: np.ndarray, rows_b: np.ndarray) -> np.ndarray:
        out = np.ones((len(rows_a), len(rows_b)))
        for c in starts:
            out *= contact_gram_from_vectors(rows_a[:, c : c + 15], rows_b[:, c : c + 15])
        return out

    sub = allf[rng.choice(len(allf), size=min(n_sub, len(allf)), replace=False)]
    dist = 2.0 - 2.0 * gram(sub, sub)
    medoids = [int(rng.integers(len(sub)))]
    for _ in range(1, k):
        d = np.min(dist[:, medoids], axis=1)
        medoids.append(int(rng.choice(len(sub), p=d / d.sum())) if d.sum() > 0 else
                       int(rng.integers(len(sub))))
    medoids = np.array(medoids)
    for _ in range(n_iter):
        assign = np.argmin(dist[:, medoids], axis=1)
        new = medoids.copy()
        for j in range(k):
            members = np.flatnonzero(assign == j)
            if members.size:
                new[j] = members[np.argmin(dist[np.ix_(members, members)].sum(axis=1))]
        if np.array_equal(new, medoids):
            break
        medoids = new
    return [np.argmax(gram(f, sub[medoids]), axis=1) for f in features]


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
