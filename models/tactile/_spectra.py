"""Magnitude spectra of a vibration record, their peak and their similarity. Pure numpy.

What the vibration-sensor checks measure on a stroke: a Hann-windowed, zero-padded magnitude
spectrum of the steady part of a record (:func:`magnitude_spectrum`), the frequency of its
largest line in a band (:func:`spectral_peak`: ridges of period ``p`` stroked at speed ``v``
should peak at ``v / p``), and the Pearson correlation of two spectra below a frequency
(:func:`spectral_correlation`: how alike two textures sound).
"""

from __future__ import annotations

import numpy as np

from models.validation import check_array, check_positive_scalar, check_scalar

__all__ = ["magnitude_spectrum", "spectral_correlation", "spectral_peak"]


def magnitude_spectrum(t: np.ndarray, y: np.ndarray, t_start: float = 0.0, *,
                       zero_padding: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Hann-windowed magnitude spectrum of ``y(t >= t_start)``, mean removed.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times, s, evenly spaced (the rate is ``1 / median(diff(t))``).
    y : ndarray, shape (n,)
        The record (any unit).
    t_start : float
        Samples before it (the settling) are left out, s.
    zero_padding : int
        The FFT length is this times the next power of two of the kept length (>= 1).

    Returns
    -------
    f : ndarray, shape (m,)
        Frequencies, Hz.
    magnitude : ndarray, shape (m,)
        ``|rfft|`` of the windowed record, in the record's unit.

    Raises
    ------
    ValueError
        If ``t`` and ``y`` differ in shape or fewer than 8 samples are kept.
    """
    t = check_array(t, "t", ndim=1)
    y = check_array(y, "y", shape=t.shape)
    zero_padding = check_scalar(zero_padding, "zero_padding", kind=int, low=1)
    keep = t >= float(t_start)
    if keep.sum() < 8:
        raise ValueError(f"magnitude_spectrum needs >= 8 samples at t >= t_start = {t_start} s, "
                         f"got {int(keep.sum())}")
    x = y[keep] - y[keep].mean()
    fs = 1.0 / float(np.median(np.diff(t)))
    nfft = zero_padding * int(2 ** np.ceil(np.log2(len(x))))
    return np.fft.rfftfreq(nfft, 1.0 / fs), np.abs(np.fft.rfft(x * np.hanning(len(x)), nfft))


def spectral_peak(f: np.ndarray, magnitude: np.ndarray, fmin: float = 5.0,
                  fmax: float = 1000.0) -> float:
    """Frequency (Hz) of the largest ``magnitude`` in ``[fmin, fmax]``.

    Parameters
    ----------
    f, magnitude : ndarray, shape (m,)
        A spectrum (:func:`magnitude_spectrum`).
    fmin, fmax : float
        The band, Hz (``fmin < fmax``; it must hold at least one line).

    Returns
    -------
    float
    """
    f = check_array(f, "f", ndim=1)
    magnitude = check_array(magnitude, "magnitude", shape=f.shape)
    band = (f >= fmin) & (f <= fmax)
    if not band.any():
        raise ValueError(f"no line of f lies in [fmin, fmax] = [{fmin}, {fmax}] Hz")
    return float(f[band][np.argmax(magnitude[band])])


def spectral_correlation(f: np.ndarray, first: np.ndarray, second: np.ndarray,
                         fmax: float = 500.0) -> float:
    """Pearson correlation of two magnitude spectra on the lines at or below ``fmax``.

    Parameters
    ----------
    f : ndarray, shape (m,)
        Frequencies of both spectra, Hz.
    first, second : ndarray, shape (m,)
        The spectra.
    fmax : float
        Highest frequency compared, Hz (> 0; at least two lines).

    Returns
    -------
    float
        In [-1, 1].
    """
    f = check_array(f, "f", ndim=1)
    first = check_array(first, "first", shape=f.shape)
    second = check_array(second, "second", shape=f.shape)
    band = f <= check_positive_scalar(fmax, "fmax")
    if band.sum() < 2:
        raise ValueError(f"fewer than 2 lines of f lie at or below fmax = {fmax} Hz")
    return float(np.corrcoef(first[band], second[band])[0, 1])
