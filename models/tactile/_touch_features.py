"""Tactile bag of features (Kroemer thesis, section 6.4.2).

A stroke's vibration signal is cut into centred segments of 50 ms with overlap; each segment is
described by its power cepstrum ``C(z) = |F(log |F(z)|^2)|^2``; a k-means codebook partitions the
cepstrum space into words; a stroke becomes the normalised histogram of its segments' words.

Pure numpy/scipy. The numerical core is made of functions (:func:`segment_signal`,
:func:`power_cepstrum`, :func:`fit_codebook`, :func:`word_histograms`); the
:class:`TactileBagOfFeatures` transformer wraps them in a scikit-learn style ``fit/transform``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.cluster.vq import vq

from models.persistence import load_model, save_model
from models.validation import check_array, check_positive, check_rng

__all__ = [
    "segment_signal",
    "power_cepstrum",
    "fit_codebook",
    "word_histograms",
    "TactileBagOfFeatures",
]


def _segment_geometry(fs: float, segment_duration: float, overlap: float) -> tuple[int, int]:
    """Return ``(segment_length, hop)`` in samples."""
    seg = int(round(segment_duration * fs))
    hop = int(round((segment_duration - overlap) * fs))
    if seg < 4:
        raise ValueError(f"segment_duration * fs must be >= 4 samples, got {seg}")
    if hop < 1 or hop > seg:
        raise ValueError(
            f"overlap must be in [0, segment_duration); got overlap={overlap}, "
            f"segment_duration={segment_duration}"
        )
    return seg, hop


def segment_signal(
    signal: np.ndarray, fs: float, segment_duration: float = 0.05, overlap: float = 0.0125
) -> np.ndarray:
    """Cut a signal into overlapping segments and centre each one (subtract its mean).

    Parameters
    ----------
    signal : array_like, shape (n_samples,)
        Vibration signal (any unit).
    fs : float
        Sampling rate in Hz.
    segment_duration : float
        Segment length in seconds (seed: 50 ms).
    overlap : float
        Overlap between consecutive segments in seconds (seed: 12.5 ms).

    Returns
    -------
    numpy.ndarray, shape (n_segments, segment_length)
        Centred segments; ``n_segments = 1 + (n_samples - segment_length) // hop``.
    """
    x = check_array(signal, "signal", ndim=1)
    fs = float(check_positive(fs, "fs"))
    seg, hop = _segment_geometry(fs, segment_duration, overlap)
    if x.shape[0] < seg:
        raise ValueError(
            f"signal must have at least one segment of {seg} samples "
            f"({segment_duration} s at {fs} Hz), got {x.shape[0]} samples"
        )
    windows = np.lib.stride_tricks.sliding_window_view(x, seg)[::hop]
    return windows - windows.mean(axis=1, keepdims=True)


def power_cepstrum(segments: np.ndarray, n_coefficients: int | None = None,
                   drop_zeroth: bool = True) -> np.ndarray:
    """Power cepstrum ``|F(log |F(z)|^2)|^2`` of each row, vectorised over segments.

    The log power spectrum of a real segment is real and even, so its Fourier transform is real
    and even too: only the first ``segment_length // 2 + 1`` quefrencies are independent and
    returned. A relative floor (1e-12 of the segment's peak power, plus a tiny absolute floor)
    keeps the logarithm finite for silent segments.

    Parameters
    ----------
    segments : array_like, shape (n_segments, segment_length)
        Centred segments.
    n_coefficients : int, optional
        Keep the quefrencies ``1 .. n_coefficients`` (or ``0 ..`` if ``drop_zeroth`` is False);
        all by default.
    drop_zeroth : bool
        Drop quefrency 0, which only carries the overall log power: scaling a segment by ``a``
        adds ``2 log a`` to the log spectrum and so changes quefrency 0 only. Dropping it makes the
        feature amplitude invariant (the seed's aim).

    Returns
    -------
    numpy.ndarray, shape (n_segments, n_kept)
    """
    z = check_array(segments, "segments", ndim=2)
    power = np.abs(np.fft.rfft(z, axis=1)) ** 2
    floor = 1e-12 * power.max(axis=1, keepdims=True) + 1e-300
    log_power = np.log(power + floor)
    # FFT of the even extension of the half spectrum: n * irfft(half) (real, even).
    n = z.shape[1]
    ceps = (n * np.fft.irfft(log_power, n=n, axis=1))[:, : n // 2 + 1] ** 2
    start = 1 if drop_zeroth else 0
    stop = ceps.shape[1] if n_coefficients is None else start + int(n_coefficients)
    if stop > ceps.shape[1]:
        raise ValueError(
            f"n_coefficients must be <= {ceps.shape[1] - start} for segments of {n} samples, "
            f"got {n_coefficients}"
        )
    return ceps[:, start:stop]


def _sq_dists(f: np.ndarray, f_sq: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances (n, k) by one matrix product."""
    return np.maximum(f_sq[:, None] - 2.0 * f @ c.T + (c * c).sum(1)[None, :], 0.0)


def fit_codebook(
    features: np.ndarray, n_words: int, *, n_iter: int = 20,
    random_state: int | np.random.Generator | None = None,
) -> np.ndarray:
    """k-means codebook: k-means++ seeding, then Lloyd iterations (vectorised numpy).

    ``scipy.cluster.vq.kmeans2`` gives the same clustering but its k-means++ seeding recomputes all
    distances for every new centre: with the seed's 1000 words it took minutes on 7000 segments.
    Here the seeding keeps the running minimum distance (O(k n d) in total) and each Lloyd step is
    one matrix product.

    Parameters
    ----------
    features : array_like, shape (n_features_samples, n_dims)
        Local features (e.g. cepstra of all learning segments).
    n_words : int
        Number of words (seed: 1000). Must not exceed the number of samples.
    n_iter : int
        Maximum Lloyd iterations (stops earlier when no assignment changes).
    random_state : int or Generator, optional

    Returns
    -------
    numpy.ndarray, shape (n_words, n_dims)
        The codebook. An empty cluster keeps its previous centre.
    """
    f = check_array(features, "features", ndim=2)
    k = int(n_words)
    if not 1 <= k <= f.shape[0]:
        raise ValueError(f"n_words must be in [1, {f.shape[0]}] (number of samples), got {n_words}")
    rng = check_rng(random_state)
    n = f.shape[0]
    f_sq = (f * f).sum(1)
    centres = np.empty((k, f.shape[1]))
    centres[0] = f[rng.integers(n)]
    best = np.maximum(f_sq - 2.0 * f @ centres[0] + centres[0] @ centres[0], 0.0)
    for i in range(1, k):
        total = best.sum()
        j = rng.choice(n, p=best / total) if total > 0 else rng.integers(n)
        centres[i] = f[j]
        best = np.minimum(best, np.maximum(f_sq - 2.0 * f @ f[j] + f_sq[j], 0.0))
    labels = np.full(n, -1)
    for _ in range(int(n_iter)):
        new = _sq_dists(f, f_sq, centres).argmin(axis=1)
        if np.array_equal(new, labels):
            break
        labels = new
        counts = np.bincount(labels, minlength=k)
        sums = np.zeros_like(centres)
        np.add.at(sums, labels, f)
        used = counts > 0
        centres[used] = sums[used] / counts[used, None]
    return centres


def word_histograms(features_per_stroke: Sequence[np.ndarray], codebook: np.ndarray) -> np.ndarray:
    """Normalised histogram of nearest codebook words, one row per stroke.

    Parameters
    ----------
    features_per_stroke : sequence of arrays, each shape (n_segments_i, n_dims)
    codebook : array_like, shape (n_words, n_dims)

    Returns
    -------
    numpy.ndarray, shape (n_strokes, n_words)
        Rows sum to 1.
    """
    book = check_array(codebook, "codebook", ndim=2)
    out = np.zeros((len(features_per_stroke), book.shape[0]))
    for i, f in enumerate(features_per_stroke):
        if f.shape[1] != book.shape[1]:
            raise ValueError(
                f"features_per_stroke[{i}] must have {book.shape[1]} columns, got {f.shape[1]}"
            )
        words, _ = vq(f, book, check_finite=False)
        out[i] = np.bincount(words, minlength=book.shape[0]) / len(words)
    return out


class TactileBagOfFeatures:
    """Bag of cepstrum words for vibration strokes (seed 6.4.2).

    Parameters
    ----------
    fs : float
        Sampling rate of the signals in Hz.
    n_words : int
        Codebook size (seed: 1000).
    segment_duration : float
        Segment length in seconds (seed: 0.05).
    overlap : float
        Overlap between segments in seconds (seed: 0.0125).
    n_coefficients : int, optional
        Number of cepstrum quefrencies kept (after dropping quefrency 0); all by default.
    log_compress : bool
        Describe segments by ``log(1 + C)`` instead of ``C`` before clustering. The seed clusters
        ``C`` itself (default False); the compressed form keeps a few huge peaks from dominating
        the Euclidean k-means distance.
    n_iter : int
        k-means iterations.
    random_state : int or Generator, optional

    Attributes
    ----------
    codebook_ : numpy.ndarray, shape (n_words, n_dims)
    n_features_out_ : int
        ``n_words``.
    """

    _KIND = "TactileBagOfFeatures"
    _SCHEMA = 1

    def __init__(self, fs: float, n_words: int = 1000, segment_duration: float = 0.05,
                 overlap: float = 0.0125, n_coefficients: int | None = None,
                 log_compress: bool = False, n_iter: int = 20,
                 random_state: int | np.random.Generator | None = None) -> None:
        self.fs = fs
        self.n_words = n_words
        self.segment_duration = segment_duration
        self.overlap = overlap
        self.n_coefficients = n_coefficients
        self.log_compress = log_compress
        self.n_iter = n_iter
        self.random_state = random_state

    def segment_features(self, signal: np.ndarray) -> np.ndarray:
        """Cepstrum features of one signal, shape (n_segments, n_dims)."""
        seg = segment_signal(signal, self.fs, self.segment_duration, self.overlap)
        c = power_cepstrum(seg, self.n_coefficients)
        return np.log1p(c) if self.log_compress else c

    def _all_features(self, signals: Sequence[np.ndarray] | np.ndarray) -> list[np.ndarray]:
        if isinstance(signals, np.ndarray) and signals.ndim == 1:
            raise ValueError("signals must be a 2-D array (n_strokes, n_samples) or a list of 1-D "
                             f"arrays, got shape {signals.shape}")
        if len(signals) == 0:
            raise ValueError("signals must hold at least one stroke")
        return [self.segment_features(s) for s in signals]

    def fit(self, signals: Sequence[np.ndarray] | np.ndarray) -> TactileBagOfFeatures:
        """Learn the codebook from all segments of ``signals`` (n_strokes signals)."""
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
        return {"codebook": self.codebook_}, meta

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], meta: dict) -> TactileBagOfFeatures:
        obj = cls(fs=meta["fs"], n_words=meta["n_words"], segment_duration=meta["segment_duration"],
                  overlap=meta["overlap"], n_coefficients=meta["n_coefficients"],
                  log_compress=meta["log_compress"], n_iter=meta["n_iter"])
        obj.codebook_ = np.asarray(arrays["codebook"], dtype=float)
        obj.n_features_out_ = obj.codebook_.shape[0]
        return obj

    def save(self, path: str) -> None:
        arrays, meta = self.to_arrays()
        save_model(path, self._KIND, self._SCHEMA, arrays, meta)

    @classmethod
    def load(cls, path: str) -> TactileBagOfFeatures:
        arrays, meta = load_model(path, cls._KIND, cls._SCHEMA)
        return cls.from_arrays(arrays, meta)
