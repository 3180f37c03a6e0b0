"""The registry of named transition feature maps, so a saved phase model names its map safely.

A STARHMM's ``feature_map`` is code; a model file must not choose code to run. A file therefore
records only a *name* from this registry, and loading looks the name up here (never importing
anything a file names). The built-in maps are registered at import: ``"identity"``,
``"transition_features"`` (:func:`models.phase.transition_features`, the bimanual task's map on
the phase state) and ``"sensed_transition_features"``
(:func:`models.phase.sensed_transition_features`, its map on the sensed state) and
``"sensed_dynamic_transition_features"`` (:func:`models.phase.sensed_dynamic_transition_features`,
the sensed state's map without level columns).
A user's own map is registered with :func:`register_feature_map` before saving (and again, in
the loading process, before loading), or passed to ``STARHMM.load(path, feature_map=...)``.
"""

from __future__ import annotations

import re
from collections.abc import Callable

import numpy as np

from models.phase._features import transition_features
from models.phase._sensed_model import (
    sensed_dynamic_transition_features,
    sensed_transition_features,
)

__all__ = [
    "FEATURE_MAPS",
    "feature_map_name",
    "identity_features",
    "register_feature_map",
    "resolve_feature_map",
]


def identity_features(features: np.ndarray) -> np.ndarray:
    """The identity feature map: the features themselves (what ``feature_map=None`` does).

    Parameters
    ----------
    features : ndarray, shape (T, df)

    Returns
    -------
    ndarray, shape (T, df)
        ``features`` unchanged.
    """
    return features


#: Registered feature maps, name -> function (read-only use; add with register_feature_map).
FEATURE_MAPS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "identity": identity_features,
    "transition_features": transition_features,
    "sensed_transition_features": sensed_transition_features,
    "sensed_dynamic_transition_features": sensed_dynamic_transition_features,
}
_BUILT_IN = frozenset(FEATURE_MAPS)
# files written before the registry recorded the built-in map by its import path: the exact
# strings are aliases (looked up, never imported)
_LEGACY = {"models.phase._features:transition_features": "transition_features"}
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]{0,99}")


def register_feature_map(name: str, fn: Callable[[np.ndarray], np.ndarray], *,
                         replace: bool = False) -> Callable:
    """Register a feature map under ``name`` so models using it can be saved and loaded.

    Parameters
    ----------
    name : str
        A short name (letters, digits, ``_``, ``.``, ``-``; starting with a letter or ``_``).
    fn : callable
        ``fn(features (T, df)) -> (T, dphi)``.
    replace : bool
        Re-bind a name already registered for another function (never a built-in name).

    Returns
    -------
    callable
        ``fn`` (so this can decorate a function).

    Raises
    ------
    TypeError
        ``name`` is not a string or ``fn`` is not callable.
    ValueError
        ``name`` is malformed, or already registered for another function and not
        ``replace`` (built-in names can never be re-bound).

    Examples
    --------
    >>> import numpy as np
    >>> from models.phase import FEATURE_MAPS, register_feature_map
    >>> def squares(f):
    ...     return f ** 2
    >>> register_feature_map("doc_squares", squares, replace=True) is squares
    True
    >>> FEATURE_MAPS["doc_squares"](np.array([[3.0]]))
    array([[9.]])
    """
    if not isinstance(name, str):
        raise TypeError(f"name must be a str, got {type(name).__name__} {name!r}")
    if not _NAME.fullmatch(name):
        raise ValueError(f"name must be 1-100 letters, digits, '_', '.' or '-' starting with a "
                         f"letter or '_', got {name!r}")
    if not callable(fn):
        raise TypeError(f"fn must be callable, got {type(fn).__name__}")
    if name in FEATURE_MAPS and FEATURE_MAPS[name] is not fn and (
            name in _BUILT_IN or not replace):
        kind = "a built-in" if name in _BUILT_IN else "another"
        raise ValueError(f"the feature map name {name!r} is already registered for {kind} "
                         f"function ({FEATURE_MAPS[name]!r}); choose another name")
    FEATURE_MAPS[name] = fn
    return fn


def feature_map_name(fn: Callable | None) -> str | None:
    """The registered name of a feature map (None for None), as written to a model file.

    Parameters
    ----------
    fn : callable or None
        A model's ``feature_map``.

    Returns
    -------
    str or None

    Raises
    ------
    ValueError
        ``fn`` is not registered.
    """
    if fn is None:
        return None
    for name, registered in FEATURE_MAPS.items():
        if registered is fn:
            return name
    raise ValueError(
        f"the feature_map {getattr(fn, '__qualname__', fn)!r} is not registered, so a file "
        "cannot name it: call models.phase.register_feature_map(name, fn) before saving; to "
        "load, register it the same way or pass it as STARHMM.load(path, feature_map=fn)"
    )


def resolve_feature_map(name: object, path: object) -> Callable | None:
    """The function a model file's recorded feature-map name stands for.

    Parameters
    ----------
    name : object
        The recorded name (None: no feature map).
    path : str or Path
        The file, named in error messages.

    Returns
    -------
    callable or None

    Raises
    ------
    ValueError
        Naming the file and the registered names, if ``name`` is not registered.
    """
    if name is None:
        return None
    if isinstance(name, str):
        name = _LEGACY.get(name, name)
        if name in FEATURE_MAPS:
            return FEATURE_MAPS[name]
    raise ValueError(
        f"{path}: its feature map {name!r} is not a registered feature map (registered: "
        f"{', '.join(sorted(FEATURE_MAPS))}); register it with "
        "models.phase.register_feature_map(name, fn) or pass feature_map= to load"
    )
