"""Validation of phase-model training data: lists of (states, actions[, features]) sequences."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.validation import check_array

__all__ = ["check_sequence", "check_sequences", "check_state_columns"]


def check_sequence(seq: object, idx: int) -> tuple[np.ndarray, ...]:
    """Validate one ``(states (T, ds), actions (T, da)[, features (T, df)])`` sequence.

    Parameters
    ----------
    seq : object
        The tuple or list to check: T >= 2 rows, finite values.
    idx : int
        Its index, for the error messages.

    Returns
    -------
    tuple of ndarray
        ``(states, actions)`` or ``(states, actions, features)`` as float arrays.

    Raises
    ------
    ValueError
        Naming ``sequences[idx]`` and the expected shape.
    """
    if not isinstance(seq, (tuple, list)) or len(seq) not in (2, 3):
        raise ValueError(
            f"sequences[{idx}] must be a tuple (states, actions) or (states, actions, features)"
        )
    s = check_array(seq[0], f"sequences[{idx}] states", ndim=2, min_rows=2)
    a = check_array(seq[1], f"sequences[{idx}] actions", ndim=2)
    if len(a) != len(s):
        raise ValueError(f"sequences[{idx}] actions must have shape ({len(s)}, da), got {a.shape}")
    if len(seq) == 3:
        f = check_array(seq[2], f"sequences[{idx}] features", ndim=2)
        if len(f) != len(s):
            raise ValueError(
                f"sequences[{idx}] features must have shape ({len(s)}, df), got {f.shape}"
            )
        return s, a, f
    return s, a


def check_sequences(
    sequences: object, expected: tuple[int, ...] | None = None
) -> list[tuple[np.ndarray, ...]]:
    """A non-empty list of sequences with one layout and one set of sizes.

    Parameters
    ----------
    sequences : list of tuple
        ``(states, actions[, features])`` sequences (:func:`check_sequence`).
    expected : tuple of int, optional
        Required ``(ds, da[, df])`` (a fitted model's sizes); otherwise the sequences must
        only agree with each other.

    Returns
    -------
    list of tuple of ndarray
        The checked sequences.

    Raises
    ------
    ValueError
        Naming the offending sequence and the expected shape.
    """
    if isinstance(sequences, tuple) or not isinstance(sequences, Sequence):
        raise ValueError("sequences must be a list of (states, actions[, features]) tuples")
    if len(sequences) == 0:
        raise ValueError("sequences must hold at least one sequence")
    seqs = [check_sequence(q, i) for i, q in enumerate(sequences)]
    if len({len(q) for q in seqs}) != 1:
        raise ValueError("either every sequence has features or none has")
    dims = [tuple(x.shape[1] for x in q) for q in seqs]
    if expected is None and len(set(dims)) != 1:
        raise ValueError(f"sequences have different state/action/feature sizes: {set(dims)}")
    if expected is not None:
        for i, d in enumerate(dims):
            if d != tuple(expected):
                raise ValueError(
                    f"sequences[{i}] has (ds, da[, df]) = {d}, the model was fit on {expected}"
                )
    return seqs


def check_state_columns(columns: Sequence[int] | None, ds: int, name: str,
                        default_all: bool = True) -> np.ndarray:
    """Validate a list of distinct state column indices in [0, ds).

    Parameters
    ----------
    columns : sequence of int or None
        The indices; None gives all columns (``default_all``) or none.
    ds : int
        Number of state columns.
    name : str
        Argument name, for the error message.
    default_all : bool
        What None means; with True an empty list is an error too.

    Returns
    -------
    ndarray of int, shape (n,)
        The column indices.

    Raises
    ------
    ValueError
        On repeated or out-of-range indices (or an empty list when ``default_all``).
    """
    if columns is None:
        return np.arange(ds) if default_all else np.zeros(0, dtype=np.int64)
    cols = np.asarray(columns, dtype=np.int64).ravel()
    if (cols.size == 0 and default_all) or np.any(cols < 0) or np.any(cols >= ds) or len(
        set(cols.tolist())
    ) != cols.size:
        raise ValueError(f"{name} must be distinct state columns in [0, {ds}), got {columns}")
    return cols
