"""STARHMM level columns: indicators predicted by a per-phase level, with a fixed variance, that
also give the first state of a sequence an emission (and the online filter's first update)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.framework import DiagramBuilder

from models.phase import STARHMM
from systems.phase import PhaseEstimator
from tests.models.phase.test_starhmm import sample_data

LEVEL_VARIANCE = 0.01


def with_flag(seqs, phases, rng):
    """Append a contact-like flag (1 in phases 1 and 2) and a force that co-varies with it."""
    out = []
    for (s, a), z in zip(seqs, phases, strict=True):
        flag = (z >= 1).astype(float)
        force = 3.0 * flag + 0.05 * rng.standard_normal(len(z))
        out.append((np.column_stack([s, flag, force]), a))
    return out


@pytest.fixture(scope="module")
def level_model():
    rng = np.random.default_rng(5)
    _, seqs, phases = sample_data(12, 200, seed=8)
    data = with_flag(seqs, phases, rng)
    model = STARHMM(3, init="segments", regressor_columns=[0, 1, 3], level_columns=[2],
                    level_variance=LEVEL_VARIANCE, n_restarts=1, random_state=0).fit(data)
    return model, data, phases


def test_level_rows_hold_only_the_phase_level(level_model):
    model, data, phases = level_model
    assert_array_equal(model.level_columns_, [2])
    assert_array_equal(model.dynamics_[:, 2, :-1], 0.0)
    # the levels are the flag's mean per phase: 0 in phase 0, 1 in phases 1 and 2
    labels = np.concatenate([model.predict(s, a) for s, a in data])
    flags = np.concatenate([s[:, 2] for s, _ in data])
    for k in range(3):
        if np.any(labels == k):
            assert_allclose(model.c_[k, 2], flags[labels == k].mean(), atol=0.02)
    # fixed, uncorrelated variance
    assert_allclose(model.covariances_[:, 2, 2], LEVEL_VARIANCE)
    assert_array_equal(model.covariances_[:, 2, [0, 1, 3]], 0.0)
    assert_array_equal(model.covariances_[:, [0, 1, 3], 2], 0.0)
    truth = np.concatenate(phases)
    assert np.mean(labels == truth) > 0.95  # segments init keeps the chain's order


def test_first_state_emission_and_filter_row_zero(level_model):
    model, data, _ = level_model
    s0 = np.stack([s[0] for s, _ in data[:3]])
    ll = model.initial_log_likelihood(s0)
    var = model.covariances_[:, 2, 2]
    manual = -0.5 * ((s0[:, None, 2] - model.c_[None, :, 2]) ** 2 / var + np.log(2 * np.pi * var))
    assert_allclose(ll, manual, rtol=1e-12)
    s, a = data[0]
    row0 = model.filter(s, a)[0]
    with np.errstate(divide="ignore"):
        expected = np.log(model.startprob_) + ll[0]
    expected = np.exp(expected - expected.max())
    assert_allclose(row0, expected / expected.sum(), atol=1e-12)
    # the log-likelihood now includes the first state's flag
    assert np.isfinite(model.score(s, a))


def test_estimator_first_update_and_start_time(level_model):
    """Updates on the grid ``k period`` before ``start_time`` change nothing; from it on, the
    belief is the offline filter's, the first update giving row 0."""
    model, data, _ = level_model
    s, a = data[1]
    period, start = 0.01, 0.02
    builder = DiagramBuilder()
    est = builder.AddSystem(PhaseEstimator(model, period, start_time=start))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    est_ctx = est.GetMyContextFromRoot(ctx)
    offline = model.filter(s, a)
    initial = est.GetOutputPort("phase.belief").Eval(est_ctx).copy()
    for k in range(22):
        ctx.SetTime(k * period)
        t = k - 2  # the sample the update at k * period reads
        est.GetInputPort("state").FixValue(est_ctx, s[max(t, 0)])
        est.GetInputPort("action").FixValue(est_ctx, a[max(t, 0)])
        values = est.EvalUniquePeriodicDiscreteUpdate(est_ctx)
        est_ctx.SetDiscreteState(0, values.get_vector(0).value())
        belief = est.GetOutputPort("phase.belief").Eval(est_ctx)
        assert_allclose(belief, initial if t < 0 else offline[t], atol=1e-9)
    attribute = est.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attribute.period_sec() == pytest.approx(period)
    assert attribute.offset_sec() == 0.0  # on the grid of the other control-rate systems
    with pytest.raises(ValueError, match="start_time"):
        PhaseEstimator(model, period, start_time=-1.0)


def test_save_load_keeps_the_level_model(tmp_path, level_model):
    model, data, _ = level_model
    path = model.save(tmp_path / "levels.npz")
    loaded = STARHMM.load(path)
    assert_array_equal(loaded.level_columns_, [2])
    assert loaded.level_variance == LEVEL_VARIANCE
    s, a = data[2]
    assert_allclose(loaded.filter(s, a), model.filter(s, a), atol=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    (dict(level_columns=[7]), "level_columns"),
    (dict(level_columns=[2, 2]), "level_columns"),
    (dict(level_columns=[2], level_variance=0.0), "level_variance"),
])
def test_bad_level_arguments(level_model, kwargs, match):
    _, data, _ = level_model
    with pytest.raises(ValueError, match=match):
        STARHMM(3, n_restarts=1, max_iter=2, **kwargs).fit(data)
    with pytest.raises(ValueError, match="initial_states"):
        level_model[0].initial_log_likelihood(np.zeros((2, 3)))
