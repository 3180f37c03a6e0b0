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


def select_classifier(fs: float, signals, materials, regions, images=None, image_material=None,
                      grid: Sequence[dict] = CLASSIFIER_SELECTION_GRID,
                      seeds: Sequence[int] = range(4), executor: cf.Executor | None = None,
                      progress: bool = True) -> tuple[dict, np.ndarray]:
    """The grid setting of best leave-one-region-out accuracy on the learned strokes.

    Rule: the best mean accuracy over ``seeds`` (rounded to 6 decimals), ties to fewer
    ``n_words``, then to fewer ``n_components``, then to the earlier setting in ``grid``.

    Parameters
    ----------
    fs : float
        Sampling rate of ``signals``, Hz.
    signals : array_like, shape (n_strokes, n_samples)
        The learned strokes (one per pass), vibration signal (N).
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
        ``n_words`` and ``n_components``.
    seeds : sequence of int
        Codebook seeds (``random_state``) each setting is cross-validated with.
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
        If ``grid`` or ``seeds`` is empty, or a setting lacks ``n_words`` / ``n_components``
        (and as :func:`models.tactile.fold_accuracy` for the data).
    """
    from diagrams.executors import map_units

    grid = [dict(p) for p in grid]
    if not grid:
        raise ValueError("grid must hold at least one setting")
    missing = [p for p in grid if not {"n_words", "n_components"} <= set(p)]
    if missing:
        raise ValueError(f"grid settings must give n_words and n_components, got {missing[0]!r}")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must hold at least one seed")
    shared = {"fs": float(fs), "signals": np.asarray(signals, float),
              "materials": np.asarray(materials), "regions": np.asarray(regions),
              "images": images, "image_material": image_material, "seeds": seeds}
    desc = "classifier selection (settings)"
    if executor is None:  # here: the data's ValueError reaches the caller unwrapped
        means = np.array([_setting_accuracy(p, **shared)
                          for p in tqdm(grid, desc=desc, disable=not progress)], float)
    else:
        means = np.array(map_units(_setting_accuracy, grid, executor=executor, shared=shared,
                                   desc=desc, progress=progress, describe=_describe), float)
    best = max(range(len(grid)), key=lambda i: (round(float(means[i]), 6),
                                                -grid[i]["n_words"], -grid[i]["n_components"],
                                                -i))
    return dict(grid[best]), means
