"""Checks of array inputs (shapes, finiteness, masks, labels), re-exported by
:mod:`models.validation`; import them from there."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "check_array",
    "check_bool_array",
    "check_finite_result",
    "check_label_array",
    "check_label_kinds",
    "check_magnitude",
    "check_positive",
    "check_same_length",
]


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
        if arr.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
        ):
            expected = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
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
    if finite and arr.dtype.kind == "f" and not np.isfinite(arr).all():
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


def check_bool_array(
    x: object,
    name: str,
    *,
    shape: Sequence[int | None] | None = None,
    exact_floats: bool = False,
) -> np.ndarray:
    """Check a boolean mask: only ``bool`` or 0/1 integer entries, never strings or floats.

    Parameters
    ----------
    x : array_like
        The value to check.
    name : str
        The argument name, used in error messages.
    shape : sequence of (int or None), optional
        Expected shape; ``None`` entries match any size.
    exact_floats : bool
        Also accept floats that are exactly ``0.0`` or ``1.0`` (a mask stored in a float array);
        any other float is still refused instead of being cast.

    Returns
    -------
    numpy.ndarray of bool

    Raises
    ------
    ValueError
        ``x`` holds anything but booleans or 0/1 integers (or, with ``exact_floats``, exact 0/1
        floats), or has the wrong shape.

    Examples
    --------
    >>> from models.validation import check_bool_array
    >>> check_bool_array([True, 0, 1], "mask")
    array([ True, False,  True])
    >>> check_bool_array(["no", "yes"], "mask")
    Traceback (most recent call last):
    ...
    ValueError: mask must hold booleans, got dtype <U3
    >>> check_bool_array([1.0, 0.0], "terminal", exact_floats=True)
    array([ True, False])
    >>> check_bool_array([0.5], "terminal", exact_floats=True)
    Traceback (most recent call last):
    ...
    ValueError: terminal must hold booleans (or exactly 0 and 1), got other values
    """
    arr = np.asarray(x)
    if exact_floats and np.issubdtype(arr.dtype, np.floating) and arr.size:
        if not np.all((arr == 0.0) | (arr == 1.0)):
            raise ValueError(f"{name} must hold booleans (or exactly 0 and 1), got other values")
        arr = arr.astype(bool)
    if arr.dtype != bool:
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"{name} must hold booleans, got dtype {arr.dtype}")
        if arr.size and not np.all((arr == 0) | (arr == 1)):
            raise ValueError(f"{name} must hold booleans (0 or 1), got other integers")
        arr = arr.astype(bool)
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
        ):
            expected = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")
    return arr


def check_magnitude(x: np.ndarray, name: str, *, limit: float = 1e100) -> np.ndarray:
    """Refuse entries so large that the arithmetic downstream would overflow to inf or NaN.

    Parameters
    ----------
    x : numpy.ndarray
        A finite float array (see :func:`check_array`).
    name : str
        The argument name, used in error messages.
    limit : float
        The largest absolute value allowed.

    Returns
    -------
    numpy.ndarray
        ``x``.

    Raises
    ------
    ValueError
        An entry exceeds ``limit`` in magnitude.

    Examples
    --------
    >>> import numpy as np
    >>> from models.validation import check_magnitude
    >>> check_magnitude(np.array([1e200]), "X", limit=1e100)
    Traceback (most recent call last):
    ...
    ValueError: X has entries of magnitude up to 1e+200; at most 1e+100 is supported
    """
    if x.size:
        peak = float(np.abs(x).max())
        if peak > limit:
            raise ValueError(
                f"{name} has entries of magnitude up to {peak:.3g}; "
                f"at most {limit:.3g} is supported"
            )
    return x


def check_finite_result(result: np.ndarray, what: str) -> np.ndarray:
    """Refuse a non-finite result computed from finite inputs (an overflow), naming it.

    Parameters
    ----------
    result : numpy.ndarray
        The computed array.
    what : str
        What was computed, for the error message.

    Returns
    -------
    numpy.ndarray
        ``result``.

    Raises
    ------
    ValueError
        ``result`` holds a NaN or infinite entry.

    Examples
    --------
    >>> import numpy as np
    >>> from models.validation import check_finite_result
    >>> check_finite_result(np.array([1.0, 2.0]), "the rollout")
    array([1., 2.])
    >>> check_finite_result(np.array([1.0, np.inf]), "the rollout")
    Traceback (most recent call last):
    ...
    ValueError: the rollout is not finite (an overflow): the inputs are too large or ...
    """
    if not np.all(np.isfinite(result)):
        raise ValueError(f"{what} is not finite (an overflow): the inputs are too large or "
                         "the time step too small for this model")
    return result


def check_label_array(labels: object, name: str, n: int) -> np.ndarray:
    """Check class or group labels: one per row, a 1-D array of ``n`` numbers or strings.

    Parameters
    ----------
    labels : array_like
        The labels.
    name : str
        The argument name, used in error messages.
    n : int
        The number of rows (samples) the labels belong to.

    Returns
    -------
    numpy.ndarray
        ``labels`` as an array of shape ``(n,)`` (its dtype unchanged).

    Raises
    ------
    ValueError
        Wrong shape, NaN or infinite labels, or labels that are neither numbers nor strings.

    Examples
    --------
    >>> from models.validation import check_label_array
    >>> check_label_array(["wood", "felt"], "labels", 2)
    array(['wood', 'felt'], dtype='<U4')
    >>> check_label_array([0, 1, 1], "labels", 2)
    Traceback (most recent call last):
    ...
    ValueError: labels must have shape (2,) (one label per row), got (3,)
    """
    arr = np.asarray(labels)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) (one label per row), got {arr.shape}")
    if arr.dtype.kind not in "biufUS":
        raise ValueError(f"{name} must hold numbers or strings, got dtype {arr.dtype}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite labels")
    return arr


def check_label_kinds(named: Sequence[tuple[str, np.ndarray]]) -> None:
    """Refuse label arrays that mix numbers and strings (``[0, 1]`` would equal ``['0', '1']``).

    Parameters
    ----------
    named : sequence of (str, numpy.ndarray)
        Each label array (see :func:`check_label_array`) with its argument name; empty arrays
        are ignored.

    Raises
    ------
    ValueError
        Some arrays hold numbers and others strings.

    Examples
    --------
    >>> import numpy as np
    >>> from models.validation import check_label_kinds
    >>> check_label_kinds([("x_groups", np.array([0, 1])), ("y_groups", np.array([1, 0]))])
    >>> check_label_kinds([("x_groups", np.array([0.0, 1.0])), ("y_groups", np.array(["0"]))])
    Traceback (most recent call last):
    ...
    ValueError: group labels must be all numbers or all strings, got x_groups float64, y_groups <U1
    """
    kinds = {("string" if a.dtype.kind in "US" else "numeric") for _, a in named if a.size}
    if len(kinds) > 1:
        desc = ", ".join(f"{n} {a.dtype}" for n, a in named)
        raise ValueError(f"group labels must be all numbers or all strings, got {desc}")
