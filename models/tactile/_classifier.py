"""Material classification from touch alone, with projections learned from vision [1]_.

Pipeline (Algorithm 6 of [1]_): tactile bag of cepstrum words -> standardisation -> learned
projection ``W`` (naive: identity; PCA; uMCA or WMCA against visual strip features) ->
1-nearest-neighbour classifier, or k-means clustering when no labels are given.
:class:`MaterialClassifier` learns and persists the whole pipeline (npz + JSON); the evaluation
core of the experiments of section 6.4.3 of [1]_ (1-NN accuracy, k-means, entropy) is in
:mod:`models.tactile._embedding_metrics`; :func:`fold_accuracy` cross-validates the whole
pipeline over folds of strokes (e.g. one stroke line of every surface left out), the way its
hyper-parameters are chosen.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 6.4.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.mca import MeanMCA, WeaklyPairedMCA
from models.persistence import (
    load_model,
    meta_choice,
    meta_scalar,
    require_arrays,
    require_kind,
    save_model,
)
from models.tactile._bag_of_features import TactileBagOfFeatures
from models.tactile._embedding_metrics import pairwise_sq_dists, pca_weights
from models.tactile._standardizer import FeatureStandardizer
from models.tactile._touch_features import word_histograms
from models.tactile._visual_features import StripLBPFeatures
from models.validation import (
    check_array,
    check_choice,
    check_flag,
    check_label_array,
    check_magnitude,
    check_rng,
    check_scalar,
)

__all__ = [
    "METHODS",
    "MaterialClassifier",
    "fold_accuracy",
]

#: Projection methods of the experiments.
METHODS = ("naive", "pca", "umca", "wmca")


class MaterialClassifier:
    """Learned touch-only material classifier: codebook, standardiser, projection, 1-NN [1]_.

    Parameters
    ----------
    fs : float
        Tactile sampling rate in Hz.
    method : {"naive", "pca", "umca", "wmca"}
        Projection learned at ``fit``; ``"umca"``/``"wmca"`` need images.
    n_components : int
        Output dimensionality q (ignored by ``"naive"``; uMCA uses ``min(q, g)``).
    n_words : int
        Codebook size (1000 in the thesis).
    segment_duration, overlap, n_coefficients, log_compress
        See :class:`~models.tactile.TactileBagOfFeatures`.
    n_strips : int
        Strips per image (32 in the thesis).
    random_state : int or Generator, optional
        Random generator (or its seed) of the codebook initialisation.

    Attributes
    ----------
    bag_ : TactileBagOfFeatures
    x_mean_, x_scale_ : numpy.ndarray, shape (n_words,)
        Standardisation of the histograms.
    proj_mean_ : numpy.ndarray, shape (n_words,)
    proj_weights_ : numpy.ndarray, shape (n_words, q)
    classes_ : numpy.ndarray, shape (n_classes,)
    train_embedding_ : numpy.ndarray, shape (n_train, q)
    train_labels_ : numpy.ndarray of int, shape (n_train,)
        Index into ``classes_``.
    temperature_ : float
        Distance scale of the scores (median leave-one-out nearest-neighbour distance).

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
       PhD thesis, TU Darmstadt, 2015, section 6.4 (Algorithm 6).

    Examples
    --------
    Three "materials" stroked three times each, told apart by their vibration frequency:

    >>> import numpy as np
    >>> from models.tactile import MaterialClassifier
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(1000) / 1000.0
    >>> def strokes(freqs):
    ...     return np.array([np.sin(2 * np.pi * f * t) + 0.2 * rng.standard_normal(t.size)
    ...                      for f in freqs])
    >>> signals = strokes(np.repeat([50.0, 120.0, 200.0], 3))
    >>> labels = np.repeat(["felt", "wood", "tile"], 3)
    >>> clf = MaterialClassifier(fs=1000.0, method="pca", n_components=2, n_words=6,
    ...                          random_state=0).fit(signals, labels)
    >>> clf.classes_, clf.train_embedding_.shape
    (array(['felt', 'tile', 'wood'], dtype='<U4'), (9, 2))
    >>> clf.predict(strokes([120.0, 50.0, 200.0]))
    array(['wood', 'felt', 'tile'], dtype='<U4')
    """

    _KIND = "MaterialClassifier"
    _SCHEMA = 1

    def __init__(self, fs: float, method: str = "umca", n_components: int = 16,
                 n_words: int = 1000, segment_duration: float = 0.05, overlap: float = 0.0125,
                 n_coefficients: int | None = None, log_compress: bool = False,
                 n_strips: int = 32,
                 random_state: int | np.random.Generator | None = None) -> None:
        self.fs = fs
        self.method = method
        self.n_components = n_components
        self.n_words = n_words
        self.segment_duration = segment_duration
        self.overlap = overlap
        self.n_coefficients = n_coefficients
        self.log_compress = log_compress
        self.n_strips = n_strips
        self.random_state = random_state

    # ------------------------------------------------------------------ learning
    def fit(self, signals: Sequence[np.ndarray] | np.ndarray, labels: np.ndarray,
            images: np.ndarray | None = None, image_groups: np.ndarray | None = None,
            stroke_groups: np.ndarray | None = None) -> MaterialClassifier:
        """Learn the pipeline.

        Parameters
        ----------
        signals : array_like (n_strokes, n_samples) or sequence of 1-D arrays
        labels : array_like, shape (n_strokes,)
            Material of each stroke (the 1-NN classes).
        images : array_like, shape (n_images, H, W), optional
            Needed by uMCA/WMCA.
        image_groups : array_like, shape (n_images,), optional
            Weak-pairing group of each image.
        stroke_groups : array_like, shape (n_strokes,), optional
            Weak-pairing group of each stroke (default: ``labels``).

        Returns
        -------
        MaterialClassifier
            ``self``.
        """
        if not isinstance(self.method, str) or self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        self._check_params()
        if isinstance(signals, (str, bytes)) or not hasattr(signals, "__len__"):
            raise ValueError("signals must be a 2-D array (n_strokes, n_samples) or a list of 1-D "
                             f"arrays, got {type(signals).__name__}")
        labels = check_label_array(labels, "labels", len(signals))
        if stroke_groups is not None:
            stroke_groups = check_label_array(stroke_groups, "stroke_groups", len(signals))
        if self.method in ("umca", "wmca") and image_groups is not None and images is not None:
            image_groups = check_label_array(image_groups, "image_groups", len(images))
        rng = check_rng(self.random_state)
        self.bag_ = TactileBagOfFeatures(
            self.fs, self.n_words, self.segment_duration, self.overlap,
            n_coefficients=self.n_coefficients, log_compress=self.log_compress, random_state=rng)
        H = self.bag_.fit_transform(signals)
        std = FeatureStandardizer().fit(H)
        self.x_mean_, self.x_scale_ = std.mean_, std.scale_
        X = std.transform(H)
        q = int(self.n_components)
        if self.method == "naive":
            self.proj_mean_, self.proj_weights_ = np.zeros(X.shape[1]), np.eye(X.shape[1])
        elif self.method == "pca":
            self.proj_mean_, self.proj_weights_ = pca_weights(X, q)
        else:
            if images is None or image_groups is None:
                raise ValueError(f"method {self.method!r} needs images and image_groups")
            groups = labels if stroke_groups is None else np.asarray(stroke_groups)
            V, strip_groups = StripLBPFeatures(self.n_strips).transform(images, image_groups)
            Y = FeatureStandardizer().fit_transform(V)
            if self.method == "umca":
                est = MeanMCA(min(q, len(np.unique(groups)))).fit(X, Y, groups, strip_groups)
            else:
                est = WeaklyPairedMCA(q).fit(X, Y, groups, strip_groups)
            self.proj_mean_, self.proj_weights_ = est.x_mean_, est.x_weights_
        self.classes_, self.train_labels_ = np.unique(labels, return_inverse=True)
        self.train_embedding_ = (X - self.proj_mean_) @ self.proj_weights_
        d = pairwise_sq_dists(self.train_embedding_, self.train_embedding_)
        np.fill_diagonal(d, np.inf)
        self.temperature_ = float(max(np.median(np.sqrt(d.min(axis=1))), 1e-12))
        return self

    def _check_params(self) -> None:
        """Check the hyper-parameters (at fit, before any work)."""
        check_choice(self.method, "method", METHODS)
        check_scalar(self.fs, "fs", low=0.0, low_inclusive=False)
        check_scalar(self.n_components, "n_components", kind=int, low=1)
        check_scalar(self.n_strips, "n_strips", kind=int, low=1)
        check_flag(self.log_compress, "log_compress")
        TactileBagOfFeatures(self.fs, self.n_words, self.segment_duration, self.overlap,
                             n_coefficients=self.n_coefficients, log_compress=self.log_compress,
                             random_state=self.random_state)._check_params()

    # ------------------------------------------------------------------ inference
    def _check_fitted(self) -> None:
        if not hasattr(self, "train_embedding_"):
            raise ValueError("MaterialClassifier is not fitted: call fit or load first")

    def word_counts(self, signal: np.ndarray) -> np.ndarray:
        """Word counts (n_words,) of one signal's segments: whole numbers, not normalised."""
        self._check_fitted()
        f = self.bag_.segment_features(signal)
        return np.rint(word_histograms([f], self.bag_.codebook_)[0] * len(f))

    def embed_histograms(self, H: np.ndarray) -> np.ndarray:
        """Normalised histograms (n, n_words) -> projected features (n, q)."""
        self._check_fitted()
        H = check_magnitude(check_array(H, "H", shape=(None, self.x_mean_.shape[0])), "H")
        return ((H - self.x_mean_) / self.x_scale_ - self.proj_mean_) @ self.proj_weights_

    def scores_from_histograms(self, H: np.ndarray) -> np.ndarray:
        """Class scores (n, n_classes), rows sum to 1; the argmax is the 1-NN class.

        ``score_c = softmax_c(-d_c / temperature_)`` with ``d_c`` the distance to the nearest
        training sample of class c.
        """
        z = self.embed_histograms(H)
        d = np.sqrt(pairwise_sq_dists(z, self.train_embedding_))
        n_c = len(self.classes_)
        dc = np.full((len(z), n_c), np.inf)
        for c in range(n_c):
            dc[:, c] = d[:, self.train_labels_ == c].min(axis=1)
        logits = -(dc - dc.min(axis=1, keepdims=True)) / self.temperature_
        e = np.exp(logits)
        return e / e.sum(axis=1, keepdims=True)

    def predict_scores(self, signals: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """Class scores (n_strokes, n_classes) of whole signals."""
        self._check_fitted()
        return self.scores_from_histograms(self.bag_.transform(signals))

    def predict(self, signals: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """Material label (an entry of ``classes_``) of each signal."""
        return self.classes_[self.predict_scores(signals).argmax(axis=1)]

    # ------------------------------------------------------------------ persistence
    def save(self, path: str) -> None:
        """Write everything needed for inference to one npz (+ JSON metadata)."""
        self._check_fitted()
        bag_arrays, bag_meta = self.bag_.to_arrays()
        arrays = {"codebook": bag_arrays["codebook"], "x_mean": self.x_mean_,
                  "x_scale": self.x_scale_, "proj_mean": self.proj_mean_,
                  "proj_weights": self.proj_weights_, "classes": self.classes_,
                  "train_embedding": self.train_embedding_, "train_labels": self.train_labels_}
        meta = {"bag": bag_meta, "method": self.method, "n_components": int(self.n_components),
                "n_strips": int(self.n_strips), "temperature": self.temperature_}
        save_model(path, self._KIND, self._SCHEMA, arrays, meta)

    @classmethod
    def load(cls, path: str) -> MaterialClassifier:
        """Read a classifier written by :meth:`save`; it can ``predict`` at once.

        Raises
        ------
        ValueError
            Naming the file: not a MaterialClassifier file, a missing or ill-shaped array, NaN
            values, invalid metadata, or arrays whose sizes disagree.
        """
        arrays, meta = load_model(path, cls._KIND, cls._SCHEMA)
        if "bag" not in meta:
            raise ValueError(f"{path}: metadata entry 'bag' is missing")
        require_arrays(arrays, path, {"codebook": (None, None)})
        bag = TactileBagOfFeatures.from_arrays({"codebook": arrays["codebook"]}, meta["bag"],
                                               str(path))
        obj = cls(fs=bag.fs, method=meta_choice(meta, "method", path, METHODS),
                  n_components=meta_scalar(meta, "n_components", path, kind=int, low=1),
                  n_words=bag.n_words, segment_duration=bag.segment_duration,
                  overlap=bag.overlap, n_coefficients=bag.n_coefficients,
                  log_compress=bag.log_compress,
                  n_strips=meta_scalar(meta, "n_strips", path, kind=int, low=1))
        obj.bag_ = bag
        w = bag.n_words
        require_arrays(arrays, path, {"x_mean": (w,), "x_scale": (w,), "proj_mean": (w,),
                                      "proj_weights": (w, None), "classes": (None,),
                                      "train_embedding": (None, None), "train_labels": (None,)})
        q, n_classes = arrays["proj_weights"].shape[1], arrays["classes"].shape[0]
        require_arrays(arrays, path, {"train_embedding": (None, q),
                                      "train_labels": (arrays["train_embedding"].shape[0],)})
        require_kind(arrays, path, ("x_mean", "x_scale", "proj_mean", "proj_weights",
                                    "train_embedding"))
        require_kind(arrays, path, ("train_labels",), "i")
        require_kind(arrays, path, ("classes",), "l")
        if np.any(arrays["x_scale"] <= 0):
            raise ValueError(f"{path}: array 'x_scale' must be > 0")
        labels = arrays["train_labels"]
        if n_classes == 0 or labels.size == 0 or labels.min() < 0 or labels.max() >= n_classes:
            raise ValueError(f"{path}: array 'train_labels' must index 'classes' "
                             f"(0 .. {n_classes - 1}) and be non-empty")
        for key in ("x_mean", "x_scale", "proj_mean", "proj_weights", "classes",
                    "train_embedding", "train_labels"):
            setattr(obj, key + "_", arrays[key])
        obj.temperature_ = meta_scalar(meta, "temperature", path, low=0.0, low_inclusive=False)
        return obj


def fold_accuracy(fs: float, params: dict, signals: np.ndarray, labels: np.ndarray,
                  folds: np.ndarray, images: np.ndarray | None = None,
                  image_groups: np.ndarray | None = None,
                  seeds: Sequence[int] = (0, 1, 2)) -> np.ndarray:
    """Leave-one-fold-out accuracy of a :class:`MaterialClassifier` with ``params``.

    For every fold value ``f`` the pipeline (codebook, standardisation, projection, 1-NN) is
    learned from the strokes with ``folds != f`` (and all images: vision is not what is held out)
    and predicts the strokes with ``folds == f``.

    Parameters
    ----------
    fs : float
        Sampling rate, Hz.
    params : dict
        ``MaterialClassifier`` keyword arguments (without ``fs`` and ``random_state``).
    signals : array_like, shape (n_strokes, n_samples)
    labels : array_like, shape (n_strokes,)
    folds : array_like, shape (n_strokes,)
        Fold of each stroke (e.g. its line on the surface); at least two distinct values.
    images, image_groups : optional
        As in :meth:`MaterialClassifier.fit`.
    seeds : sequence of int
        ``random_state`` of each repetition (codebook initialisation).

    Returns
    -------
    numpy.ndarray, shape (len(seeds),)
        Fraction of strokes predicted right, per seed.

    Examples
    --------
    Three strokes of each of three tones; fold ``f`` holds each tone's ``f``-th stroke:

    >>> import numpy as np
    >>> from models.tactile import fold_accuracy
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(1000) / 1000.0
    >>> freqs = np.repeat([50.0, 120.0, 200.0], 3)
    >>> signals = np.sin(2 * np.pi * freqs[:, None] * t) + 0.2 * rng.standard_normal((9, 1000))
    >>> fold_accuracy(1000.0, {"method": "naive", "n_words": 6}, signals, freqs,
    ...               folds=np.tile([0, 1, 2], 3), seeds=(0,))
    array([1.])
    """
    signals = check_array(signals, "signals", ndim=2, min_rows=2)
    labels = check_label_array(labels, "labels", signals.shape[0])
    folds = check_label_array(folds, "folds", signals.shape[0])
    if not isinstance(params, dict) or {"fs", "random_state"} & set(params):
        raise ValueError("params must be a dict of MaterialClassifier keyword arguments "
                         f"without fs and random_state, got {params!r}")
    seeds = [check_scalar(seed, "seeds[]", kind=int, low=0) for seed in seeds]
    if not seeds:
        raise ValueError("seeds must hold at least one seed")
    values = np.unique(folds)
    if len(values) < 2:
        raise ValueError(f"folds must hold at least two distinct values, got {values.tolist()}")
    out = np.zeros(len(seeds))
    for i, seed in enumerate(seeds):
        right = 0
        for f in values:
            test = folds == f
            clf = MaterialClassifier(fs, random_state=int(seed), **params)
            clf.fit(signals[~test], labels[~test], images, image_groups)
            right += int(np.sum(clf.predict(signals[test]) == labels[test]))
        out[i] = right / len(labels)
    return out
