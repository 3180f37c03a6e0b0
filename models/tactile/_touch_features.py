"""Tactile bag of features: cepstrum words of a stroke's vibration signal [1]_.

A stroke's vibration signal is cut into centred, overlapping segments of 50 ms; each segment is
described by its power cepstrum ``C(z) = |F(log |F(z)|^2)|^2``; a k-means codebook partitions the
cepstrum space into words; a stroke becomes the normalised histogram of its segments' words. See
"Tactile and visual features" in ``docs/methods.md``.

Pure numpy/scipy. The numerical core is made of functions (:func:`segment_signal`,
:func:`power_cepstrum`, :func:`fit_codebook`, :func:`word_histograms`); the
:class:`models.tactile.TactileBagOfFeatures` transformer (:mod:`models.tactile._bag_of_features`)
wraps them in a scikit-learn style ``fit/transform``.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 6.4.2.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.cluster.vq import vq

from models.validation import (
    check_array,
    check_flag,
    check_magnitude,
    check_memory,
    check_positive,
    check_rng,
    check_scalar,
)

__all__ = [
    "segment_signal",
    "power_cepstrum",
    "fit_codebook",
    "word_histograms",
]


def _segment_geometry(fs: float, segment_duration: float, overlap: float) -> tuple[int, int]:
    """Return ``(segment_length, hop)`` in samples."""
    fs = check_scalar(fs, "fs", low=0.0, low_inclusive=False)
    segment_duration = check_scalar(segment_duration, "segment_duration", low=0.0,
                                    low_inclusive=False)
    overlap = check_scalar(overlap, "overlap", low=0.0)
    if segment_duration * fs > 1e9:
        raise ValueError(f"segment_duration * fs must be <= 1e9 samples, got "
                         f"{segment_duration * fs:g}")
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
        Segment length in seconds (the thesis uses 50 ms [1]_).
    overlap : float
        Overlap between consecutive segments in seconds (12.5 ms in the thesis).

    Returns
    -------
    numpy.ndarray, shape (n_segments, segment_length)
        Centred segments; ``segment_length = round(segment_duration * fs)``, ``hop =
        round((segment_duration - overlap) * fs)`` and ``n_segments = 1 + (n_samples -
        segment_length) // hop``.

    Raises
    ------
    ValueError
        A segment shorter than 4 samples, an overlap outside ``[0, segment_duration)`` or a signal
        shorter than one segment.

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
       PhD thesis, TU Darmstadt, 2015, section 6.4.2.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import segment_signal
    >>> segment_signal(np.arange(10.0), fs=100.0, segment_duration=0.04, overlap=0.02)
    array([[-1.5, -0.5,  0.5,  1.5],
           [-1.5, -0.5,  0.5,  1.5],
           [-1.5, -0.5,  0.5,  1.5],
           [-1.5, -0.5,  0.5,  1.5]])
    """
    x = check_magnitude(check_array(signal, "signal", ndim=1), "signal")
    fs = check_scalar(fs, "fs", low=0.0, low_inclusive=False)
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
        feature amplitude invariant, as the thesis intends [1]_.

    Returns
    -------
    numpy.ndarray, shape (n_segments, n_kept)
        ``n_kept = n_coefficients``, or ``segment_length // 2`` (``+ 1`` without
        ``drop_zeroth``) by default.

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
       PhD thesis, TU Darmstadt, 2015, section 6.4.2.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import power_cepstrum
    >>> z = np.random.default_rng(0).standard_normal((3, 64))
    >>> power_cepstrum(z).shape, power_cepstrum(z, drop_zeroth=False).shape
    ((3, 32), (3, 33))
    >>> bool(np.allclose(power_cepstrum(5.0 * z), power_cepstrum(z)))  # amplitude invariant
    True
    """
    z = check_magnitude(check_array(segments, "segments", ndim=2), "segments")
    if n_coefficients is not None:
        n_coefficients = check_scalar(n_coefficients, "n_coefficients", kind=int, low=1)
    drop_zeroth = check_flag(drop_zeroth, "drop_zeroth")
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
    """k-means codebook: k-means++ initialisation, then Lloyd iterations (vectorised numpy).

    ``scipy.cluster.vq.kmeans2`` gives the same clustering, but its k-means++ initialisation
    recomputes all distances for every new centre (O(k^2 n d)); here the initialisation keeps the
    running minimum distance (O(k n d) in total) and each Lloyd step is one matrix product.

    Parameters
    ----------
    features : array_like, shape (n_features_samples, n_dims)
        Local features (e.g. cepstra of all learning segments).
    n_words : int
        Number of words (1000 in the thesis [1]_). Must not exceed the number of samples.
    n_iter : int
        Maximum Lloyd iterations (stops earlier when no assignment changes).
    random_state : int or Generator, optional
        Random generator (or its seed) of the k-means++ initialisation.

    Returns
    -------
    numpy.ndarray, shape (n_words, n_dims)
        The codebook. An empty cluster keeps its previous centre.

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
       PhD thesis, TU Darmstadt, 2015, section 6.4.2.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import fit_codebook
    >>> rng = np.random.default_rng(1)
    >>> pts = np.r_[np.zeros((5, 2)), np.full((5, 2), 10.0)] + 0.1 * rng.standard_normal((10, 2))
    >>> np.round(fit_codebook(pts, 2, random_state=0), 1)
    array([[10., 10.],
           [ 0.,  0.]])
    """
    f = check_magnitude(check_array(features, "features", ndim=2), "features")
    k = check_scalar(n_words, "n_words", kind=int)
    if not 1 <= k <= f.shape[0]:
        raise ValueError(f"n_words must be in [1, {f.shape[0]}] (number of samples), got {n_words}")
    n_iter = check_scalar(n_iter, "n_iter", kind=int, low=1)
    check_memory(8.0 * 3 * f.shape[0] * k, f"the k-means distances ({f.shape[0]} features x "
                 f"{k} words)")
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
        Fraction of each stroke's features nearest to each word; rows sum to 1.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import word_histograms
    >>> book = np.array([[0.0, 0.0], [10.0, 10.0]])
    >>> word_histograms([np.zeros((3, 2)), np.array([[1.0, 0.0], [9.0, 9.0]])], book)
    array([[1. , 0. ],
           [0.5, 0.5]])
    """
    book = check_array(codebook, "codebook", ndim=2, min_rows=1)
    if isinstance(features_per_stroke, np.ndarray) and features_per_stroke.ndim != 3:
        raise ValueError("features_per_stroke must be a sequence of 2-D arrays, got an array of "
                         f"shape {features_per_stroke.shape}")
    out = np.zeros((len(features_per_stroke), book.shape[0]))
    for i, f in enumerate(features_per_stroke):
        f = check_array(f, f"features_per_stroke[{i}]", ndim=2, min_rows=1)
        if f.shape[1] != book.shape[1]:
            raise ValueError(
                f"features_per_stroke[{i}] must have {book.shape[1]} columns, got {f.shape[1]}"
            )
        words, _ = vq(f, book, check_finite=False)
        out[i] = np.bincount(words, minlength=book.shape[0]) / len(words)
    return out
