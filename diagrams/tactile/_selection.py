"""Choosing the in-diagram material classifier's hyper-parameters on the learned data only.

:func:`select_classifier` runs leave-one-region-out cross-validation
(:func:`models.tactile.fold_accuracy`, the regions of the learned surfaces as folds, so the
parallel passes of a region stay together) for every setting of a grid
(:data:`CLASSIFIER_SELECTION_GRID` by default: uMCA / WMCA x 16 / 24 / 32 / 48 words x 2 / 4
components, 45 ms segment overlap) and picks the best mean accuracy over the codebook seeds, ties
to fewer words, then to fewer components. The held-out strokes a diagram later classifies
(:func:`diagrams.tactile.held_out_starts`) never enter it.
"""

from __future__ import annotations

import concurrent.futures as cf
from collections.abc import Sequence

import numpy as np
from tqdm import tqdm

from models.tactile import fold_accuracy
from models.validation import (
    check_array,
    check_label_array,
    check_positive_scalar,
    check_scalar,
)

__all__ = ["CLASSIFIER_SELECTION_GRID", "select_classifier"]

#: The settings :func:`select_classifier` compares by default (``MaterialClassifier`` keyword
#: arguments without ``fs`` and ``random_state``).
CLASSIFIER_SELECTION_GRID: tuple[dict, ...] = tuple(
    {"method": m, "n_components": q, "n_words": w, "overlap": 0.045}
    for m in ("umca", "wmca") for w in (16, 24, 32, 48) for q in (2, 4))


def _setting_accuracy(params: dict, *, fs: float, signals: np.ndarray, materials: np.ndarray,
                      regions: np.ndarray, images, image_material, seeds: list[int]) -> float:
    """Mean over ``seeds`` of the leave-one-region-out accuracy of one setting (a work unit)."""
    return float(fold_accuracy(fs, params, signals, materials, regions, images, image_material,
                               seeds=seeds).mean())


def _describe(params: dict) -> str:
    return f"setting {params}"


def _choose_setting(grid: Sequence[dict], means: Sequence[float]) -> int:
    """Index of the chosen setting: the best mean (rounded to 6 decimals), ties to fewer
    ``n_words``, then to fewer ``n_components``, then to the earlier setting of ``grid``.

    Parameters
    ----------
    grid : sequence of dict
        The settings, each with ``n_words`` and ``n_components``.
    means : sequence of float, shape (len(grid),)
        Mean accuracy of each setting.

    Returns
    -------
    int
        Position in ``grid`` of the chosen setting.

    Raises
    ------
    ValueError
        If ``grid`` is empty or ``means`` does not hold one value per setting.
    """
    if len(grid) == 0 or len(means) != len(grid):
        raise ValueError(f"means must hold one value per setting of a non-empty grid, got "
                         f"{len(means)} means for {len(grid)} settings")
    return max(range(len(grid)), key=lambda i: (round(float(means[i]), 6),
                                                -grid[i]["n_words"], -grid[i]["n_components"],
                                                -i))


def _check_grid(grid: Sequence[dict]) -> list[dict]:
    """Copies of the settings, with ``n_words`` and ``n_components`` checked positive ints."""
    grid = [dict(p) for p in grid]
    if not grid:
        raise ValueError("grid must hold at least one setting")
    for i, p in enumerate(grid):
        if not {"n_words", "n_components"} <= set(p):
            raise ValueError(f"grid settings must give n_words and n_components, got "
                             f"grid[{i}] = {p!r}")
        for key in ("n_words", "n_components"):
            p[key] = check_scalar(p[key], f"grid[{i}]['{key}']", kind=int, low=1)
    return grid


def select_classifier(fs: float, signals, materials, regions, images=None, image_material=None,
                      grid: Sequence[dict] = CLASSIFIER_SELECTION_GRID,
                      seeds: Sequence[int] = range(4), executor: cf.Executor | None = None,
                      progress: bool = True) -> tuple[dict, np.ndarray]:
    """The grid setting of best leave-one-region-out accuracy on the learned strokes.

    Rule (:func:`_choose_setting`): the best mean accuracy over ``seeds`` (rounded to 6
    decimals), ties to fewer ``n_words``, then to fewer ``n_components``, then to the earlier
    setting in ``grid``.

    Parameters
    ----------
    fs : float
        Sampling rate of ``signals``, Hz (> 0).
    signals : array_like, shape (n_strokes, n_samples)
        The learned strokes (one per pass, at least two), vibration signal (N).
    materials : array_like, shape (n_strokes,)
        Material label of each stroke.
    regions : array_like, shape (n_strokes,)
        Region of each stroke on its surface: the folds (at least two distinct values).
    images : array_like, shape (n_images, height, width), optional
        Surface images for the visual projection (every fold learns from all of them).
    image_material : array_like, shape (n_images,), optional
        Material label of each image.
    grid : sequence of dict
        ``MaterialClassifier`` keyword arguments (without ``fs`` and ``random_state``), each with
        ``n_words`` and ``n_components`` (positive ints).
    seeds : sequence of int
        Codebook seeds (``random_state``, non-negative ints) each setting is cross-validated
        with.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Where the settings are evaluated (:func:`diagrams.executors.map_units`, one unit per
        setting); default: serially in this process. The result does not depend on it.
    progress : bool
        A ``tqdm`` bar over the settings.

    Returns
    -------
    best : dict
        A copy of the chosen setting of ``grid``.
    means : numpy.ndarray, shape (len(grid),)
        Mean cross-validated accuracy (fraction of strokes named right) of each setting.

    Raises
    ------
    ValueError
        If ``fs`` is not a finite number > 0; ``signals`` is not a finite 2-D array of at least
        two rows; ``materials`` or ``regions`` is not one label per stroke; ``regions`` holds
        fewer than two distinct values; ``grid`` or ``seeds`` is empty; a seed is not an
        integer >= 0; a setting lacks ``n_words`` / ``n_components`` or one of them is not an
        integer >= 1; and, serially (``executor`` None or a ``SerialExecutor``), as
        :func:`models.tactile.fold_accuracy` for the rest (``images``, ``image_material``, the
        settings' other keys).
    TypeError
        If ``fs``, a seed, ``n_words`` or ``n_components`` is not a real number.
    diagrams.executors.UnitError
        With another ``executor``, if a setting's evaluation fails (the data's ``ValueError``
        is its ``__cause__``).
    """
    from diagrams.executors import SerialExecutor, map_units

    fs = check_positive_scalar(fs, "fs")
    signals = check_array(signals, "signals", ndim=2, min_rows=2)
    n = signals.shape[0]
    materials = check_label_array(materials, "materials", n)
    regions = check_label_array(regions, "regions", n)
    if len(np.unique(regions)) < 2:
        raise ValueError(f"regions must hold at least two distinct values (the folds), got "
                         f"{np.unique(regions).tolist()}")
    grid = _check_grid(grid)
    seeds = [check_scalar(s, f"seeds[{i}]", kind=int, low=0) for i, s in enumerate(seeds)]
    if not seeds:
        raise ValueError("seeds must hold at least one seed")
    shared = {"fs": fs, "signals": signals, "materials": materials, "regions": regions,
              "images": images, "image_material": image_material, "seeds": seeds}
    desc = "classifier selection (settings)"
    if executor is None or isinstance(executor, SerialExecutor):
        # Not map_units: its serial path runs in this process too but wraps every error of a
        # unit in a UnitError (a RuntimeError); here the data's ValueError reaches the caller
        # as itself, as the Raises section says.
        means = np.array([_setting_accuracy(p, **shared)
                          for p in tqdm(grid, desc=desc, disable=not progress)], float)
    else:
        # retries=0: an evaluation is deterministic, so a retry of a failed unit fails again
        means = np.array(map_units(_setting_accuracy, grid, executor=executor, shared=shared,
                                   desc=desc, progress=progress, describe=_describe,
                                   retries=0), float)
    return dict(grid[_choose_setting(grid, means)]), means
