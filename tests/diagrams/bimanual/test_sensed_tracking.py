"""Phase tracking on the sensed state in the loop: SensedPhaseState + PhaseEstimator in the
station during scripted grasp-and-lifts.

End to end on real physics: the STARHMM is fit by EM (sensed contact-pattern initialisation,
no ground truth) on the offline sensed states of the shared regression demonstrations
(``tests._regression_data``, seeds 100-115, simulated once per machine); the threshold rule's
thresholds and the learned phases' names come from those training demonstrations' ground
truth. New demonstrations (seeds never used for learning) then run with the sensed state and
the estimator in the diagram, and the logged estimate is scored per step against the ground
truth of the same run.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from diagrams.bimanual import Demonstration, DemonstrationConfig
from diagrams.bimanual._sensed_tracking import (
    fit_sensed_tracking,
    in_loop_agreement,
    in_loop_labels,
    in_loop_rule_labels,
    run_sensed_demonstration,
)
from models.phase import FIRST_SAMPLE, action_features
from models.phase._sensing import SENSED_STATE_NAMES, SensorModel
from tests._regression_data import regression_demonstrations

# held out: 4000 right-hand-first, 4009 left-hand-first (1x noise), 4012 left-first at 3x
RUNS = ((4000, 1.0), (4009, 1.0), (4012, 3.0))


@pytest.fixture(scope="module")
def fitted():
    directory = regression_demonstrations()
    demos = [Demonstration.load(p).arrays for p in sorted(directory.glob("*.npz"))]
    return {noise: fit_sensed_tracking(demos, SensorModel(noise), noise_seed=0)
            for noise in sorted({n for _, n in RUNS})}


@pytest.fixture(scope="module")
def runs(fitted):
    return [(run_sensed_demonstration(fitted[noise], DemonstrationConfig(seed=seed)), noise)
            for seed, noise in RUNS]


def test_logged_arrays_are_the_loop_s_inputs(fitted, runs):
    for demo, noise in runs:
        n = len(demo["t"])
        assert demo["phase.sensed"].shape == (n, len(SENSED_STATE_NAMES))
        assert demo["phase.belief"].shape == (n, 5)
        assert_array_equal(demo["phase.action"], demo["action"])
        assert demo.meta["noise_scale"] == noise and demo.meta["noise_seed"] == demo.meta["seed"]
        # a log at t_k sees the updates before t_k: row k + 1 holds sample k
        belief = demo["phase.belief"][FIRST_SAMPLE + 1:]
        assert_allclose(belief.sum(axis=1), 1.0, atol=1e-9)
        assert_array_equal(demo["phase.most_likely"][FIRST_SAMPLE + 1:], belief.argmax(axis=1))
        sensed = demo["phase.sensed"][1:]
        # the tracked box x: the true one plus the tracker's bias and noise (1.5 and 1 mm at
        # 1x: within 6 standard deviations of both), lagged by its 10 Hz filter
        err = sensed[:, 17] - demo["box_pose"][:-1, 0]
        assert np.abs(err).max() < 6 * noise * (1.5e-3 + 1e-3) + 2e-3
        # lifted at the end: box_lift saturates, the wrists carry the box's weight
        assert sensed[-1, 21] > 0.9
        weight = 9.81 * demo.meta["box_mass"] / 10.0
        assert abs(np.median(sensed[-50:, 20]) - weight) < 0.2 * weight
        # the estimator's action is the commanded velocity's features
        assert action_features(demo["phase.action"]).shape == (n, 12)


def test_in_loop_agreement_with_the_ground_truth(fitted, runs):
    per_noise = {}
    for demo, noise in runs:
        assert demo.succeeded()  # the box was lifted and held: all five phases occur
        tracking = fitted[noise]
        est, true = in_loop_labels(demo, tracking.naming)
        assert len(est) == len(true) == len(demo["t"]) - 1 - FIRST_SAMPLE
        assert_array_equal(np.unique(true), [0, int(true[true > 0][0]), 3, 4])
        rule, _ = in_loop_rule_labels(demo, tracking.rule)
        per_noise.setdefault(noise, []).append(demo)
        print(f"\nseed {demo.meta['seed']}, noise {noise:g}x: STARHMM in the loop "
              f"{np.mean(est == true):.4f}, rule {np.mean(rule == true):.4f}")
        assert np.mean(est == true) >= 0.93  # one run
        assert np.mean(rule == true) >= 0.93
    for noise, demos in per_noise.items():
        accuracy = in_loop_agreement(demos, fitted[noise].naming)
        assert accuracy >= 0.95, (noise, accuracy)  # the in-loop target


def test_bad_arguments_raise(fitted, runs):
    tracking = fitted[1.0]
    with pytest.raises(ValueError, match="run_sensed_demonstration"):
        in_loop_labels({"phase": np.zeros(10)}, tracking.naming)
    with pytest.raises(ValueError, match="demos"):
        in_loop_agreement([], tracking.naming)
    with pytest.raises(ValueError, match="sensors"):
        fit_sensed_tracking([runs[0][0].arrays] * 2, 1.0)
    with pytest.raises(ValueError, match="demos"):
        fit_sensed_tracking([runs[0][0].arrays], SensorModel(1.0))
