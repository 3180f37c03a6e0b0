"""PhaseEstimator in a Drake diagram against the offline STARHMM filter."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from models.phase import ARHMM, STARHMM, OnlinePhaseFilter
from systems.phase import PhaseEstimator
from tests.models.phase.test_starhmm import sample_data, true_model

PERIOD = 0.01


def squared(features: np.ndarray) -> np.ndarray:
    return np.hstack([features, features**2])


def run_in_diagram(model, states, actions, features=None, reset_at=None):
    """Feed sampled sequences through TrajectorySources; read the outputs after each update."""
    times = PERIOD * np.arange(len(states))
    builder = DiagramBuilder()
    est = builder.AddSystem(PhaseEstimator(model, PERIOD))
    for name, values in (("state", states), ("action", actions), ("features", features)):
        if values is None:
            continue
        src = builder.AddSystem(
            TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, values.T))
        )
        src.set_name(f"{name}_source")
        builder.Connect(src.get_output_port(), est.GetInputPort(name))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = est.GetMyContextFromRoot(sim.get_mutable_context())
    beliefs, most = [], []
    for k, t in enumerate(times):
        if reset_at is not None and k == reset_at:
            est.reset(ctx)
        sim.AdvanceTo(t + 0.5 * PERIOD)  # the update at t has run, the next has not
        beliefs.append(est.GetOutputPort("phase.belief").Eval(ctx).copy())
        most.append(est.GetOutputPort("phase.most_likely").Eval(ctx)[0])
    return np.array(beliefs), np.array(most), est


def test_ports_and_names():
    est = PhaseEstimator(true_model(), PERIOD)
    assert est.get_name() == "phase_estimator"
    assert est.num_input_ports() == 2
    assert est.GetInputPort("state").size() == 2 and est.GetInputPort("action").size() == 2
    assert est.GetOutputPort("phase.belief").size() == 3
    assert est.GetOutputPort("phase.most_likely").size() == 1


def test_matches_offline_filter_in_a_diagram():
    model, seqs, phases = sample_data(1, 150, seed=21)
    s, a = seqs[0]
    beliefs, most, _ = run_in_diagram(model, s, a)
    offline = model.filter(s, a)
    assert_allclose(beliefs, offline, atol=1e-9, rtol=0)
    assert_array_equal(most, np.argmax(offline, axis=1))
    assert np.mean(most == phases[0]) >= 0.95  # and it tracks the true phase


def test_with_features_and_feature_map_matches_offline():
    _, seqs, _ = sample_data(6, 120, seed=5)
    rng = np.random.default_rng(0)
    data = [(s, a, s + 0.01 * rng.normal(size=s.shape)) for s, a in seqs]
    model = STARHMM(3, feature_map=squared, transition_actions=True, n_restarts=1, max_iter=5,
                    random_state=0).fit(data)
    s, a, f = data[0]
    beliefs, _, est = run_in_diagram(model, s, a, f)
    assert est.num_input_ports() == 3 and est.GetInputPort("features").size() == 2
    assert_allclose(beliefs, model.filter(s, a, f), atol=1e-9, rtol=0)


def test_arhmm_baseline_runs_in_a_diagram():
    _, seqs, _ = sample_data(4, 100, seed=8)
    model = ARHMM(3, n_restarts=1, max_iter=5, random_state=0).fit(seqs)
    s, a = seqs[1]
    beliefs, _, _ = run_in_diagram(model, s, a)
    assert_allclose(beliefs, model.filter(s, a), atol=1e-9, rtol=0)


def test_reset_restarts_the_episode():
    model, seqs, _ = sample_data(2, 80, seed=13)
    s = np.vstack([seqs[0][0], seqs[1][0]])
    a = np.vstack([seqs[0][1], seqs[1][1]])
    beliefs, _, _ = run_in_diagram(model, s, a, reset_at=80)
    assert_allclose(beliefs[:80], model.filter(*seqs[0]), atol=1e-9, rtol=0)
    assert_allclose(beliefs[80:], model.filter(*seqs[1]), atol=1e-9, rtol=0)


def test_online_filter_step_matches_model_filter():
    model, seqs, _ = sample_data(1, 30, seed=2)
    s, a = seqs[0]
    online = OnlinePhaseFilter(model)
    offline = model.filter(s, a)
    log_b = online.log_startprob
    for t in range(len(s) - 1):
        log_b = online.step(log_b, s[t], a[t], None, s[t + 1])
        assert_allclose(np.exp(log_b), offline[t + 1], atol=1e-12)


def test_bad_arguments():
    with pytest.raises(ValueError, match="period"):
        PhaseEstimator(true_model(), 0.0)
    with pytest.raises(ValueError, match="fitted"):
        PhaseEstimator(STARHMM(3), PERIOD)
    with pytest.raises(ValueError, match="initial_belief"):
        PhaseEstimator(true_model(), PERIOD, initial_belief=np.ones(2))
    with pytest.raises(ValueError, match="probability vector"):
        PhaseEstimator(true_model(), PERIOD, initial_belief=np.ones(3))


def test_online_log_transitions_match_the_model(rng):
    model = true_model()
    model.transitions_.exit_weights = rng.normal(size=(3, 3))
    model.transitions_.entry_weights = rng.normal(size=(3, 3, 3))
    online = OnlinePhaseFilter(model)
    for _ in range(20):
        phi = np.append(rng.normal(size=2) * 10.0, 1.0)
        assert_allclose(online.log_transitions(phi), model.transitions_.log_matrices(phi),
                        atol=1e-12)
