"""models.phase._sensing and _threshold_rule: sensor statistics, the sensed state, the rule."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import models.phase._features as features_module
import models.phase._sensing as sensing_module
from models.phase import make_synthetic_demonstrations
from models.phase._sensed_model import sensed_model_params, sensed_transition_features
from models.phase._sensing import (
    SENSED_AREA_COLUMNS,
    SENSED_FORCE_COLUMNS,
    SENSED_STATE_NAMES,
    SENSOR_SPECS,
    SensorModel,
    low_pass,
    pole_gain,
    sensed_sequence,
    sensed_states,
)
from models.phase._threshold_rule import ThresholdPhaseRule, hysteresis_grid

DT = 0.01


@pytest.fixture(scope="module")
def demos():
    # SYNTHETIC stand-in demonstrations (same layout as the station's logs), 100 Hz
    return make_synthetic_demonstrations(2, 700, DT, 3)


@pytest.mark.parametrize("name", ["wrist_force", "tracker_position", "tactile_area",
                                  "hand_position"])
def test_noise_and_bias_match_the_stated_figures(name):
    spec = SENSOR_SPECS[name]
    sensors = SensorModel(1.0)
    rng = np.random.default_rng(0)
    # 300 "demonstrations" of a zero signal: the mean of each is its bias, the rest is noise
    runs = np.stack([sensors.measure(name, np.zeros(2000), rng, DT) for _ in range(300)])
    bias = runs.mean(axis=1)
    noise = runs - bias[:, None]
    assert_allclose(np.std(noise), spec.noise_std, rtol=0.02)
    assert_allclose(np.std(bias), spec.bias_std, rtol=0.15)
    assert abs(np.mean(bias)) < 4 * spec.bias_std / np.sqrt(300)


def test_noise_scale_multiplies_noise_and_bias_not_bandwidth():
    s1, s3 = SensorModel(1.0).spec("wrist_force"), SensorModel(3.0).spec("wrist_force")
    assert_allclose([s3.noise_std, s3.bias_std], [3 * s1.noise_std, 3 * s1.bias_std])
    assert s3.bandwidth_hz == s1.bandwidth_hz == 30.0
    runs = SensorModel(3.0).measure("wrist_force", np.zeros(50000), 1, DT)
    assert_allclose(np.std(runs), 3.0 / 16.0, rtol=0.02)


@pytest.mark.parametrize("name", ["wrist_force", "tracker_position", "tactile_area"])
def test_bandwidth_is_the_minus_3db_frequency(name):
    spec = SENSOR_SPECS[name]
    t = DT * np.arange(40000)
    x = np.sin(2 * np.pi * spec.bandwidth_hz * t)
    y = SensorModel(1.0).measure(name, x, 5, DT)[1000:]
    # amplitude at the cut-off by projection on sin / cos (the noise averages out)
    basis = np.column_stack([np.sin(2 * np.pi * spec.bandwidth_hz * t[1000:]),
                             np.cos(2 * np.pi * spec.bandwidth_hz * t[1000:]),
                             np.ones(len(y))])
    coef = np.linalg.lstsq(basis, y, rcond=None)[0]
    assert_allclose(np.hypot(coef[0], coef[1]), 1 / np.sqrt(2), rtol=0.03)
    # causal: nothing before a step, then a monotone rise towards it; y_0 = x_0
    z = low_pass(np.r_[np.zeros(10), np.ones(200)], spec.bandwidth_hz, DT)
    assert_array_equal(z[:10], 0.0)
    assert np.all(np.diff(z[10:15]) > 0) and np.all(np.diff(z[10:]) >= 0)
    assert 0 < z[10] < 1 and z[-1] > 0.999
    assert_allclose(low_pass(np.ones(5), spec.bandwidth_hz, DT), 1.0)


def test_pole_gain_is_minus_3db_at_the_cutoff():
    for f in (1.0, 10.0, 30.0, 45.0):
        a = pole_gain(f, DT)
        w = 2 * np.pi * f * DT
        gain = a / abs(1 - (1 - a) * np.exp(-1j * w))
        assert_allclose(gain, 1 / np.sqrt(2), rtol=1e-12)
    assert pole_gain(60.0, DT) == 1.0  # above Nyquist: the sampling limits the bandwidth
    assert_allclose(pole_gain(0.1, DT), 1 - np.exp(-2 * np.pi * 0.1 * DT), rtol=1e-3)


def test_sensed_states_shape_seeded_and_noise_free_limit(demos):
    d = demos[0]
    a = sensed_states(d, SensorModel(1.0), 7)
    assert a.shape == (len(d["t"]), len(SENSED_STATE_NAMES))
    assert_array_equal(a, sensed_states(d, SensorModel(1.0), 7))
    assert not np.allclose(a, sensed_states(d, SensorModel(1.0), 8))
    # noise-free sensors: forces and relative positions are the logged ones (up to the lag)
    clean = sensed_states(d, SensorModel(0.0), 0)
    left = d["contact.left_hand.box"]
    force = np.where(left[:, 0] > 0, left[:, 1], 0.0) / 10.0
    assert_allclose(clean[:, SENSED_FORCE_COLUMNS[0]], low_pass(force, 30.0, DT), atol=1e-12)
    assert np.max(np.abs(clean[:, 0:3] - d["left_rel"])) < 0.02  # 40 Hz lag of the hands
    assert np.all(clean[:, SENSED_AREA_COLUMNS] >= 0)
    states, actions = sensed_sequence(d, SensorModel(1.0), 7)
    assert_array_equal(states, a[1:])
    assert actions.shape == (len(d["t"]) - 1, 12)
    assert sensed_transition_features(states).shape == (len(states), 12)


def test_no_column_comes_from_the_phase_or_the_contact_thresholds(demos, monkeypatch):
    d = demos[1]
    ref = sensed_states(d, SensorModel(3.0), 11)
    relabelled = {**d, "phase": np.random.default_rng(0).permutation(d["phase"])[::-1] + 1}
    assert_array_equal(sensed_states(relabelled, SensorModel(3.0), 11), ref)
    without = {k: v for k, v in d.items() if k != "phase"}
    assert_array_equal(sensed_states(without, SensorModel(3.0), 11), ref)
    for name in ("contact_flag", "hysteresis_step", "ON_FORCE", "OFF_FORCE", "touching"):
        assert name not in vars(sensing_module)
    # other contact thresholds, or a contact_flag that may not be called at all
    monkeypatch.setattr(features_module, "ON_FORCE", 7.0)
    monkeypatch.setattr(features_module, "OFF_FORCE", 3.0)

    def forbidden(*args, **kwargs):
        raise AssertionError("contact_flag must not be used by the sensed state")

    monkeypatch.setattr(features_module, "contact_flag", forbidden)
    monkeypatch.setattr(features_module, "hysteresis_step", forbidden)
    assert_array_equal(sensed_states(d, SensorModel(3.0), 11), ref)


def test_bad_inputs_raise_value_errors(demos):
    d = demos[0]
    with pytest.raises(ValueError, match="noise_scale"):
        SensorModel(-1.0)
    with pytest.raises(ValueError, match="specs misses"):
        SensorModel(1.0, specs={"wrist_force": SENSOR_SPECS["wrist_force"]})
    with pytest.raises(ValueError, match="name must be one of"):
        SensorModel().measure("sonar", np.zeros(5), 0, DT)
    with pytest.raises(ValueError, match="bandwidth_hz"):
        low_pass(np.zeros(5), -1.0, DT)
    with pytest.raises(ValueError, match="dt"):
        low_pass(np.zeros(5), 10.0, 0.0)
    with pytest.raises(ValueError, match="sensors"):
        sensed_states(d, "ati", 0)
    with pytest.raises(ValueError, match="misses the keys"):
        sensed_states({k: v for k, v in d.items() if k != "box_pose"}, SensorModel(), 0)
    with pytest.raises(ValueError, match="box_pose"):
        sensed_states({**d, "box_pose": d["box_pose"][:, :3]}, SensorModel(), 0)
    with pytest.raises(ValueError, match="vibration"):
        sensed_states({**d, "vibration": np.full(len(d["t"]), np.nan)}, SensorModel(), 0)
    with pytest.raises(ValueError, match="states"):
        sensed_transition_features(np.zeros((4, 16)))


def test_model_params_never_name_the_ground_truth_columns():
    p = sensed_model_params()
    assert p["init"] == "contacts"
    assert set(p["level_columns"]) == {SENSED_STATE_NAMES.index(n)
                                       for n in ("left_area", "right_area", "box_lift")}
    assert set(p["regressor_columns"]).isdisjoint(p["level_columns"])


# ---------------------------------------------------------------------- the threshold rule
def _synthetic_rule_case(rng, n=300):
    """Sensed-state rows with a known phase pattern: left touches at 50 (force 2 N), right at
    100, the box rises from 180; light noise on the forces."""
    s = np.zeros((n, len(SENSED_STATE_NAMES)))
    z = np.zeros(n, dtype=int)
    left, right = np.arange(n) >= 50, np.arange(n) >= 100
    lifted = np.arange(n) >= 180
    s[:, SENSED_FORCE_COLUMNS[0]] = (2.0 * left + rng.normal(0, 0.05, n)) / 10.0
    s[:, SENSED_FORCE_COLUMNS[1]] = (2.0 * right + rng.normal(0, 0.05, n)) / 10.0
    s[:, SENSED_STATE_NAMES.index("box_height")] = np.where(
        lifted, 1e-3 * (np.arange(n) - 178), 0.0) + rng.normal(0, 2e-4, n)
    z[left], z[right & ~left] = 1, 2
    z[left & right] = 3
    z[lifted] = 4
    return s, z


def test_hysteresis_grid_switches_on_above_and_off_below():
    x = np.array([0.0, 0.6, 0.3, 0.1, 0.04, 0.6])
    out = hysteresis_grid(x, np.array([0.5, 0.2]), np.array([0.05, 0.2]))
    assert_array_equal(out[:, 0], [False, True, True, True, False, True])
    assert_array_equal(out[:, 1], [False, True, True, False, False, True])


def test_rule_fit_recovers_a_separating_threshold(tmp_path):
    rng = np.random.default_rng(2)
    train = [_synthetic_rule_case(rng) for _ in range(3)]
    rule = ThresholdPhaseRule(cues=("height",)).fit([s for s, _ in train], [z for _, z in train])
    assert 0.15 < rule.on_force_ < 1.9 and rule.off_force_ <= rule.on_force_
    assert 5e-4 <= rule.lift_on_ < 3e-3
    assert rule.lift_cue_ == "height"
    assert rule.train_accuracy_ > 0.99
    s, z = _synthetic_rule_case(rng)
    pred = rule.predict(s)
    assert pred.dtype == np.int64
    assert np.mean(pred == z) > 0.99
    # saved and loaded, the rule predicts the same phases
    path = tmp_path / "rule.npz"
    rule.save(path)
    loaded = ThresholdPhaseRule.load(path)
    assert (loaded.lift_cue_, loaded.on_force_, loaded.lift_off_) == (
        rule.lift_cue_, rule.on_force_, rule.lift_off_)
    np.testing.assert_array_equal(loaded.predict(s), pred)
    with pytest.raises(ValueError, match="not fitted"):
        ThresholdPhaseRule().save(tmp_path / "unfitted.npz")


def test_rule_bad_inputs():
    rule = ThresholdPhaseRule()
    with pytest.raises(ValueError, match="not fitted"):
        rule.predict(np.zeros((5, len(SENSED_STATE_NAMES))))
    s, z = _synthetic_rule_case(np.random.default_rng(0), 50)
    with pytest.raises(ValueError, match="same length"):
        rule.fit([s], [])
    with pytest.raises(ValueError, match="labels in 0..4"):
        rule.fit([s], [z + 5])
    with pytest.raises(ValueError, match="SENSED_STATE_NAMES"):
        rule.fit([s[:, :16]], [z])
    with pytest.raises(ValueError, match="cues"):
        ThresholdPhaseRule(cues=("table",)).fit([s], [z])
    with pytest.raises(ValueError, match="off_fractions"):
        ThresholdPhaseRule(off_fractions=(1.5,)).fit([s], [z])
