"""Scoring sampled rollouts against demonstrated phase orders: runs, failure kinds, scores."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from models.phase import STARHMM, match_phases, rollout_batch, start_distribution
from models.phase._rollout_scores import (
    FAILURE_KINDS,
    phase_runs,
    rollout_failure,
    rollout_scores,
)
from tests.models.phase.test_starhmm import CHAIN, sample_data


def test_phase_runs():
    values, lengths = phase_runs([0, 0, 1, 3, 3, 3])
    assert_array_equal(values, [0, 1, 3])
    assert_array_equal(lengths, [2, 1, 3])
    values, lengths = phase_runs([])
    assert values.size == 0 and lengths.size == 0


DEMO = [0] * 5 + [1] * 5 + [3] * 5 + [4] * 5  # order 0, 1, 3, 4


@pytest.mark.parametrize("sampled, kind", [
    (DEMO, None),
    ([0] * 3 + [1] * 9 + [3] * 3 + [4] * 5, None),          # other timing, same order
    ([1] * 5 + [1] * 5 + [3] * 5 + [4] * 5, "start phase"),
    ([0] * 5 + [1] * 4 + [2] * 2 + [1] + [3] * 4 + [4] * 4, "flicker"),
    ([0] * 5 + [1] * 5 + [3] * 10, "stopped early"),
    (DEMO + [0] * 3, "went past the end"),
    ([0] * 5 + [2] * 5 + [3] * 5 + [4] * 5, "wrong branch"),  # the other hand first
    ([0] * 10 + [3] * 5 + [4] * 5, "other"),                  # a phase skipped
    ([0] * 5 + [1] * 5 + [0] * 3 + [3] * 3 + [4] * 4, "other"),  # a move back
])
def test_failure_kinds(sampled, kind):
    assert rollout_failure(sampled, DEMO) == kind
    assert kind is None or kind in FAILURE_KINDS


def test_flicker_steps_sets_what_counts_as_a_flicker():
    sampled = [0] * 5 + [2] * 3 + [1] * 4 + [3] * 4 + [4] * 4
    assert rollout_failure(sampled, DEMO) == "wrong branch"
    assert rollout_failure(sampled, DEMO, flicker_steps=3) == "flicker"


def test_bad_labels_raise():
    with pytest.raises(ValueError, match="sampled"):
        rollout_failure([0.5, 1.0], DEMO)
    with pytest.raises(ValueError, match="not be empty"):
        rollout_failure([], DEMO)


@pytest.fixture(scope="module")
def chain_model():
    _, seqs, phases = sample_data(10, 150, seed=4)
    model = STARHMM(3, init="segments", transition_mask=CHAIN, n_restarts=1, max_iter=20,
                    random_state=0).fit(seqs[:8])
    pred = np.concatenate([model.predict(s, a) for s, a in seqs[:8]])
    mapping = match_phases(np.concatenate(phases[:8]), pred, 3, 3)
    return model, seqs[8:], phases[8:], mapping


def test_scores_count_every_rollout_and_repeat_with_the_seed(chain_model):
    model, seqs, phases, mapping = chain_model
    out = rollout_scores(model, seqs, phases, mapping, 6, 0)
    assert out["n_rollouts"] == 12
    n_failed = sum(out["rollout_failures"].values())
    assert set(out["rollout_failures"]) == set(FAILURE_KINDS)
    assert round(out["rollout_order"] * 12) == 12 - n_failed
    # the same seed, the same rollouts: a direct recomputation with rollout_batch
    gen, ok = np.random.default_rng(0), []
    for (s, a), z in zip(seqs, phases, strict=True):
        _, Z = rollout_batch(model, s[0], None, a[:len(s) - 1], 6, gen)
        ok.extend(rollout_failure(mapping[zs], z) is None for zs in Z)
    assert out["rollout_order"] == np.mean(ok)
    # the learned chain (mask CHAIN, start in phase 0) cannot branch, move back or start
    # elsewhere: its rollouts fail only by timing (the random demonstrated actions leave
    # some demonstrations in phase 1 at the end)
    failures = out["rollout_failures"]
    assert failures["start phase"] == failures["wrong branch"] == failures["other"] == 0
    assert failures["stopped early"] + failures["went past the end"] == n_failed
    assert out["rollout_order"] >= 0.5
    assert out["rollout_final_phase"] == out["rollout_order"]


def test_a_wrong_naming_fails_every_rollout(chain_model):
    model, seqs, phases, mapping = chain_model
    out = rollout_scores(model, seqs, phases, mapping[::-1].copy(), 3, 1,
                         state_noise_scale=0.5)
    assert out["rollout_order"] == 0.0
    assert out["state_noise_scale"] == 0.5
    assert out["rollout_failures"]["start phase"] == 6


def test_the_two_samplers_draw_the_same_distribution(chain_model):
    """``rollout`` (one at a time, as STARHMM.sample) and ``rollout_batch`` (vectorised) sample
    the same model: start phase from p(z_0 | s_0), the steps of the first and second switch,
    and the end state, compared over 300 draws each (within 4 standard errors)."""
    model, seqs, _, _ = chain_model
    s, a = seqs[0]
    T = len(s)
    gen = np.random.default_rng(7)
    one = [model.sample(s[0], None, a, T, gen) for _ in range(300)]
    S1, Z1 = np.array([o[0] for o in one]), np.array([o[1] for o in one])
    S2, Z2 = rollout_batch(model, s[0], None, a[:T - 1], 300, gen)
    assert S2.shape == S1.shape and Z2.shape == Z1.shape
    start = start_distribution(model, s[0])
    for Z in (Z1, Z2):
        assert np.all(np.abs(np.bincount(Z[:, 0], minlength=3) / 300 - start)
                      <= 4 * np.sqrt(start * (1 - start) / 300) + 1e-12)
    for stat in (lambda Z, S: np.argmax(Z >= 1, axis=1), lambda Z, S: np.argmax(Z >= 2, axis=1),
                 lambda Z, S: S[:, -1, 0]):
        x, y = stat(Z1, S1).astype(float), stat(Z2, S2).astype(float)
        se = np.sqrt(x.var() / 300 + y.var() / 300) + 1e-12
        assert abs(x.mean() - y.mean()) < 4 * se
    # deterministic: the most likely start phase for every sample
    _, Zd = rollout_batch(model, s[0], None, a[:T - 1], 3, deterministic=True)
    assert np.all(Zd[:, 0] == np.argmax(start))
