"""Magnitude spectra of a vibration record, their peak and their similarity. Pure numpy.

What the vibration-sensor checks measure on a stroke: a Hann-windowed, zero-padded magnitude
spectrum of the steady part of a record (:func:`magnitude_spectrum`), the frequency of its
largest line in a band (:func:`spectral_peak`: ridges of period ``p`` stroked at speed ``v``
should peak at ``v / p``), and the Pearson correlation of two spectra below a frequency
(:func:`spectral_correlation`: how alike two textures sound); and the log power spectrum of
whole strokes (:func:`log_power_spectra`, Welch's average of periodograms), the plainest
description of a stroke that keeps every frequency, against which the bag of words is compared.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import welch

from models.validation import check_array, check_positive_scalar, check_scalar

__all__ = ["log_power_spectra", "magnitude_spectrum", "spectral_correlation", "spectral_peak"]

POWER_FLOOR = 1e-30  # added to the power before the log: an all-zero record stays finite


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
        If ``t`` and ``y`` differ in shape, ``t`` does not increase or fewer than 8 samples
        are kept.
    """
    t = check_array(t, "t", ndim=1)
    y = check_array(y, "y", shape=t.shape)
    zero_padding = check_scalar(zero_padding, "zero_padding", kind=int, low=1)
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ValueError("t must increase strictly (evenly spaced sample times, s)")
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

    Raises
    ------
    ValueError
        If fewer than two lines lie in the band or a spectrum is constant there.
    """
    f = check_array(f, "f", ndim=1)
    first = check_array(first, "first", shape=f.shape)
    second = check_array(second, "second", shape=f.shape)
    band = f <= check_positive_scalar(fmax, "fmax")
    if band.sum() < 2:
        raise ValueError(f"fewer than 2 lines of f lie at or below fmax = {fmax} Hz")
    for name, spectrum in (("first", first), ("second", second)):
        if np.ptp(spectrum[band]) == 0.0:
            raise ValueError(f"{name} is constant at or below fmax = {fmax} Hz: its correlation "
                             "is undefined")
    return float(np.corrcoef(first[band], second[band])[0, 1])


def log_power_spectra(signals: np.ndarray, fs: float, nperseg: int = 512) -> np.ndarray:
    """Log10 Welch power spectral density of each row (Hann segments, half overlap).

    Parameters
    ----------
    signals : ndarray, shape (n_strokes, n_samples)
        One record per row (any unit ``u``), ``n_samples >= nperseg``.
    fs : float
        Sample rate, Hz (> 0).
    nperseg : int
        Samples per Welch segment (>= 8): the frequency resolution is ``fs / nperseg``.

    Returns
    -------
    ndarray, shape (n_strokes, nperseg // 2 + 1)
        ``log10(PSD + 1e-30)``, PSD in ``u^2 / Hz`` on the lines ``k fs / nperseg``; each
        segment's mean is removed (``detrend="constant"``).

    Raises
    ------
    ValueError
        If ``signals`` is not 2-D with at least one row and ``nperseg`` columns, or ``fs`` /
        ``nperseg`` are out of range.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import log_power_spectra
    >>> t = np.arange(2000) / 1000.0
    >>> spectra = log_power_spectra(np.sin(2 * np.pi * 125.0 * t)[None], 1000.0, nperseg=256)
    >>> spectra.shape, int(np.argmax(spectra[0]))  # 125 Hz is line 125 / (1000 / 256) = 32
    ((1, 129), 32)
    """
    nperseg = check_scalar(nperseg, "nperseg", kind=int, low=8)
    fs = check_positive_scalar(fs, "fs")
    x = check_array(signals, "signals", ndim=2, min_rows=1)
    if x.shape[1] < nperseg:
        raise ValueError(f"signals must have shape (n, >= nperseg = {nperseg}), got {x.shape}")
    _, psd = welch(x, fs=fs, nperseg=nperseg, axis=1)
    return np.log10(psd + POWER_FLOOR)
