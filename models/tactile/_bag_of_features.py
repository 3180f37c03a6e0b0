"""The tactile bag-of-features transformer: a stroke's vibration signal -> its histogram of
cepstrum words [1]_.

A scikit-learn style ``fit/transform`` wrapper, with npz + JSON persistence, around the
numerical core in :mod:`models.tactile._touch_features` (segments, power cepstra, the k-means
codebook and the word histograms).

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 6.4.2.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.persistence import (
    load_model,
    meta_choice,
    meta_scalar,
    require_arrays,
    require_kind,
    save_model,
)
from models.tactile._touch_features import (
    _segment_geometry,
    fit_codebook,
    power_cepstrum,
    segment_signal,
    word_histograms,
)
from models.validation import (
    check_array,
    check_flag,
    check_rng,
    check_scalar,
)

__all__ = ["TactileBagOfFeatures"]


class TactileBagOfFeatures:
    """Bag of cepstrum words for vibration strokes: one word histogram per stroke [1]_.

    Parameters
    ----------
    fs : float
        Sampling rate of the signals in Hz.
    n_words : int
        Codebook size (1000 in the thesis).
    segment_duration : float
        Segment length in seconds (0.05 in the thesis).
    overlap : float
        Overlap between segments in seconds (0.0125 in the thesis).
    n_coefficients : int, optional
        Number of cepstrum quefrencies kept (after dropping quefrency 0); all by default.
    log_compress : bool
        Describe segments by ``log(1 + C)`` instead of ``C`` before clustering. The thesis
        clusters ``C`` itself (default False); the compressed form keeps a few huge peaks from
        dominating the Euclidean k-means distance.
    n_iter : int
        k-means iterations.
    random_state : int or Generator, optional
        Random generator (or its seed) of the codebook initialisation.
    pass_samples : int, optional
        A signal is several passes of this many samples each, concatenated (e.g. the parallel
        passes of one region): each pass is segmented on its own (no segment straddles two
        passes) and the segments of all passes are pooled into one histogram. None (default):
        the whole signal is one pass.

    Attributes
    ----------
    codebook_ : numpy.ndarray, shape (n_words, n_dims)
        The words, in cepstrum space (``n_dims`` kept quefrencies).
    n_features_out_ : int
        ``n_words``.

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
       PhD thesis, TU Darmstadt, 2015, section 6.4.2.

    Examples
    --------
    Two strokes at 50 Hz and two at 120 Hz, one second each at 1 kHz; a two-word codebook puts
    each tone on its own word:

    >>> import numpy as np
    >>> from models.tactile import TactileBagOfFeatures
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(1000) / 1000.0
    >>> signals = np.array([np.sin(2 * np.pi * f * t) + 0.1 * rng.standard_normal(1000)
    ...                     for f in (50, 50, 120, 120)])
    >>> bag = TactileBagOfFeatures(fs=1000.0, n_words=2, random_state=0)
    >>> H = bag.fit_transform(signals)
    >>> bag.codebook_.shape, H.shape
    ((2, 25), (4, 2))
    >>> H
    array([[0., 1.],
           [0., 1.],
           [1., 0.],
           [1., 0.]])
    """

    _KIND = "TactileBagOfFeatures"
    _SCHEMA = 1

    def __init__(self, fs: float, n_words: int = 1000, segment_duration: float = 0.05,
                 overlap: float = 0.0125, n_coefficients: int | None = None,
                 log_compress: bool = False, n_iter: int = 20,
                 random_state: int | np.random.Generator | None = None,
                 pass_samples: int | None = None) -> None:
        self.fs = fs
        self.n_words = n_words
        self.segment_duration = segment_duration
        self.overlap = overlap
        self.n_coefficients = n_coefficients
        self.log_compress = log_compress
        self.n_iter = n_iter
        self.random_state = random_state
        self.pass_samples = pass_samples

    def segment_features(self, signal: np.ndarray) -> np.ndarray:
        """Cepstrum features of one signal, shape (n_segments, n_dims) (all passes pooled)."""
        if self.pass_samples is None:
            seg = segment_signal(signal, self.fs, self.segment_duration, self.overlap)
        else:
            x = check_array(signal, "signal", ndim=1)
            n = int(self.pass_samples)
            if x.shape[0] % n:
                raise ValueError(f"signal length ({x.shape[0]}) must be a multiple of "
                                 f"pass_samples ({n})")
            seg = np.vstack([segment_signal(p, self.fs, self.segment_duration, self.overlap)
                             for p in x.reshape(-1, n)])
        c = power_cepstrum(seg, self.n_coefficients)
        return np.log1p(c) if self.log_compress else c

    def _all_features(self, signals: Sequence[np.ndarray] | np.ndarray) -> list[np.ndarray]:
        self._check_params()
        if isinstance(signals, (str, bytes)) or not hasattr(signals, "__len__"):
            raise ValueError("signals must be a 2-D array (n_strokes, n_samples) or a list of 1-D "
                             f"arrays, got {type(signals).__name__}")
        if isinstance(signals, np.ndarray) and signals.ndim != 2:
            raise ValueError("signals must be a 2-D array (n_strokes, n_samples) or a list of 1-D "
                             f"arrays, got shape {signals.shape}")
        if len(signals) == 0:
            raise ValueError("signals must hold at least one stroke")
        if not isinstance(signals, np.ndarray) and any(np.ndim(s) == 0 for s in signals):
            raise ValueError("signals must be a 2-D array (n_strokes, n_samples) or a list of 1-D "
                             "arrays, got a list of numbers: wrap a single signal in a list")
        return [self.segment_features(s) for s in signals]

    def _check_params(self) -> None:
        """Check the hyper-parameters (at fit, before any work)."""
        _segment_geometry(self.fs, self.segment_duration, self.overlap)
        check_scalar(self.n_words, "n_words", kind=int, low=1)
        if self.n_coefficients is not None:
            check_scalar(self.n_coefficients, "n_coefficients", kind=int, low=1)
        check_flag(self.log_compress, "log_compress")
        check_scalar(self.n_iter, "n_iter", kind=int, low=1)
        if self.pass_samples is not None:
            check_scalar(self.pass_samples, "pass_samples", kind=int, low=1)
        if not isinstance(self.random_state, np.random.Generator):
            check_rng(self.random_state)

    def n_dims(self) -> int:
        """Dimension of the segment features (kept quefrencies) the hyper-parameters give."""
        seg, _ = _segment_geometry(self.fs, self.segment_duration, self.overlap)
        return seg // 2 if self.n_coefficients is None else int(self.n_coefficients)

    def fit(self, signals: Sequence[np.ndarray] | np.ndarray) -> TactileBagOfFeatures:
        """Learn the codebook from all segments of ``signals``.

        Parameters
        ----------
        signals : array_like, shape (n_strokes, n_samples), or a sequence of 1-D arrays
            One vibration signal per stroke, sampled at ``fs``.

        Returns
        -------
        TactileBagOfFeatures
            ``self``.
        """
        feats = self._all_features(signals)
        self.codebook_ = fit_codebook(np.vstack(feats), self.n_words, n_iter=self.n_iter,
                                      random_state=self.random_state)
        self.n_features_out_ = self.codebook_.shape[0]
        return self

    def transform(self, signals: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """Histograms, shape (n_strokes, n_words); rows sum to 1."""
        if not hasattr(self, "codebook_"):
            raise ValueError("TactileBagOfFeatures is not fitted: call fit first")
        return word_histograms(self._all_features(signals), self.codebook_)

    def fit_transform(self, signals: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """:meth:`fit`, then :meth:`transform` of the same signals (segmented once)."""
        feats = self._all_features(signals)
        self.codebook_ = fit_codebook(np.vstack(feats), self.n_words, n_iter=self.n_iter,
                                      random_state=self.random_state)
        self.n_features_out_ = self.codebook_.shape[0]
        return word_histograms(feats, self.codebook_)

    def to_arrays(self) -> tuple[dict[str, np.ndarray], dict]:
        """Arrays and JSON metadata describing the fitted transformer (for composite models)."""
        meta = {"fs": float(self.fs), "n_words": int(self.n_words),
                "segment_duration": float(self.segment_duration), "overlap": float(self.overlap),
                "n_coefficients": self.n_coefficients, "log_compress": bool(self.log_compress),
                "n_iter": int(self.n_iter)}
        if self.pass_samples is not None:
            meta["pass_samples"] = int(self.pass_samples)
        return {"codebook": self.codebook_}, meta

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], meta: dict,
                    path: str = "model file") -> TactileBagOfFeatures:
        """Rebuild a fitted transformer from the output of :meth:`to_arrays`.

        Raises
        ------
        ValueError
            Naming ``path``: a missing or invalid hyper-parameter, or a codebook whose shape
            disagrees with them.
        """
        if not isinstance(meta, dict):
            raise ValueError(f"{path}: the tactile bag metadata must be a JSON object")
        if "n_coefficients" not in meta:
            raise ValueError(f"{path}: metadata entry 'n_coefficients' is missing")
        obj = cls(fs=meta_scalar(meta, "fs", path, low=0.0, low_inclusive=False),
                  n_words=meta_scalar(meta, "n_words", path, kind=int, low=1),
                  segment_duration=meta_scalar(meta, "segment_duration", path, low=0.0,
                                               low_inclusive=False),
                  overlap=meta_scalar(meta, "overlap", path, low=0.0),
                  n_coefficients=None if meta["n_coefficients"] is None else meta_scalar(
                      meta, "n_coefficients", path, kind=int, low=1),
                  log_compress=meta_choice(meta, "log_compress", path, (True, False)),
                  n_iter=meta_scalar(meta, "n_iter", path, kind=int, low=1),
                  pass_samples=meta_scalar(meta, "pass_samples", path, kind=int, low=1)
                  if meta.get("pass_samples") is not None else None)
        try:
            n_dims = obj.n_dims()
        except ValueError as exc:
            raise ValueError(f"{path}: invalid metadata: {exc}") from exc
        require_arrays(arrays, path, {"codebook": (obj.n_words, n_dims)})
        require_kind(arrays, path, ("codebook",))
        obj.codebook_ = np.asarray(arrays["codebook"], dtype=float)
        obj.n_features_out_ = obj.codebook_.shape[0]
        return obj

    def save(self, path: str) -> None:
        """Write the fitted transformer to ``path`` (npz + JSON, :mod:`models.persistence`)."""
        if not hasattr(self, "codebook_"):
            raise ValueError("TactileBagOfFeatures is not fitted: call fit first")
        arrays, meta = self.to_arrays()
        save_model(path, self._KIND, self._SCHEMA, arrays, meta)

    @classmethod
    def load(cls, path: str) -> TactileBagOfFeatures:
        """Read a transformer written by :meth:`save`."""
        arrays, meta = load_model(path, cls._KIND, cls._SCHEMA)
        return cls.from_arrays(arrays, meta, str(path))
