"""Tactile cepstrum bag of features, uniform LBP strip histograms, standardisation."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.tactile import (
    UNIFORM_PATTERNS,
    FeatureStandardizer,
    StripLBPFeatures,
    TactileBagOfFeatures,
    fit_codebook,
    lbp_codes,
    power_cepstrum,
    segment_signal,
    strip_histograms,
    uniform_lbp_bins,
    word_histograms,
)

FS = 5000.0


def test_segments_are_centred_and_overlap():
    x = np.arange(1000.0) + 7.0
    seg = segment_signal(x, FS, segment_duration=0.05, overlap=0.0125)
    # 250 samples per segment, hop round(187.5) = 188: 1 + (1000 - 250) // 188 = 4 segments.
    assert seg.shape == (4, 250)
    assert_allclose(seg.mean(axis=1), 0.0, atol=1e-9)
    hop = 188
    assert_allclose(seg[1] + (x[hop:hop + 250].mean()), x[hop:hop + 250])


def test_power_cepstrum_matches_definition_and_finds_the_pitch():
    rng = np.random.default_rng(0)
    z = rng.standard_normal((3, 64))
    c = power_cepstrum(z, drop_zeroth=False)
    ref = np.abs(np.fft.fft(np.log(np.abs(np.fft.fft(z, axis=1)) ** 2), axis=1)) ** 2
    assert_allclose(c, ref[:, :33], rtol=1e-8, atol=1e-9 * ref.max())
    # A pulse train with period 50 samples (100 Hz at 5 kHz) peaks at quefrency 50.
    n = 500
    pulses = np.zeros(n)
    pulses[::50] = 1.0
    pulses = np.convolve(pulses, np.hanning(9), mode="same") + 0.01 * rng.standard_normal(n)
    seg = (pulses - pulses.mean())[None, :]
    ceps = power_cepstrum(seg)  # quefrencies 1 .. 250 at columns 0 .. 249
    assert np.argmax(ceps[0, 19:80]) + 20 == 50
    # Amplitude invariance once quefrency 0 is dropped.
    assert_allclose(power_cepstrum(7.5 * z), power_cepstrum(z), rtol=1e-8)
    assert power_cepstrum(z, n_coefficients=5).shape == (3, 5)
    with pytest.raises(ValueError, match="n_coefficients must be <= 32"):
        power_cepstrum(z, n_coefficients=40)


def test_codebook_is_kmeans_and_histograms_are_normalised():
    rng = np.random.default_rng(1)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    pts = np.vstack([c + 0.3 * rng.standard_normal((100, 2)) for c in centres])
    book = fit_codebook(pts, 3, random_state=0)
    order = np.argsort(book[:, 0] + 2 * book[:, 1])
    assert_allclose(book[order], centres, atol=0.15)
    with pytest.raises(ValueError, match="n_words must be in"):
        fit_codebook(pts[:2], 3)


def _tone_signal(rng, f, n=5000):
    t = np.arange(n) / FS
    return np.sin(2 * np.pi * f * t + rng.uniform(0, 6)) + 0.5 * np.sin(
        2 * np.pi * 2 * f * t) + 0.05 * rng.standard_normal(n)


def test_bag_of_features_separates_tones_and_round_trips(tmp_path):
    rng = np.random.default_rng(2)
    freqs = [150.0, 150.0, 150.0, 420.0, 420.0, 420.0]
    signals = [_tone_signal(rng, f) for f in freqs]
    bag = TactileBagOfFeatures(FS, n_words=8, random_state=0)
    H = bag.fit_transform(signals)
    assert H.shape == (6, 8)
    assert_allclose(H.sum(axis=1), 1.0)
    d = ((H[:, None] - H[None]) ** 2).sum(-1)
    np.fill_diagonal(d, np.inf)
    assert_array_equal(np.array(freqs)[d.argmin(1)], freqs)  # 1-NN finds the same tone
    assert_allclose(bag.transform(signals), H)
    bag.save(tmp_path / "bag.npz")
    back = TactileBagOfFeatures.load(tmp_path / "bag.npz")
    assert_allclose(back.transform(signals[:2]), H[:2])
    with pytest.raises(ValueError, match="signal must have at least one segment"):
        bag.transform([np.zeros(100)])
    with pytest.raises(ValueError, match="signal contains NaN"):
        bag.transform([np.full(1000, np.nan)])
    with pytest.raises(ValueError, match="not fitted"):
        TactileBagOfFeatures(FS).transform(signals)


def test_uniform_patterns_are_the_58_of_ojala():
    assert len(UNIFORM_PATTERNS) == 58
    for code in (0, 255, 0b00000001, 0b00011110, 0b10000001):
        assert code in UNIFORM_PATTERNS
    for code in (0b00000101, 0b01010101, 0b00100100):
        assert code not in UNIFORM_PATTERNS
    assert uniform_lbp_bins(np.array([0b01010101]))[0] == 58


def test_lbp_codes_by_hand_and_invariance_to_monotonic_grey_changes():
    img = np.array([[5, 9, 1], [4, 5, 6], [7, 2, 5]], dtype=np.uint8)
    # Neighbours clockwise from top-left: 5 9 1 6 5 2 7 4 vs centre 5 -> 1 1 0 1 1 0 1 0.
    expected = sum(b << p for p, b in enumerate([1, 1, 0, 1, 1, 0, 1, 0]))
    assert lbp_codes(img)[0, 0] == expected
    rng = np.random.default_rng(3)
    tex = rng.integers(0, 200, (40, 60)).astype(float)
    brighter = np.sqrt(tex) * 9.0 + 20.0  # strictly increasing map keeps every comparison
    assert_array_equal(lbp_codes(tex), lbp_codes(brighter))
    with pytest.raises(ValueError, match="at least 3x3"):
        lbp_codes(np.zeros((2, 5)))


def test_strip_histograms_shapes_and_texture_discrimination():
    rng = np.random.default_rng(4)
    yy, xx = np.mgrid[0:96, 0:120]
    stripes = np.clip(128 + 100 * np.sin(2 * np.pi * xx / 12.0)
                      + 4 * rng.standard_normal(xx.shape), 0, 255).astype(np.uint8)
    noise = rng.integers(0, 256, (96, 120)).astype(np.uint8)
    hs = strip_histograms(stripes, n_strips=10)
    hn = strip_histograms(noise, n_strips=10)
    assert hs.shape == (10, 58)
    assert_allclose(hs.sum(1), 1.0)
    assert hn.shape == (10, 58)
    # Stripes along the strips give mostly vertical-edge patterns; noise spreads over all bins.
    assert (hs > 0).sum(1).mean() < (hn > 0).sum(1).mean()
    # On a clean ridge every 3x3 pattern is non-uniform: an empty (zero) row, never NaN.
    ridge = (128 + 100 * np.sin(2 * np.pi * xx / 12.0)).astype(np.uint8)
    hr = strip_histograms(ridge, n_strips=10)
    assert np.all(np.isfinite(hr)) and set(np.round(hr.sum(1), 12)) <= {0.0, 1.0}
    assert strip_histograms(noise, n_strips=10, non_uniform_bin=True).shape == (10, 59)
    feats, groups = StripLBPFeatures(n_strips=10).transform(
        np.stack([stripes, noise]), groups=np.array([3, 4]))
    assert feats.shape == (20, 58)
    assert_array_equal(groups, [3] * 10 + [4] * 10)
    assert strip_histograms(noise, n_strips=8, orientation="horizontal").shape == (8, 58)
    with pytest.raises(ValueError, match="n_strips must be in"):
        strip_histograms(noise, n_strips=50)
    with pytest.raises(ValueError, match="orientation"):
        strip_histograms(noise, orientation="diagonal")


def test_standardizer_zero_mean_unit_variance_and_constant_columns():
    rng = np.random.default_rng(5)
    X = np.c_[rng.normal(3.0, 2.0, 200), np.zeros(200), rng.normal(-1.0, 0.1, 200)]
    s = FeatureStandardizer().fit(X)
    Z = s.transform(X)
    assert_allclose(Z.mean(0), 0.0, atol=1e-12)
    assert_allclose(Z.std(0), [1.0, 0.0, 1.0], atol=1e-12)
    assert np.all(np.isfinite(Z))
    with pytest.raises(ValueError, match=r"X must have shape \(n, 3\)"):
        s.transform(X[:, :2])
    with pytest.raises(ValueError, match="NaN"):
        FeatureStandardizer().fit(np.array([[np.nan, 1.0]]))


def test_passes_are_segmented_apart_and_pooled():
    """With ``pass_samples`` each pass is cut on its own (no segment straddles two passes) and a
    signal's segments of all passes make one histogram."""
    rng = np.random.default_rng(5)
    fs, n = 1000.0, 200  # passes of 0.2 s: 50 ms segments, 37.5 ms hop -> 4 per pass
    t = np.arange(n) / fs
    passes = [np.sin(2 * np.pi * f * t) + 0.05 * rng.standard_normal(n) for f in (50, 120, 50)]
    signal = np.concatenate(passes)
    bag = TactileBagOfFeatures(fs, n_words=2, random_state=0, pass_samples=n)
    feats = bag.segment_features(signal)
    per_pass = len(segment_signal(passes[0], fs))
    assert per_pass == 4 and feats.shape[0] == 3 * per_pass
    np.testing.assert_allclose(feats[per_pass:2 * per_pass],
                               TactileBagOfFeatures(fs).segment_features(passes[1]))
    H = bag.fit_transform([signal, np.concatenate(passes[:1] * 3)])
    np.testing.assert_allclose(H[0], word_histograms([feats], bag.codebook_)[0])
    np.testing.assert_allclose(H[0] * 12, np.round(H[0] * 12), atol=1e-9)  # 12 pooled segments
    with pytest.raises(ValueError, match="multiple of pass_samples"):
        bag.segment_features(signal[:-1])
    arrays, meta = bag.to_arrays()
    assert TactileBagOfFeatures.from_arrays(arrays, meta).pass_samples == n


def test_robot_level_scales_only_the_robot_part():
    from models.tactile import with_robot_level

    tex = np.arange(6.0, dtype=np.float32).reshape(2, 3)
    robot = np.ones((2, 3), np.float32)
    ds = {"tactile_texture": tex, "tactile_robot": robot, "tactile_signals": tex + robot}
    np.testing.assert_allclose(with_robot_level(ds, 3.0)["tactile_signals"], tex + 3.0)
    np.testing.assert_allclose(with_robot_level(ds, 0.0)["tactile_signals"], tex)
    assert ds["tactile_signals"][0, 0] == 1.0  # the input is not modified
    with pytest.raises(ValueError, match="level"):
        with_robot_level(ds, -1.0)
    with pytest.raises(ValueError, match="tactile_texture"):
        with_robot_level({"tactile_signals": tex}, 1.0)
