"""Phase tracking in a diagram: the PhaseEstimator runs with the station during scripted
grasp-and-lifts and its most likely phase matches the ground-truth contact phase.

End to end on real physics: ``N_TRAIN`` scripted demonstrations simulated in the
``bimanual_box`` station (the set several tests share, ``tests._regression_data``, simulated
once per machine), a STARHMM is fit to them by EM (contact-pattern initialisation; the
ground-truth phases are never used to fit), then new demonstrations (seeds never used for
learning) run with :func:`diagrams.bimanual.run_tracked_demonstration`: the
``PhaseStateFeatures`` + ``PhaseEstimator`` read the station's ports during the simulation. The
learned phases are named by matching them to the true ones on the *training* demonstrations
(Hungarian); the held-out runs are scored with that fixed naming.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from diagrams.bimanual import (
    Demonstration,
    DemonstrationConfig,
    run_tracked_demonstration,
)
from models.phase import (
    FIRST_SAMPLE,
    STARHMM,
    action_features,
    demonstration_sequence,
    match_phases,
    phase_model_params,
)
from tests._regression_data import FIRST_SEED, N_DEMONSTRATIONS, regression_demonstrations

N_TRAIN = N_DEMONSTRATIONS
# seeds 100-115, the set the task-loop regression test learns from (simulated once per machine,
# cached): 8 right-hand-first and 8 left-hand-first demonstrations (the fixture checks >= 5 of
# each: with fewer, that order's one-hand phase is under-determined by a few hundred steps of
# 16-dimensional dynamics). The held-out seeds: 4000 right-first, 4009 and 4012 left-first.
TRAIN_SEED, TEST_SEEDS = FIRST_SEED, (4000, 4009, 4012)


@pytest.fixture(scope="module")
def learned():
    directory = regression_demonstrations()
    demos = [Demonstration.load(p) for p in sorted(directory.glob("*.npz"))]
    assert len(demos) == N_TRAIN
    first = [d.meta["first_hand"] for d in demos]
    assert min(first.count("left"), first.count("right")) >= 5, first
    seqs = [demonstration_sequence(d.arrays) for d in demos]
    model = STARHMM(5, **phase_model_params(), min_transition_count=2, n_restarts=1,
                    max_iter=60, random_state=0)
    model.fit(seqs)
    truth = np.concatenate([d["phase"][FIRST_SAMPLE:] for d in demos])
    labels = np.concatenate([model.predict(s, a) for s, a in seqs])
    naming = match_phases(truth, labels, 5, 5)  # learned index -> true phase (scoring only)
    return model, naming


@pytest.fixture(scope="module")
def tracked(learned):
    model, _ = learned
    return [run_tracked_demonstration(model, DemonstrationConfig(seed=s)) for s in TEST_SEEDS]


def test_online_state_and_belief_equal_the_offline_ones(learned, tracked):
    """The diagram computes what the offline pipeline computes from the logged run.

    The logged ``phase.state`` is the offline state exactly. The estimator's own updates read
    the station one plant step (5 ms) after the log's sample (the plant's step at ``t_k`` runs
    before the other discrete updates at ``t_k``; measured, see ``diagrams/phase_tracking``), so
    around contact events it sees a slightly different signal: its belief may switch a sample
    earlier, or follow a flag blip the log does not show."""
    model, _ = learned
    for demo in tracked:
        states, actions = demonstration_sequence(demo.arrays)
        assert_allclose(demo["phase.state"][FIRST_SAMPLE:], states, rtol=0, atol=1e-12)
        assert_array_equal(demo["phase.action"], demo["action"])
        assert_array_equal(action_features(demo["phase.action"][FIRST_SAMPLE:]), actions)
        # a log at t_k sees the estimator before its update at t_k: row k + 1 holds sample k
        belief = demo["phase.belief"][FIRST_SAMPLE + 1 :]
        assert_allclose(belief.sum(axis=1), 1.0, atol=1e-9)
        offline = model.filter(states, actions)[: len(belief)]
        assert np.mean(belief.argmax(axis=1) == offline.argmax(axis=1)) >= 0.99
        belief_differs = np.abs(belief - offline).max(axis=1) > 1e-6
        assert np.mean(belief_differs) <= 0.03


def test_most_likely_phase_matches_the_ground_truth(learned, tracked):
    model, naming = learned
    hits, total = 0, 0
    for demo in tracked:
        assert demo.succeeded()  # the box was lifted and held: all five phases occur
        most = demo["phase.most_likely"][FIRST_SAMPLE + 1 :]
        truth = demo["phase"][FIRST_SAMPLE : FIRST_SAMPLE + len(most)]
        assert_array_equal(np.unique(truth), [0, int(truth[truth > 0][0]), 3, 4])
        hits += int(np.sum(naming[most] == truth))
        total += len(truth)
    accuracy = hits / total
    print(f"\nin-diagram phase accuracy {accuracy:.4f} over {total} steps")
    assert accuracy >= 0.95
