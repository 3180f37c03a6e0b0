"""The evaluation core of the tactile experiments: distances, leave-one-out 1-NN accuracy,
k-means clustering, the conditional entropy of materials given clusters, and PCA weights [1]_.

Samples are rows. Used by :class:`models.tactile.MaterialClassifier` and by the experiments of
section 6.4.3 of [1]_ (:mod:`models.tactile._experiment_protocol`). Pure numpy.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 6.4.
"""

from __future__ import annotations

import numpy as np

from models.tactile._touch_features import fit_codebook
from models.validation import (
    check_array,
    check_label_array,
    check_magnitude,
    check_memory,
    check_rng,
    check_scalar,
)

__all__ = [
    "conditional_entropy",
    "kmeans_labels",
    "loo_nn_accuracy",
    "pairwise_sq_dists",
    "pca_weights",
]


def pairwise_sq_dists(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances between the rows of two arrays.

    Parameters
    ----------
    A : numpy.ndarray, shape (n_a, d)
    B : numpy.ndarray, shape (n_b, d)

    Returns
    -------
    numpy.ndarray, shape (n_a, n_b)
        ``|a_i - b_j|^2``, clipped at zero against rounding.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import pairwise_sq_dists
    >>> pairwise_sq_dists(np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([[1.0, 0.0]]))
    array([[1.],
           [1.]])
    """
    A = check_magnitude(check_array(A, "A", ndim=2), "A")
    B = check_magnitude(check_array(B, "B", shape=(None, A.shape[1])), "B")
    check_memory(8.0 * 3 * A.shape[0] * B.shape[0],
                 f"the distance matrix ({A.shape[0]} x {B.shape[0]} rows)")
    return np.maximum((A * A).sum(1)[:, None] - 2.0 * A @ B.T + (B * B).sum(1)[None, :], 0.0)


def loo_nn_accuracy(Z: np.ndarray, labels: np.ndarray) -> float:
    """Leave-one-out 1-nearest-neighbour accuracy.

    Each sample is classified by its nearest *other* sample (ties: the lowest index).

    Parameters
    ----------
    Z : array_like, shape (n, q)
        Samples, ``n >= 2``.
    labels : array_like, shape (n,)

    Returns
    -------
    float
        Fraction of samples whose nearest other sample has the same label, in [0, 1].

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import loo_nn_accuracy
    >>> Z = np.array([[0.0], [0.1], [1.0], [1.1]])
    >>> loo_nn_accuracy(Z, [0, 0, 1, 1]), loo_nn_accuracy(Z, [0, 1, 0, 1])
    (1.0, 0.0)
    """
    Z = check_array(Z, "Z", ndim=2, min_rows=2)
    labels = check_label_array(labels, "labels", Z.shape[0])
    d = pairwise_sq_dists(Z, Z)
    np.fill_diagonal(d, np.inf)
    return float(np.mean(labels[d.argmin(axis=1)] == labels))


def kmeans_labels(Z: np.ndarray, n_clusters: int, *, n_init: int = 5, n_iter: int = 50,
                  random_state: int | np.random.Generator | None = None) -> np.ndarray:
    """k-means cluster index of each row; the best (lowest cost) of ``n_init`` k-means++ runs.

    Parameters
    ----------
    Z : array_like, shape (n, q)
    n_clusters : int
        Number of clusters, ``<= n``.
    n_init : int
        Number of runs.
    n_iter : int
        Maximum Lloyd iterations per run.
    random_state : int or Generator, optional
        Random generator (or its seed) of the initialisations.

    Returns
    -------
    numpy.ndarray of int, shape (n,)
        Cluster of each row, in ``0 .. n_clusters - 1``.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import kmeans_labels
    >>> labels = kmeans_labels(np.array([[0.0], [0.1], [1.0], [1.1]]), 2, random_state=0)
    >>> bool(labels[0] == labels[1] != labels[2] == labels[3])
    True
    """
    Z = check_array(Z, "Z", ndim=2, min_rows=1)
    n_clusters = check_scalar(n_clusters, "n_clusters", kind=int, low=1, high=Z.shape[0])
    n_init = check_scalar(n_init, "n_init", kind=int, low=1)
    n_iter = check_scalar(n_iter, "n_iter", kind=int, low=1)
    rng = check_rng(random_state)
    best, best_cost = None, np.inf
    for _ in range(int(n_init)):
        c = fit_codebook(Z, n_clusters, n_iter=n_iter, random_state=rng)
        d = pairwise_sq_dists(Z, c)
        lab = d.argmin(axis=1)
        cost = d[np.arange(len(Z)), lab].sum()
        if cost < best_cost:
            best, best_cost = lab, cost
    return best


def conditional_entropy(labels_true: np.ndarray, clusters: np.ndarray, base: float = 2.0) -> float:
    """Conditional entropy ``H(label | cluster)`` of the true labels given the clusters.

    The information about the true label a cluster leaves unexplained: 0 when every cluster is
    pure.

    Parameters
    ----------
    labels_true : array_like, shape (n,)
    clusters : array_like, shape (n,)
    base : float
        Base of the logarithm: 2 gives bits (the thesis does not state its base).

    Returns
    -------
    float
        ``H >= 0``; at most ``log_base`` of the number of labels.

    Examples
    --------
    >>> from models.tactile import conditional_entropy
    >>> conditional_entropy([0, 0, 1, 1], [5, 5, 6, 6])  # pure clusters
    0.0
    >>> conditional_entropy([0, 1, 0, 1], [5, 5, 6, 6])  # one bit left unexplained
    1.0
    """
    lt, cl = np.asarray(labels_true), np.asarray(clusters)
    if lt.shape != cl.shape or lt.ndim != 1:
        raise ValueError(f"labels_true and clusters must be 1-D of equal length, got {lt.shape} "
                         f"and {cl.shape}")
    if lt.size == 0:
        raise ValueError("labels_true and clusters must hold at least one sample")
    check_label_array(lt, "labels_true", lt.shape[0])
    check_label_array(cl, "clusters", cl.shape[0])
    base = check_scalar(base, "base", low=0.0, low_inclusive=False)
    if base == 1.0:
        raise ValueError("base must not be 1 (log 1 = 0)")
    _, li = np.unique(lt, return_inverse=True)
    _, ci = np.unique(cl, return_inverse=True)
    joint = np.zeros((ci.max() + 1, li.max() + 1))
    np.add.at(joint, (ci, li), 1.0)
    joint /= joint.sum()
    pc = joint.sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(joint > 0, joint * np.log(joint / pc), 0.0)
    return float(0.0 - terms.sum() / np.log(base))  # 0.0 - x: no -0.0 for pure clusters


def pca_weights(X: np.ndarray, q: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and top-``q`` principal directions of ``X``.

    Parameters
    ----------
    X : array_like, shape (n, d)
    q : int
        Number of directions, ``1 <= q <= min(n, d)``.

    Returns
    -------
    mean : numpy.ndarray, shape (d,)
    weights : numpy.ndarray, shape (d, q)
        Orthonormal directions of decreasing variance.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import pca_weights
    >>> mean, weights = pca_weights(np.array([[0.0, 0.0], [2.0, 0.1], [4.0, 0.0]]), 1)
    >>> mean, np.abs(weights)
    (array([2.    , 0.0333]), array([[1.],
           [0.]]))
    """
    X = check_magnitude(check_array(X, "X", ndim=2, min_rows=1), "X")
    q = check_scalar(q, "n_components", kind=int)
    if not 1 <= q <= min(X.shape):
        raise ValueError(f"n_components must be in [1, {min(X.shape)}] for PCA, got {q}")
    mean = X.mean(axis=0)
    vt = np.linalg.svd(X - mean, full_matrices=False)[2]
    return mean, vt[:q].T
