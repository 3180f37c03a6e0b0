"""Input checks shared by every estimator: clear ``ValueError`` messages, never a silent NaN."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["check_array", "check_positive", "check_rng", "check_same_length"]


def check_array(
    x: object,
    name: str,
    *,
    ndim: int | Sequence[int] | None = None,
    shape: Sequence[int | None] | None = None,
    min_rows: int = 0,
    finite: bool = True,
    dtype: type = float,
) -> np.ndarray:
    """Convert ``x`` to an array and check it.

    Parameters
    ----------
    x : array_like
        The value to check.
    name : str
        The argument name, used in error messages.
    ndim : int or sequence of int, optional
        Allowed numbers of dimensions.
    shape : sequence of (int or None), optional
        Expected shape; ``None`` entries match any size. Implies ``ndim``.
    min_rows : int
        Minimum length of the first axis.
    finite : bool
        Reject NaN and infinite entries.
    dtype : type
        Target dtype (default float).

    Returns
    -------
    numpy.ndarray
        The converted array.

    Raises
    ------
    ValueError
        Naming ``name`` and the expected shape.

    Examples
    --------
    >>> from models.validation import check_array
    >>> check_array([[1, 2, 3]], "X", shape=(None, 3))
    array([[1., 2., 3.]])
    >>> check_array([1.0, 2.0], "X", shape=(None, 3))
    Traceback (most recent call last):
    ...
    ValueError: X must have shape (n, 3), got (2,)
    """
    try:
        arr = np.asarray(x, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array, got {type(x).__name__}") from exc
    if shape is not None:
        expected = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        if arr.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
        ):
            raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")
    elif ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if arr.ndim not in allowed:
            raise ValueError(
                f"{name} must have {' or '.join(map(str, allowed))} dimension(s), "
                f"got shape {arr.shape}"
            )
    if arr.ndim > 0 and arr.shape[0] < min_rows:
        raise ValueError(f"{name} needs at least {min_rows} rows, got {arr.shape[0]}")
    if finite and np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def check_positive(value: object, name: str, *, allow_zero: bool = False) -> np.ndarray:
    """Check that a scalar or array is (strictly) positive and finite.

    Parameters
    ----------
    value : array_like
        The value to check.
    name : str
        The argument name, used in error messages.
    allow_zero : bool
        Accept zero entries.

    Returns
    -------
    numpy.ndarray
        ``value`` as a float array.

    Raises
    ------
    ValueError
        A negative (or zero), NaN or infinite entry.

    Examples
    --------
    >>> from models.validation import check_positive
    >>> float(check_positive(0.5, "dt"))
    0.5
    >>> check_positive(0.0, "dt")
    Traceback (most recent call last):
    ...
    ValueError: dt must be > 0, got 0.0
    """
    arr = check_array(value, name)
    bad = arr < 0 if allow_zero else arr <= 0
    if np.any(bad):
        op = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {op}, got {value!r}")
    return arr


def check_same_length(name_a: str, a: np.ndarray, name_b: str, b: np.ndarray) -> None:
    """Check that two arrays have the same number of rows.

    Parameters
    ----------
    name_a : str
    a : array_like
    name_b : str
    b : array_like
        The arrays and their argument names, used in the error message.

    Raises
    ------
    ValueError
        ``len(a) != len(b)``.

    Examples
    --------
    >>> import numpy as np
    >>> from models.validation import check_same_length
    >>> check_same_length("X", np.zeros((3, 2)), "y", np.zeros(2))
    Traceback (most recent call last):
    ...
    ValueError: X and y must have the same length, got 3 and 2
    """
    if len(a) != len(b):
        raise ValueError(
            f"{name_a} and {name_b} must have the same length, got {len(a)} and {len(b)}"
        )


def check_rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    """Return a ``numpy.random.Generator`` from a seed, a generator, or ``None``.

    Parameters
    ----------
    seed : int, numpy.random.Generator or None
        A generator is returned as is (its state is shared); an integer seeds a new one; ``None``
        gives a new, unpredictably seeded one.

    Returns
    -------
    numpy.random.Generator

    Examples
    --------
    >>> import numpy as np
    >>> from models.validation import check_rng
    >>> rng = np.random.default_rng(0)
    >>> check_rng(rng) is rng
    True
    >>> bool(check_rng(3).random() == np.random.default_rng(3).random())
    True
    """
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)
