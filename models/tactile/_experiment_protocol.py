"""The protocol of the thesis' three tactile experiments: data, features, splits, scores.

Experiments (each repeated with a new seed per repetition, for every q of a list):

1. Performance: a random half of each material's strokes and images is the learning set, weakly
   paired by material (g = n_materials); the other half of the strokes is the testing set.
   Leave-one-out 1-NN classification accuracy and k-means clustering (c = n_materials) scored by
   the conditional entropy H(material | cluster) in bits (Algorithm 6).
2. Generalisation: learn on all data of 10 random materials (g = 10); test on the strokes of the
   other materials (leave-one-out 1-NN).
3. Robustness: as 1, but the samples (strokes and visual strips) are allocated to g = n_materials
   groups at random, so every group mixes materials. The thesis: "the testing set is the same as
   in the first experiment": repetition r of experiment 3 uses the learning halves and the
   testing strokes of repetition r of experiment 1 (:func:`split_rng`), and only the groups
   differ, so the experiment-3 minus experiment-1 accuracy is a paired difference
   (:func:`paired_drop`). All learning samples are re-allocated (the thesis mixes every group),
   in balanced groups so that all g groups exist in both modalities.

Features are computed once per data set (:func:`compute_features`, [1]_ section 6.4.2): the
codebook is learned without labels from the segments of all strokes, and every feature dimension
is standardised over all samples. Methods: ``"naive"`` (standardised histograms, no projection),
``"pca"``, ``"umca"`` (q capped at g) and ``"wmca"``; further projections (e.g. a CCA baseline)
can be passed to :func:`evaluate_split` as functions.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Sections 6.4.2-6.4.3.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from models.mca import MeanMCA, WeaklyPairedMCA
from models.persistence import UNREADABLE_FILE_ERRORS
from models.tactile._bag_of_features import TactileBagOfFeatures
from models.tactile._classifier import METHODS
from models.tactile._embedding_metrics import (
    conditional_entropy,
    kmeans_labels,
    loo_nn_accuracy,
    pca_weights,
)
from models.tactile._standardizer import FeatureStandardizer
from models.tactile._synthetic_materials import make_materials_dataset
from models.tactile._visual_features import StripLBPFeatures
from models.validation import check_scalar

__all__ = [
    "compute_features",
    "evaluate_split",
    "load_materials_dataset",
    "make_split",
    "paired_drop",
    "run_experiment",
    "split_rng",
    "with_robot_level",
]

#: Arrays a data-set npz must hold (the full layout: ``DATASET_LAYOUT``).
_REQUIRED = ("tactile_signals", "tactile_fs", "stroke_material", "images", "image_material")

#: A projection learned from (X_learn, Y_learn, gx, gy, q_max, rng): (x mean (d,), weights (d, q)).
_Projection = Callable[..., tuple[np.ndarray, np.ndarray]]


def load_materials_dataset(path: str | Path | None = None, seed: int = 0, small: bool = False,
                           **synthetic: float) -> dict[str, np.ndarray]:
    """Read a materials data-set npz, or generate the synthetic one.

    Parameters
    ----------
    path : str or Path, optional
        An npz with the arrays of ``DATASET_LAYOUT`` (``synthetic`` defaults to False). Without
        it the seeded generator ``make_materials_dataset`` is used.
    seed : int
        Seed of the synthetic set.
    small : bool
        Synthetic only: 6 materials, 8 surfaces, 1 s strokes, 96 x 96 images (for tests).
    **synthetic
        Further keyword arguments of ``make_materials_dataset`` (e.g. ``hum_level``).

    Returns
    -------
    dict of str to ndarray
        The data set's arrays.
    """
    if path is None:
        if small:
            return make_materials_dataset(n_materials=6, n_surfaces=8, n_similar=1,
                                          duration=1.0, image_shape=(96, 96), random_state=seed,
                                          **synthetic)
        return make_materials_dataset(random_state=seed, **synthetic)
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such data-set file")
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError("a bare .npy array, not an .npz of named arrays")
        with data:
            ds = {k: data[k] for k in data.files}
    except (ValueError, *UNREADABLE_FILE_ERRORS) as exc:
        raise ValueError(f"{path} is not a readable materials data set (.npz): {exc}") from exc
    missing = [k for k in _REQUIRED if k not in ds]
    if missing:
        raise ValueError(f"path {str(path)!r} lacks the arrays {missing} (see DATASET_LAYOUT)")
    _check_dataset(ds, path)
    ds.setdefault("synthetic", np.array(False))
    return ds


def _check_dataset(ds: dict[str, np.ndarray], path: Path) -> None:
    """Shapes, kinds and finiteness of a data set's required arrays; ValueError naming the file."""
    sig, im = ds["tactile_signals"], ds["images"]
    problems = []
    if sig.ndim != 2 or sig.shape[0] < 1 or sig.dtype.kind not in "fiu":
        problems.append(f"tactile_signals must be a numeric (n_strokes, n_samples) array, got "
                        f"{sig.dtype} {sig.shape}")
    elif not np.all(np.isfinite(sig)):
        problems.append("tactile_signals contains NaN or infinite values")
    fs = ds["tactile_fs"]
    if fs.shape != () or fs.dtype.kind not in "fiu" or not np.isfinite(fs) or not fs > 0:
        problems.append(f"tactile_fs must be one positive number, got {fs!r}")
    if im.ndim != 3 or im.shape[0] < 1 or im.dtype.kind not in "fiu":
        problems.append(f"images must be a numeric (n_images, H, W) array, got {im.dtype} "
                        f"{im.shape}")
    elif im.dtype.kind == "f" and not np.all(np.isfinite(im)):
        problems.append("images contains NaN or infinite values")
    for key, n in (("stroke_material", sig.shape[0] if sig.ndim else 0),
                   ("image_material", im.shape[0] if im.ndim else 0)):
        lab = ds[key]
        if lab.shape != (n,) or lab.dtype.kind not in "iuUS":
            problems.append(f"{key} must hold {n} integer or string labels, got {lab.dtype} "
                            f"{lab.shape}")
    if problems:
        raise ValueError(f"{path}: " + "; ".join(problems))


def with_robot_level(ds: dict, level: float) -> dict[str, np.ndarray]:
    """The data set with its robot vibration at ``level`` times the data set's level-1 rule.

    Simulated data sets (``diagrams.tactile``) store the noise-free texture signal
    (``tactile_texture``) and the robot's vibration at level 1 (``tactile_robot``) apart;
    ``tactile_signals`` becomes ``tactile_texture + level * tactile_robot`` (float32, as stored).

    Raises
    ------
    ValueError
        When ``ds`` lacks ``tactile_texture`` / ``tactile_robot``, or ``level`` < 0.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import with_robot_level
    >>> ds = {"tactile_texture": np.ones((1, 3), np.float32),
    ...       "tactile_robot": np.full((1, 3), 2.0, np.float32)}
    >>> with_robot_level(ds, 0.5)["tactile_signals"]
    array([[2., 2., 2.]], dtype=float32)
    """
    level = check_scalar(level, "level", low=0.0)
    missing = [k for k in ("tactile_texture", "tactile_robot") if k not in ds]
    if missing:
        raise ValueError(f"ds lacks {missing}: only a simulated data set (diagrams.tactile) "
                         "stores the texture and the robot vibration apart")
    out = dict(ds)
    out["tactile_signals"] = (ds["tactile_texture"].astype(float)
                              + level * ds["tactile_robot"].astype(float)).astype(np.float32)
    return out


def compute_features(ds: dict, n_words: int = 1000, n_strips: int = 32, seed: int = 0,
                     log_compress: bool = False, overlap: float = 0.0125,
                     n_coefficients: int | None = None) -> dict[str, np.ndarray]:
    """Standardised tactile histograms and visual strip features of a data set.

    When ``ds`` holds ``tactile_pass_samples`` (a region's signal is several passes), each pass
    is segmented on its own and a region's segments are pooled into one histogram.

    Returns
    -------
    dict
        ``X`` (n_strokes, n_words), ``Y`` (n_images * n_strips, 58), ``stroke_material``
        (n_strokes,), ``strip_image`` and ``strip_material`` (n_images * n_strips,), and the
        seconds spent on each modality (``tactile_seconds``, ``visual_seconds``).
    """
    for key in _REQUIRED:
        if key not in ds:
            raise ValueError(f"ds lacks the array {key!r} (see DATASET_LAYOUT)")
    check_scalar(n_strips, "n_strips", kind=int, low=1)
    check_scalar(seed, "seed", kind=int, low=0)
    t0 = time.perf_counter()
    pass_samples = int(ds["tactile_pass_samples"]) if "tactile_pass_samples" in ds else None
    bag = TactileBagOfFeatures(float(ds["tactile_fs"]), n_words=n_words, overlap=overlap,
                               n_coefficients=n_coefficients, log_compress=log_compress,
                               random_state=seed, pass_samples=pass_samples)
    H = bag.fit_transform(list(ds["tactile_signals"]))
    t1 = time.perf_counter()
    V, strip_image = StripLBPFeatures(n_strips).transform(ds["images"],
                                                          np.arange(len(ds["images"])))
    t2 = time.perf_counter()
    return {"X": FeatureStandardizer().fit_transform(H),
            "Y": FeatureStandardizer().fit_transform(V),
            "stroke_material": np.asarray(ds["stroke_material"]),
            "strip_image": strip_image,
            "strip_material": np.asarray(ds["image_material"])[strip_image],
            "tactile_seconds": t1 - t0, "visual_seconds": t2 - t1}


def _half(rng: np.random.Generator, labels: np.ndarray) -> np.ndarray:
    """Boolean mask: a random half (rounded at random) of the items of every label."""
    mask = np.zeros(len(labels), dtype=bool)
    for lab in np.unique(labels):
        idx = rng.permutation(np.flatnonzero(labels == lab))
        n = len(idx) // 2 + (int(rng.integers(0, 2)) if len(idx) % 2 else 0)
        mask[idx[:max(n, 1)]] = True
    return mask


def make_split(exp: int, F: dict, rng: np.random.Generator, n_learned: int = 10) -> dict:
    """Learning/testing indices and weak-pairing groups for experiment 1, 2 or 3.

    Experiments 1 and 3 draw the learning halves with the same first draws of ``rng``, so a
    generator seeded alike gives both the same learning and testing samples; experiment 3 then
    re-allocates every learning stroke and strip to a random balanced group. Experiment 2 learns
    ``min(n_learned, n_materials - 2)`` random materials.

    Returns
    -------
    dict
        ``x_idx`` (learning strokes), ``y_idx`` (learning strips), ``gx`` and ``gy`` (their
        groups) and ``test_idx`` (testing strokes), integer arrays.
    """
    sm, im = F["stroke_material"], F["strip_material"]
    image_material = np.array([im[F["strip_image"] == i][0] for i in np.unique(F["strip_image"])])
    mats = np.unique(sm)
    if exp in (1, 3):
        learn_s = _half(rng, sm)
        learn_i = _half(rng, image_material)
        gx, gi = sm[learn_s], image_material[learn_i]
        if exp == 3:  # samples (strokes, strips) allocated at random to g groups, none empty
            gx = rng.permutation(np.arange(learn_s.sum()) % len(mats))
    elif exp == 2:
        learned = rng.choice(mats, size=min(n_learned, len(mats) - 2), replace=False)
        learn_s = np.isin(sm, learned)
        learn_i = np.isin(image_material, learned)
        gx, gi = sm[learn_s], image_material[learn_i]
    else:
        raise ValueError(f"exp must be 1, 2 or 3, got {exp!r}")
    strip_sel = learn_i[F["strip_image"]]
    if exp == 3:
        gy = rng.permutation(np.arange(strip_sel.sum()) % len(mats))
    else:
        gy = np.repeat(gi, np.bincount(F["strip_image"])[learn_i])  # strips follow their image
    return {"x_idx": np.flatnonzero(learn_s), "y_idx": np.flatnonzero(strip_sel), "gx": gx,
            "gy": gy, "test_idx": np.flatnonzero(~learn_s)}


def split_rng(exp: int, seed: int, repetition: int) -> np.random.Generator:
    """Generator of one repetition's split: experiment 3 shares experiment 1's (paired halves)."""
    return np.random.default_rng([seed, 1 if exp == 3 else exp, repetition])


def evaluate_split(F: dict, split: dict, qs: list[int], rng: np.random.Generator,
                   methods: tuple[str, ...], clustering: bool, n_clusters: int,
                   anneal_to_zero: bool = False,
                   projections: dict[str, _Projection] | None = None) -> dict:
    """Accuracy (and entropy) per method and q for one split; learning times in seconds.

    Parameters
    ----------
    F : dict
        Features of :func:`compute_features`.
    split : dict
        A split of :func:`make_split`.
    qs : list of int
        Output dimensions to score.
    rng : numpy.random.Generator
        Draws of k-means and of the ``projections``.
    methods : tuple of str
        Names among ``METHODS`` and the keys of ``projections``.
    clustering : bool
        Also score k-means clusters (``n_clusters``) by H(material | cluster).
    anneal_to_zero : bool
        Passed to ``WeaklyPairedMCA``, which is fitted anew for every q (Algorithm 5 takes q as
        input: the pairing is inferred with the q-dimensional projections).
    projections : dict of str to callable, optional
        Further methods: ``fit(X_learn, Y_learn, gx, gy, q_max, rng) -> (mean, weights)``, a
        projection nested in q (the first q columns of ``weights``).

    Returns
    -------
    dict
        Per method ``accuracy`` and ``entropy`` (lists over ``qs``; ``naive`` scored once),
        ``seconds``; for ``"wmca"`` also ``pairing`` (fraction of its inferred pairs joining one
        material, per q) and ``pairing_chance`` (a stroke paired with a random strip of its
        group).
    """
    projections = dict(projections or {})
    if isinstance(qs, (str, bytes)) or len(qs) == 0:
        raise ValueError(f"qs must be a non-empty list of output dimensions, got {qs!r}")
    qs = [check_scalar(q, "qs[]", kind=int, low=1) for q in qs]
    unknown = [m for m in methods if m not in METHODS and m not in projections]
    if unknown:
        raise ValueError(f"methods must be among {METHODS} or the keys of projections, got "
                         f"{unknown}")
    X, Y = F["X"], F["Y"]
    Xl, Yl = X[split["x_idx"]], Y[split["y_idx"]]
    gx, gy = split["gx"], split["gy"]
    Xt, lt = X[split["test_idx"]], F["stroke_material"][split["test_idx"]]
    g = len(np.unique(gx))
    out = {m: {"accuracy": [], "entropy": [], "seconds": []} for m in methods}
    if "wmca" in methods:
        out["wmca"]["pairing"] = []
        xm = F["stroke_material"][split["x_idx"]]
        ym = F["strip_material"][split["y_idx"]]
        out["wmca"]["pairing_chance"] = float(np.mean(
            [np.mean(ym[gy == gx[k]] == xm[k]) for k in range(len(xm))]))

    def score(m: str, Z: np.ndarray) -> None:
        out[m]["accuracy"].append(loo_nn_accuracy(Z, lt))
        if clustering:
            c = kmeans_labels(Z, n_clusters, n_init=3, random_state=rng)
            out[m]["entropy"].append(conditional_entropy(lt, c))

    q_max = max(qs)
    nested = {}
    if "naive" in methods:  # q-independent: scored once
        score("naive", Xt)
        out["naive"]["seconds"].append(0.0)
    if "pca" in methods:
        t = time.perf_counter()
        nested["pca"] = pca_weights(Xl, min(q_max, min(Xl.shape)))
        out["pca"]["seconds"].append(time.perf_counter() - t)
    if "umca" in methods:
        t = time.perf_counter()
        u = MeanMCA(min(q_max, g)).fit(Xl, Yl, gx, gy)
        out["umca"]["seconds"].append(time.perf_counter() - t)
        nested["umca"] = (u.x_mean_, u.x_weights_)
    for m, fit in projections.items():
        if m in methods:
            t = time.perf_counter()
            nested[m] = fit(Xl, Yl, gx, gy, min(q_max, Yl.shape[1], len(Xl) - 1), rng)
            out[m]["seconds"].append(time.perf_counter() - t)
    for q in qs:
        for m, (mean, w) in nested.items():
            score(m, (Xt - mean) @ w[:, :min(q, w.shape[1])])
        if "wmca" in methods:
            t = time.perf_counter()
            w = WeaklyPairedMCA(min(q, len(Xl), Yl.shape[1]),
                                anneal_to_zero=anneal_to_zero).fit(Xl, Yl, gx, gy)
            out["wmca"]["seconds"].append(time.perf_counter() - t)
            out["wmca"]["pairing"].append(float(np.mean(xm[w.x_pairs_] == ym[w.y_pairs_])))
            score("wmca", w.transform(Xt))
    return out


def _repetition(r: int, exp: int, F: dict, qs: list[int], seed: int, methods: tuple[str, ...],
                anneal_to_zero: bool, projections: dict[str, _Projection] | None) -> dict:
    """Repetition ``r`` of experiment ``exp``: its split (seeded by ``r``) and scores."""
    rng = split_rng(exp, seed, r)
    split = make_split(exp, F, rng)
    n_clusters = len(np.unique(F["stroke_material"][split["test_idx"]]))
    return evaluate_split(F, split, qs, rng, methods, clustering=(exp == 1),
                          n_clusters=n_clusters, anneal_to_zero=anneal_to_zero,
                          projections=projections)


def run_experiment(exp: int, F: dict, qs: list[int], repetitions: int, seed: int,
                   methods: tuple[str, ...] = METHODS,
                   progress: Callable[[Iterable], Iterable] | None = None,
                   anneal_to_zero: bool = False,
                   projections: dict[str, _Projection] | None = None,
                   map_fn: Callable[[Callable, Iterable], Iterable] = map) -> dict:
    """Mean and standard error over repetitions of accuracy (and entropy for exp 1) per q.

    ``progress`` wraps the repetitions (e.g. ``tqdm``). ``map_fn(function, repetitions)`` runs
    the repetitions and returns their results in order: ``map`` by default, or a parallel map
    (the function is picklable; each repetition is seeded by its index through
    :func:`split_rng`, so the results do not depend on where it runs). Every method's entry holds
    ``accuracy`` (and ``entropy``, ``pairing``) as ``{"mean": [...], "sem": [...]}`` over
    ``qs``, ``learning_ms_median`` and ``_accuracy_runs`` (repetitions, len(qs)) for
    :func:`paired_drop`.
    """
    n_mat = len(np.unique(F["stroke_material"]))
    reps = range(repetitions) if progress is None else progress(range(repetitions))
    unit = functools.partial(_repetition, exp=exp, F=F, qs=qs, seed=seed, methods=methods,
                             anneal_to_zero=anneal_to_zero, projections=projections)
    runs = list(map_fn(unit, reps))
    res = {"qs": qs, "n_materials": n_mat, "repetitions": repetitions, "methods": {}}
    for m in methods:
        entry = {}
        for key in ("accuracy", "entropy", "pairing"):
            if key not in runs[0][m]:
                continue
            vals = np.array([run[m][key] for run in runs], dtype=float)
            if vals.size == 0 or vals.shape[1] == 0:
                continue
            if m == "naive":
                vals = np.repeat(vals, len(qs), axis=1)
            entry[key] = {"mean": vals.mean(0).tolist(),
                          "sem": (vals.std(0, ddof=1) / np.sqrt(len(vals))).tolist()
                          if len(vals) > 1 else [0.0] * len(qs)}
            if key == "accuracy":  # per repetition, for paired differences
                entry["_accuracy_runs"] = vals
        if "pairing_chance" in runs[0][m]:
            entry["pairing_chance"] = float(np.mean([run[m]["pairing_chance"] for run in runs]))
        secs = np.concatenate([run[m]["seconds"] for run in runs])
        entry["learning_ms_median"] = float(np.median(secs) * 1e3)
        res["methods"][m] = entry
    return res


def paired_drop(results: dict) -> dict:
    """Experiment 3 minus experiment 1 accuracy per method, paired over repetitions.

    ``results`` holds ``experiment_1`` and ``experiment_3`` of :func:`run_experiment`.
    Repetition r of both experiments has the same learning and testing samples
    (:func:`split_rng`), so the difference per repetition is taken at each experiment's best q
    (``best_q``) and at experiment 1's best q (``at_exp1_q``); means and standard errors in
    accuracy (fractions).
    """
    e1, e3 = results["experiment_1"], results["experiment_3"]
    qs = e1["qs"]
    out = {}
    for m in e1["methods"]:
        a1, a3 = e1["methods"][m]["_accuracy_runs"], e3["methods"][m]["_accuracy_runs"]
        i1 = int(np.argmax(a1.mean(0)))
        i3 = int(np.argmax(a3.mean(0)))
        n = min(len(a1), len(a3))
        entry = {"q_exp1": int(qs[i1]), "q_exp3": int(qs[i3]), "repetitions": n}
        for key, d in (("best_q", a3[:n, i3] - a1[:n, i1]), ("at_exp1_q", a3[:n, i1] - a1[:n, i1])):
            entry[key] = {"mean": float(d.mean()),
                          "sem": float(d.std(ddof=1) / np.sqrt(n)) if n > 1 else 0.0}
        out[m] = entry
    return out
