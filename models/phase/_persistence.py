"""Saving and loading fitted STARHMM / ARHMM phase models: ``np.savez`` arrays + JSON metadata
(:mod:`models.persistence`, schema versioned, no pickle). The feature map is recorded by its
import path ``module:qualname`` and re-imported on load.

Schema 2 (this code) adds ``level_columns``; schema 1 files (no level columns) are not read.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from models.persistence import load_model, save_model

__all__ = ["save_phase_model", "load_phase_model", "json_safe"]

KIND, SCHEMA = "STARHMM", 2
_HYPER = ("n_restarts", "max_iter", "tol", "reg", "dynamics_reg", "transition_reg",
          "state_dependent", "transition_actions", "min_transition_count", "min_phase_length",
          "contact_columns", "level_variance")
_FITTED = ("n_states_in_", "n_actions_in_", "n_features_in_", "uses_features_",
           "log_likelihood_", "n_iter_", "converged_")


def save_phase_model(model, path: str | Path) -> Path:
    """Write a fitted :class:`models.phase.STARHMM` (or ARHMM) to ``path``.

    Parameters
    ----------
    model : STARHMM
        A fitted model. Its feature map, if any, is recorded as ``module:qualname``.
    path : str or Path
        Target file (npz + JSON metadata, :mod:`models.persistence`).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        If the model is not fitted.
    """
    if not hasattr(model, "dynamics_"):
        raise ValueError(f"this {type(model).__name__} is not fitted yet: call fit first")
    fmap = model.feature_map
    t = model.transitions_
    arrays = {"dynamics": model.dynamics_, "covariances": model.covariances_,
              "startprob": model.startprob_, "transition_mask": model.transition_mask_,
              "exit_weights": t.exit_weights, "entry_weights": t.entry_weights,
              "feature_mean": model.feature_mean_, "feature_scale": model.feature_scale_,
              "regressor_columns": model.regressor_columns_,
              "level_columns": model.level_columns_}
    hyper = {k: getattr(model, k) for k in _HYPER}
    if hyper["contact_columns"] is not None:
        hyper["contact_columns"] = [int(c) for c in hyper["contact_columns"]]
    meta = {"class": type(model).__name__, "n_phases": int(model.n_phases),
            "init": model.init if isinstance(model.init, str) else "kmeans", "hyper": hyper,
            "feature_map": None if fmap is None else f"{fmap.__module__}:{fmap.__qualname__}",
            "fitted": {k: getattr(model, k) for k in _FITTED}}
    return save_model(path, KIND, SCHEMA, arrays, json_safe(meta))


def load_phase_model(cls, path: str | Path, feature_map: Callable | None = None):
    """Read a model written by :func:`save_phase_model` as an instance of ``cls``.

    Parameters
    ----------
    cls : type
        :class:`models.phase.STARHMM` (reads both classes) or :class:`models.phase.ARHMM`
        (reads ARHMM files only).
    path : str or Path
        File written by :func:`save_phase_model`.
    feature_map : callable, optional
        Overrides the recorded feature map.

    Returns
    -------
    STARHMM
        The fitted model (``history_`` is empty).

    Raises
    ------
    ValueError
        On a wrong kind or schema, an ARHMM asked for a STARHMM file, or a recorded feature map
        that cannot be re-imported.
    """
    arrays, meta = load_model(path, KIND, SCHEMA)
    if feature_map is None and meta["feature_map"] is not None:
        feature_map = _import_callable(meta["feature_map"])
    if cls.__name__ != "STARHMM" and meta["class"] != cls.__name__:
        raise ValueError(f"{path} holds a {meta['class']}, not a {cls.__name__}")
    hyper = dict(meta["hyper"])
    hyper.setdefault("min_phase_length", 1)  # written before these hyper-parameters existed
    hyper.setdefault("dynamics_reg", 0.0)
    if cls.__name__ != "STARHMM":
        hyper.pop("state_dependent")
    model = cls(meta["n_phases"], feature_map=feature_map, init=meta["init"],
                transition_mask=arrays["transition_mask"],
                regressor_columns=arrays["regressor_columns"].tolist(),
                level_columns=arrays["level_columns"].tolist() or None, **hyper)
    model.transition_mask_ = arrays["transition_mask"].astype(bool)
    model._set_params({"dynamics": arrays["dynamics"], "cov": arrays["covariances"],
                       "start": arrays["startprob"], "exit": arrays["exit_weights"],
                       "entry": arrays["entry_weights"]})
    model.feature_mean_, model.feature_scale_ = arrays["feature_mean"], arrays["feature_scale"]
    model.regressor_columns_ = arrays["regressor_columns"].astype(np.int64)
    model.level_columns_ = arrays["level_columns"].astype(np.int64)
    for k, v in meta["fitted"].items():
        setattr(model, k, v)
    model.history_ = []
    return model


def json_safe(obj: object) -> object:
    """Convert numpy scalars, also inside dicts, lists and tuples, to plain JSON types.

    Parameters
    ----------
    obj : object
        A value, dict, list or tuple.

    Returns
    -------
    object
        The same structure with numpy scalars replaced by Python ones (tuples become lists).
    """
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj.item() if isinstance(obj, np.generic) else obj


def _import_callable(name: str) -> Callable:
    module, _, qual = name.partition(":")
    try:
        obj = importlib.import_module(module)
        for part in qual.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise ValueError(
            f"cannot re-import the feature map {name!r}: pass feature_map= to load"
        ) from exc
    if not callable(obj):
        raise ValueError(f"{name!r} is not callable: pass feature_map= to load")
    return obj
