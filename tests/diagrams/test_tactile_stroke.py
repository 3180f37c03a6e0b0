"""The tactile bench: the pin stroked across textured plates in the full station."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import welch

from diagrams.tactile_stroke import StrokeConfig, run_stroke, stroke_scenario


def peak_frequency(x: np.ndarray, rate: float, fmin: float = 3.0) -> float:
    """Frequency of the largest spectral peak (Hann window, 16x zero padding)."""
    x = x - x.mean()
    n = len(x)
    spectrum = np.abs(np.fft.rfft(x * np.hanning(n), 16 * n))
    f = np.fft.rfftfreq(16 * n, 1.0 / rate)
    spectrum[f < fmin] = 0.0
    return float(f[np.argmax(spectrum)])


@pytest.fixture(scope="module")
def strokes():
    return {p: run_stroke(StrokeConfig(plate=p)) for p in ("ridges_2mm", "ridges_4mm")}


@pytest.mark.parametrize("plate, period", [("ridges_2mm", 2e-3), ("ridges_4mm", 4e-3)])
def test_ridges_give_a_peak_at_speed_over_period(strokes, plate, period):
    stroke = strokes[plate]
    speed = StrokeConfig().speed
    assert_allclose(peak_frequency(stroke.stroke_samples(), stroke.rate_hz), speed / period,
                    rtol=0.03)
    # the pin presses with a bounded, positive mean load while stroking
    a, b = stroke.stroke_window
    fz = stroke.force[(stroke.t_sensor > a) & (stroke.t_sensor < b), 2]
    assert 0.2 < fz.mean() < 10.0


def test_two_textures_are_separable(strokes):
    """Spectral correlation: Pearson correlation of the two power spectral densities (Welch,
    5 Hz - 1 kHz)."""
    spectra = []
    for stroke in strokes.values():
        f, p = welch(stroke.stroke_samples(), fs=stroke.rate_hz, nperseg=1024)
        spectra.append(p[(f > 5) & (f < 1000)])
    assert np.corrcoef(*spectra)[0, 1] < 0.8


def test_the_pin_follows_the_commanded_straight_line(strokes):
    stroke = strokes["ridges_2mm"]
    a, b = stroke.stroke_window
    moving = (stroke.t > a + 0.1) & (stroke.t < b)
    velocity = np.gradient(stroke.pin[moving, 0], stroke.t[moving])
    assert_allclose(np.median(velocity), StrokeConfig().speed, rtol=0.05)
    assert np.ptp(stroke.pin[moving, 1]) < 1e-3


def test_stroke_scenario_checks_the_plate_name():
    with pytest.raises(ValueError, match="no plate named 'velvet'"):
        stroke_scenario(StrokeConfig(plate="velvet"))
