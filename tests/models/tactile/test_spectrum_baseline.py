"""Whole-stroke log power spectra and their 1-NN baseline (models.tactile._spectrum_baseline)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.tactile import (
    LogSpectrumNearestNeighbor,
    leave_one_fold_out_spectrum_accuracy,
    log_power_spectra,
)

FS = 2000.0


def _strokes(rng, freqs, n_samples=1500, noise=0.5):
    """One record per frequency: a tone with a random phase in white noise."""
    t = np.arange(n_samples) / FS
    phase = rng.uniform(0, 2 * np.pi, (len(freqs), 1))
    return (np.sin(2 * np.pi * np.asarray(freqs)[:, None] * t + phase)
            + noise * rng.standard_normal((len(freqs), n_samples)))


def test_log_power_spectrum_of_white_noise_and_a_tone():
    rng = np.random.default_rng(0)
    sigma = 0.3
    noise = sigma * rng.standard_normal((1, 20000))
    spectra = log_power_spectra(noise, FS, nperseg=256)
    assert spectra.shape == (1, 129)
    # one-sided white-noise density 2 sigma^2 / fs, the mean over lines within a few per cent
    assert_allclose(np.mean(10.0 ** spectra[0, 1:-1]), 2 * sigma**2 / FS, rtol=0.03)
    tone = _strokes(rng, [375.0], n_samples=4000, noise=0.0)
    line = int(np.argmax(log_power_spectra(tone, FS, nperseg=512)[0]))
    assert line * FS / 512 == pytest.approx(375.0, abs=FS / 512)
    # an all-zero record stays finite (the power floor), never -inf or NaN
    assert np.all(log_power_spectra(np.zeros((2, 300)), FS, nperseg=64) == -30.0)


def test_nearest_spectrum_names_tones_across_folds_and_fails_on_one_spectrum():
    rng = np.random.default_rng(1)
    classes = np.array([80.0, 150.0, 260.0, 410.0])
    freqs = np.tile(classes, 3)  # fold k holds every class's k-th stroke
    folds = np.repeat([0, 1, 2], len(classes))
    labels = np.tile(np.arange(len(classes)), 3)
    x = _strokes(rng, freqs)
    assert leave_one_fold_out_spectrum_accuracy(FS, x, labels, folds, nperseg=256) == 1.0
    # the same tone for every class: the spectrum cannot tell them apart (about chance)
    same = _strokes(rng, np.full(freqs.shape, 150.0))
    chance = leave_one_fold_out_spectrum_accuracy(FS, same, labels, folds, nperseg=256)
    assert chance <= 0.5
    clf = LogSpectrumNearestNeighbor(FS, nperseg=256).fit(x[folds > 0], labels[folds > 0])
    assert_array_equal(clf.predict(x[folds == 0]), labels[folds == 0])
    assert clf.score(x[folds == 0], labels[folds == 0]) == 1.0
    assert clf.spectra_.shape == (8, 129)
    # a held-out stroke of another length has a spectrum of the same length
    assert clf.predict(_strokes(rng, [255.0], n_samples=900))[0] == 2


def test_saved_and_loaded_it_names_the_same_strokes(tmp_path):
    rng = np.random.default_rng(4)
    freqs = np.tile([80.0, 150.0, 260.0], 2)
    x, labels = _strokes(rng, freqs), np.array(["felt", "wood", "tile"] * 2)
    clf = LogSpectrumNearestNeighbor(FS, nperseg=128).fit(x, labels)
    clf.save(tmp_path / "spectra.npz")
    loaded = LogSpectrumNearestNeighbor.load(tmp_path / "spectra.npz")
    assert (loaded.fs, loaded.nperseg) == (FS, 128)
    test = _strokes(rng, [150.0, 80.0])
    assert_array_equal(loaded.predict(test), clf.predict(test))
    assert_array_equal(loaded.predict(test), ["wood", "felt"])
    with pytest.raises(ValueError, match="not fitted"):
        LogSpectrumNearestNeighbor(FS).save(tmp_path / "unfitted.npz")


@pytest.mark.parametrize(("call", "match"), [
    (lambda: log_power_spectra(np.zeros(100), FS), "signals"),
    (lambda: log_power_spectra(np.zeros((0, 600)), FS), "signals"),
    (lambda: log_power_spectra(np.zeros((2, 100)), FS, nperseg=128), "nperseg = 128"),
    (lambda: log_power_spectra(np.zeros((2, 100)), -1.0, nperseg=64), "fs"),
    (lambda: log_power_spectra(np.zeros((2, 100)), FS, nperseg=4), "nperseg"),
    (lambda: LogSpectrumNearestNeighbor(FS).predict(np.zeros((1, 600))), "not fitted"),
    (lambda: LogSpectrumNearestNeighbor(FS, 64).fit(np.zeros((3, 100)), [0, 1]), "labels"),
    (lambda: leave_one_fold_out_spectrum_accuracy(FS, np.zeros((3, 100)), [0, 1, 2], [0, 0, 0],
                                                  nperseg=64), "two distinct"),
])
def test_bad_input_names_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()
