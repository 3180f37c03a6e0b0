"""A plain learned baseline for the material classifier: 1-NN on whole-stroke log spectra.

The bag of words describes a stroke by its 50 ms segments' cepstra; this describes it by one
log power spectrum of the whole record (:func:`models.tactile.log_power_spectra`) and names it
after the nearest learned stroke (Euclidean distance between log10 spectra, i.e. in decibels
over the lines). It has no codebook, no projection and no vision, so it says how much the
stroke's power spectrum alone separates the materials: a classifier that does worse than it
loses information on the way, one that does about as well is limited by the signal.
"""

from __future__ import annotations

import numpy as np

from models.persistence import load_model, meta_scalar, require_arrays, save_model
from models.tactile._embedding_metrics import pairwise_sq_dists
from models.tactile._spectra import log_power_spectra
from models.validation import check_array, check_label_array

__all__ = ["LogSpectrumNearestNeighbor", "leave_one_fold_out_spectrum_accuracy"]


class LogSpectrumNearestNeighbor:
    """1-nearest-neighbour material labels from whole-stroke log power spectra.

    Parameters
    ----------
    fs : float
        Sample rate of the strokes, Hz.
    nperseg : int
        Welch segment length, samples (the frequency resolution is ``fs / nperseg``).

    Attributes
    ----------
    spectra_ : ndarray, shape (n_strokes, nperseg // 2 + 1)
        Log10 power spectra of the learned strokes.
    labels_ : ndarray, shape (n_strokes,)
        Their labels.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import LogSpectrumNearestNeighbor
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(2000) / 1000.0
    >>> tone = lambda f: np.sin(2 * np.pi * f * t) + 0.3 * rng.standard_normal(t.size)
    >>> clf = LogSpectrumNearestNeighbor(1000.0, nperseg=256)
    >>> clf.fit([tone(60.0), tone(200.0)], [0, 1]).predict([tone(190.0), tone(70.0)])
    array([1, 0])
    """

    def __init__(self, fs: float, nperseg: int = 512) -> None:
        self.fs = fs
        self.nperseg = nperseg

    def _spectra(self, signals: np.ndarray) -> np.ndarray:
        return log_power_spectra(signals, self.fs, self.nperseg)  # checks all three

    def fit(self, signals: np.ndarray, labels: np.ndarray) -> LogSpectrumNearestNeighbor:
        """Learn the strokes.

        Parameters
        ----------
        signals : array_like, shape (n_strokes, n_samples)
            One stroke per row (any unit), ``n_samples >= nperseg``.
        labels : array_like, shape (n_strokes,)
            Material labels (integers).

        Returns
        -------
        self
        """
        self.spectra_ = self._spectra(signals)
        self.labels_ = check_label_array(labels, "labels", self.spectra_.shape[0])
        return self

    def predict(self, signals: np.ndarray) -> np.ndarray:
        """Label of each stroke's nearest learned stroke (ties: the first learned).

        Parameters
        ----------
        signals : array_like, shape (n, n_samples)
            Strokes of any length ``>= nperseg`` (the spectra have one length whatever it is).

        Returns
        -------
        ndarray, shape (n,)
        """
        if not hasattr(self, "spectra_"):
            raise ValueError("LogSpectrumNearestNeighbor is not fitted: call fit first")
        d = pairwise_sq_dists(self._spectra(signals), self.spectra_)
        return self.labels_[np.argmin(d, axis=1)]

    def score(self, signals: np.ndarray, labels: np.ndarray) -> float:
        """Fraction of ``signals`` labelled ``labels``."""
        predicted = self.predict(signals)
        return float(np.mean(predicted == check_label_array(labels, "labels", len(predicted))))

    _KIND = "LogSpectrumNearestNeighbor"
    _SCHEMA = 1

    def save(self, path: str) -> None:
        """Write the learned spectra and labels to one npz (+ JSON metadata: ``fs``,
        ``nperseg``)."""
        if not hasattr(self, "spectra_"):
            raise ValueError("LogSpectrumNearestNeighbor is not fitted: call fit first")
        save_model(path, self._KIND, self._SCHEMA,
                   {"spectra": self.spectra_, "labels": self.labels_},
                   {"fs": float(self.fs), "nperseg": int(self.nperseg)})

    @classmethod
    def load(cls, path: str) -> LogSpectrumNearestNeighbor:
        """Read a model written by :meth:`save`; it can ``predict`` at once.

        Raises
        ------
        ValueError
            Naming the file: another kind of file, invalid metadata, or spectra whose length
            is not ``nperseg // 2 + 1`` or whose rows disagree with the labels.
        """
        arrays, meta = load_model(path, cls._KIND, cls._SCHEMA)
        obj = cls(fs=meta_scalar(meta, "fs", path, low=0.0, low_inclusive=False),
                  nperseg=meta_scalar(meta, "nperseg", path, kind=int, low=8))
        require_arrays(arrays, path, {"spectra": (None, obj.nperseg // 2 + 1)})
        require_arrays(arrays, path, {"labels": (arrays["spectra"].shape[0],)}, finite=False)
        obj.spectra_, obj.labels_ = arrays["spectra"], arrays["labels"]
        return obj


def leave_one_fold_out_spectrum_accuracy(fs: float, signals: np.ndarray, labels: np.ndarray,
                                         folds: np.ndarray, nperseg: int = 512) -> float:
    """Accuracy of :class:`LogSpectrumNearestNeighbor` learned without each fold in turn.

    Parameters
    ----------
    fs : float
        Sample rate, Hz.
    signals : array_like, shape (n_strokes, n_samples)
    labels, folds : array_like, shape (n_strokes,)
        Material label and fold (e.g. the region on its surface) of each stroke; at least two
        distinct folds.
    nperseg : int
        Welch segment length, samples.

    Returns
    -------
    float
        Fraction of all strokes named right by the model learned on the other folds.
    """
    x = check_array(signals, "signals", ndim=2, min_rows=2)
    labels = check_label_array(labels, "labels", x.shape[0])
    folds = check_label_array(folds, "folds", x.shape[0])
    values = np.unique(folds)
    if len(values) < 2:
        raise ValueError(f"folds must hold at least two distinct values, got {values.tolist()}")
    spectra = log_power_spectra(x, fs, nperseg)  # once: a row's spectrum is the row's alone
    right = 0
    for f in values:  # the 1-NN of LogSpectrumNearestNeighbor, learned without fold f
        test = folds == f
        nearest = np.argmin(pairwise_sq_dists(spectra[test], spectra[~test]), axis=1)
        right += int(np.sum(labels[~test][nearest] == labels[test]))
    return right / x.shape[0]
