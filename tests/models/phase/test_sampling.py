"""The STARHMM sampler's ``state_noise_scale``: 1 is the fitted model, other values scale the
auto-regressed columns' noise only (a level column keeps its spread about the level)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.phase import STARHMM
from models.phase._sampling import rollout
from tests.models.phase.test_starhmm import CHAIN, sample_data

LEVEL_VARIANCE = 0.01


@pytest.fixture(scope="module")
def level_model():
    """Two auto-regressed columns and a 0/1 flag (phases 1 and 2) as a level column."""
    _, seqs, phases = sample_data(8, 150, seed=8)
    data = [(np.column_stack([s, (z >= 1).astype(float)]), a)
            for (s, a), z in zip(seqs, phases, strict=True)]
    model = STARHMM(3, init="segments", transition_mask=CHAIN, regressor_columns=[0, 1],
                    level_columns=[2], level_variance=LEVEL_VARIANCE, n_restarts=1,
                    max_iter=20, random_state=0).fit(data)
    return model, data


def residuals(model, states, phases, actions):
    """``s_{t+1}`` minus the mean dynamics of the phase ``z_{t+1}``, shape (T - 1, ds)."""
    x = np.hstack([states[:-1][:, model.regressor_columns_], actions,
                   np.ones((len(actions), 1))])
    return states[1:] - np.einsum("tij,tj->ti", model.dynamics_[phases[1:]], x)


def test_scale_one_is_the_fitted_model(level_model):
    model, data = level_model
    s, a = data[0]
    ref = model.sample(s[0], None, a, len(s), 3)
    for out in (rollout(model, s[0], None, a, len(s), 3),
                rollout(model, s[0], None, a, len(s), 3, state_noise_scale=1.0)):
        for x, y in zip(out, ref, strict=True):
            assert_array_equal(x, y)


def test_scale_multiplies_the_regressed_noise_only(level_model):
    model, data = level_model
    s, a = data[1]
    last = 2  # CHAIN: phase 2 cannot be left
    full = rollout(model, s[0], last, a, len(s), 11)
    half = rollout(model, s[0], last, a, len(s), 11, state_noise_scale=0.5)
    assert_array_equal(full[1], last)
    assert_array_equal(half[1], last)
    r_full = residuals(model, full[0], full[1], full[2])
    r_half = residuals(model, half[0], half[1], half[2])
    assert_allclose(r_half[:, :2], 0.5 * r_full[:, :2], atol=1e-12)
    assert_allclose(r_half[:, 2], r_full[:, 2], atol=1e-12)
    # the unscaled noise has the fitted covariance's spread
    assert_allclose(r_full[:, :2].std(axis=0), np.sqrt(np.diag(model.covariances_[last])[:2]),
                    rtol=0.15)


def test_scale_zero_keeps_the_level_spread(level_model):
    model, data = level_model
    s, a = data[2]
    states, phases, actions = rollout(model, s[0], None, a, len(s), 5, state_noise_scale=0.0)
    r = residuals(model, states, phases, actions)
    assert_allclose(r[:, :2], 0.0, atol=1e-12)
    assert_allclose(r[:, 2].std(), np.sqrt(LEVEL_VARIANCE), rtol=0.15)
    # deterministic ignores the scale: the mean state and the most likely phase
    det = rollout(model, s[0], 0, a, len(s), 5, deterministic=True, state_noise_scale=0.3)
    ref = model.sample(s[0], 0, a, len(s), 5, deterministic=True)
    assert_array_equal(det[0], ref[0])


@pytest.mark.parametrize("bad, error", [(-0.1, ValueError), (np.nan, ValueError),
                                        ("half", TypeError)])
def test_bad_scale_raises(level_model, bad, error):
    model, data = level_model
    s, a = data[0]
    with pytest.raises(error, match="state_noise_scale"):
        rollout(model, s[0], 0, a, 5, 0, state_noise_scale=bad)
