"""Scoring learned phases against ground truth: Hungarian matching and detection delays.

Learned phase indices are arbitrary, so they are matched one-to-one to the true phases by the
assignment that maximises the number of agreeing steps (``scipy.optimize.linear_sum_assignment``).
Ground truth is used only here, never for fitting. Pure numpy/scipy.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from models.validation import check_array

__all__ = ["match_phases", "matched_accuracy", "detection_delays"]


def match_phases(true: np.ndarray, pred: np.ndarray, n_true: int, n_pred: int) -> np.ndarray:
    """Best one-to-one map from learned to true phase labels.

    Parameters
    ----------
    true, pred : array_like of int, shape (T,)
        True and learned labels (all sequences concatenated).
    n_true, n_pred : int
        Label counts.

    Returns
    -------
    ndarray of int, shape (n_pred,)
        ``mapping[p]`` is the true label of learned phase p (-1 if unmatched when
        n_pred > n_true).

    Raises
    ------
    ValueError
        If ``true`` and ``pred`` are not integer vectors of the same length.

    Examples
    --------
    >>> import numpy as np
    >>> from models.phase import match_phases, matched_accuracy
    >>> true = np.array([0, 0, 1, 1, 2, 2])
    >>> pred = np.array([2, 2, 0, 0, 1, 0])
    >>> mapping = match_phases(true, pred, 3, 3)
    >>> mapping
    array([1, 2, 0])
    >>> print(f"{matched_accuracy(true, pred, mapping):.3f}")
    0.833
    """
    true = check_array(true, "true", ndim=1, dtype=int)
    pred = check_array(pred, "pred", ndim=1, dtype=int)
    if len(true) != len(pred):
        raise ValueError(f"true and pred must have the same length, got {len(true)}, {len(pred)}")
    counts = np.zeros((n_pred, n_true))
    np.add.at(counts, (pred, true), 1.0)
    rows, cols = linear_sum_assignment(-counts)
    mapping = np.full(n_pred, -1, dtype=np.int64)
    mapping[rows] = cols
    return mapping


def matched_accuracy(true: np.ndarray, pred: np.ndarray, mapping: np.ndarray) -> float:
    """Fraction of steps whose mapped learned label equals the true label.

    Parameters
    ----------
    true, pred : array_like of int, shape (T,)
        True and learned labels.
    mapping : array_like of int, shape (n_pred,)
        From :func:`match_phases`.

    Returns
    -------
    float
        Accuracy in [0, 1].
    """
    true = np.asarray(true, dtype=int)
    return float(np.mean(np.asarray(mapping)[np.asarray(pred, dtype=int)] == true))


def detection_delays(true: np.ndarray, mapped_causal: np.ndarray) -> np.ndarray:
    """Steps from each true transition until the causal estimate first shows the new phase.

    Parameters
    ----------
    true : array_like of int, shape (T,)
        True phases of one sequence.
    mapped_causal : array_like of int, shape (T,)
        Causal (filtered) most-likely phases, already mapped to true labels.

    Returns
    -------
    ndarray of float, shape (n_transitions,)
        Delay in steps per true transition (0 = detected at the transition step; negative if
        the estimate switched early and held; ``inf`` if never detected before the next true
        transition).
    """
    true = np.asarray(true, dtype=int)
    est = np.asarray(mapped_causal, dtype=int)
    changes = np.flatnonzero(np.diff(true)) + 1
    ends = np.append(changes[1:], len(true))
    delays = np.full(len(changes), np.inf)
    for n, (start, end) in enumerate(zip(changes, ends, strict=True)):
        hits = np.flatnonzero(est[start:end] == true[start])
        if hits.size:
            delay = hits[0]
            if delay == 0:  # switched early: how long the new label had already been held
                prev = np.flatnonzero(est[:start] != true[start])
                delay = -(start - (prev[-1] + 1)) if prev.size else -start
            delays[n] = delay
    return delays
