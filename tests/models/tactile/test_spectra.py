"""Magnitude spectra, their peak and their correlation (models.tactile._spectra)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from models.tactile import magnitude_spectrum, spectral_correlation, spectral_peak


def test_a_tone_peaks_at_its_frequency_after_the_settling():
    rng = np.random.default_rng(0)
    t = np.arange(5000) / 5000.0
    y = np.sin(2 * np.pi * 123.0 * t) + 0.1 * rng.standard_normal(t.size)
    y[t < 0.1] += 50.0  # a transient before t_start does not count
    f, S = magnitude_spectrum(t, y, t_start=0.1)
    assert f[1] == pytest.approx(5000.0 / (16 * 8192))  # 4500 samples -> 8192, padded 16x
    assert spectral_peak(f, S) == pytest.approx(123.0, abs=0.05)
    # the Hann window's coherent gain: a unit tone of n samples gives n / 4
    assert S.max() == pytest.approx(4500 / 4, rel=0.02)


def test_correlation_of_alike_and_unlike_spectra():
    t = np.arange(4000) / 4000.0
    f, a = magnitude_spectrum(t, np.sin(2 * np.pi * 50.0 * t))
    _, b = magnitude_spectrum(t, 2.0 * np.sin(2 * np.pi * 50.0 * t))
    _, c = magnitude_spectrum(t, np.sin(2 * np.pi * 300.0 * t))
    assert_allclose(spectral_correlation(f, a, b), 1.0, atol=1e-12)
    assert spectral_correlation(f, a, c) < 0.05


@pytest.mark.parametrize(("call", "match"), [
    (lambda: magnitude_spectrum(np.arange(10.0), np.zeros(9)), r"^y must have shape"),
    (lambda: magnitude_spectrum(np.zeros(10), np.zeros(10)), "t must increase"),
    (lambda: magnitude_spectrum(np.arange(10.0)[::-1], np.zeros(10)), "t must increase"),
    (lambda: magnitude_spectrum(np.arange(10.0), np.zeros(10), t_start=5.0), ">= 8 samples"),
    (lambda: magnitude_spectrum(np.arange(10.0), np.zeros(10), zero_padding=0), "zero_padding"),
    (lambda: spectral_peak(np.arange(10.0), np.zeros(10), fmin=20.0, fmax=30.0), "fmin, fmax"),
    (lambda: spectral_correlation(np.arange(10.0), np.zeros(10), np.zeros(10), fmax=0.5),
     "fewer than 2"),
    (lambda: spectral_correlation(np.arange(10.0), np.zeros(10), np.zeros(3)), "^second"),
    (lambda: spectral_correlation(np.arange(10.0), np.zeros(10), np.arange(10.0)),
     "first is constant"),
])
def test_bad_input_names_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()
