"""STARHMM options: merge_short_runs, min_phase_length pruning, dynamics_reg, persistence."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.phase import STARHMM, merge_short_runs

# ---------------------------------------------------------------------- merge_short_runs


@pytest.mark.parametrize(
    ("path", "min_length", "expected"),
    [
        ([0, 0, 0, 2, 1, 1, 1, 1], 2, [0, 0, 0, 0, 1, 1, 1, 1]),  # the docstring example
        ([0, 0, 0, 2, 2, 1, 1, 1], 2, [0, 0, 0, 2, 2, 1, 1, 1]),  # a run of 2 is kept
        ([0, 0, 0, 2, 2, 1, 1, 1], 3, [0, 0, 0, 0, 0, 1, 1, 1]),
        ([0, 0, 0, 2, 3, 1, 1, 1], 2, [0, 0, 0, 0, 0, 1, 1, 1]),  # two short runs in a row
        ([0, 0, 0, 1, 0, 0, 1, 1, 1], 2, [0, 0, 0, 0, 0, 0, 1, 1, 1]),  # back-and-forth flicker
        ([3, 1, 1, 1], 2, [3, 1, 1, 1]),  # the first run is kept whatever its length
        ([1, 1, 1, 2], 2, [1, 1, 1, 1]),  # a short last run is merged
        ([0, 1, 2, 3, 4], 2, [0, 0, 0, 0, 0]),  # all merged into the first
        ([0, 0, 1, 1, 2, 2], 1, [0, 0, 1, 1, 2, 2]),  # 1: unchanged
        ([4, 4, 4], 10, [4, 4, 4]),  # one run
        ([5], 3, [5]),
    ],
)
def test_merge_short_runs_examples(path, min_length, expected):
    out = merge_short_runs(np.array(path), min_length)
    assert out.dtype == np.int64
    assert_array_equal(out, expected)


def test_merge_short_runs_empty_and_input_untouched():
    assert merge_short_runs(np.array([], dtype=int), 3).shape == (0,)
    z = np.array([0, 0, 0, 1, 2, 2, 2])
    merge_short_runs(z, 2)
    assert_array_equal(z, [0, 0, 0, 1, 2, 2, 2])
    assert_array_equal(merge_short_runs([0.0, 0.0, 1.0, 1.0], 1), [0, 0, 1, 1])  # floats, a list


@pytest.mark.parametrize("min_length", [0, -1])
def test_merge_short_runs_bad_min_length(min_length):
    with pytest.raises(ValueError, match="min_length"):
        merge_short_runs(np.array([0, 1, 1]), min_length)


# ---------------------------------------------------------------------- min_phase_length

A_PHASE, B_PHASE, FLICKER = 0, 1, 2


def flicker_sequences(n: int = 4, flicker: int = 2, seed: int = 0):
    """Phase 0 (the state follows the action), then ``flicker`` steps of phase 2 (held), then
    phase 1 (moves back). A level column (0, 1 or 2) tells the phase, so the Viterbi path
    passes through phase 2 for ``flicker`` steps at every transition."""
    rng = np.random.default_rng(seed)
    seqs, labels = [], []
    for _ in range(n):
        lab = np.r_[np.zeros(rng.integers(15, 25), int), np.full(flicker, FLICKER),
                    np.ones(rng.integers(15, 25), int)]
        a = rng.uniform(0.02, 0.05, (len(lab), 1))
        x = [rng.uniform(0.0, 0.1)]
        for t in range(len(lab) - 1):
            gain = {A_PHASE: 1.0, FLICKER: 0.0, B_PHASE: -1.0}[lab[t + 1]]
            x.append(x[-1] + gain * a[t, 0] + 0.002 * rng.standard_normal())
        seqs.append((np.column_stack([x, lab.astype(float)]), a))
        labels.append(lab)
    return seqs, labels


def _flicker_model(seqs, labels, min_phase_length: int, **kwargs) -> STARHMM:
    return STARHMM(3, n_restarts=1, regressor_columns=[0], level_columns=[1],
                   level_variance=0.002, init=labels, min_transition_count=3,
                   min_phase_length=min_phase_length, random_state=0, **kwargs).fit(seqs)


@pytest.fixture(scope="module")
def flicker_data():
    return flicker_sequences()


def test_flicker_moves_are_kept_without_min_phase_length(flicker_data):
    seqs, labels = flicker_data
    model = _flicker_model(seqs, labels, 1)
    assert_allclose(model.c_[:, 1], [0.0, 1.0, 2.0], atol=1e-9)  # the phases are the labels
    for (s, a), lab in zip(seqs, labels, strict=True):
        assert_array_equal(model.predict(s, a), lab)  # the path goes through the flicker
    # 0 -> 2 and 2 -> 1 were each made 4 times, 0 -> 1 never
    expected = np.array([[1, 0, 1], [0, 1, 0], [0, 1, 1]], dtype=bool)
    assert_array_equal(model.transition_mask_, expected)
    assert_array_equal(model.transitions_.mask, expected)


@pytest.mark.parametrize("flicker", [2, 3])
def test_min_phase_length_drops_the_flicker_moves(flicker):
    seqs, labels = flicker_sequences(flicker=flicker)
    model = _flicker_model(seqs, labels, flicker + 1)
    assert model.min_phase_length == flicker + 1
    # counted after merging the flicker into the phase before it: 0 -> 1 four times
    expected = np.array([[1, 1, 0], [0, 1, 0], [0, 0, 1]], dtype=bool)
    assert_array_equal(model.transition_mask_, expected)
    # the pruned entries carry no weight
    assert_array_equal(model.transitions_.entry_weights[~expected], 0.0)
    assert_array_equal(model.transitions_.exit_weights[[1, 2]], 0.0)  # nothing to leave to
    # the path can no longer enter phase 2: the flicker steps are explained by phase 0
    for s, a in seqs:
        z = model.predict(s, a)
        assert FLICKER not in z
        assert np.count_nonzero(np.diff(z)) == 1


def test_min_phase_length_shorter_than_the_flicker_changes_nothing(flicker_data):
    seqs, labels = flicker_data
    a, b = _flicker_model(seqs, labels, 1), _flicker_model(seqs, labels, 2)
    assert_array_equal(a.transition_mask_, b.transition_mask_)
    assert_allclose(a.dynamics_, b.dynamics_)


# ---------------------------------------------------------------------- dynamics_reg

A_TRUE = np.array([[0.8, 0.1], [-0.05, 0.9]])
B_TRUE = np.array([[0.5, 0.0], [0.2, -0.3]])
C_TRUE = np.array([0.01, -0.02])


@pytest.fixture(scope="module")
def linear_data():
    """One linear regime s' = A s + B a + c + noise, actions independent of the states."""
    rng = np.random.default_rng(1)
    seqs = []
    for _ in range(3):
        a = rng.normal(0.0, 1.0, (60, 2))
        s = [rng.normal(0.0, 1.0, 2)]
        for t in range(59):
            s.append(A_TRUE @ s[-1] + B_TRUE @ a[t] + C_TRUE + 0.01 * rng.standard_normal(2))
        seqs.append((np.array(s), a))
    X = np.vstack([np.hstack([s[:-1], a[:-1], np.ones((len(s) - 1, 1))]) for s, a in seqs])
    Y = np.vstack([s[1:] for s, _ in seqs])
    return seqs, X, Y


def _one_phase(seqs, dynamics_reg: float, **kwargs) -> STARHMM:
    return STARHMM(1, n_restarts=1, dynamics_reg=dynamics_reg, random_state=0,
                   **kwargs).fit(seqs)


def test_dynamics_reg_zero_is_least_squares(linear_data):
    seqs, X, Y = linear_data
    model = _one_phase(seqs, 0.0)
    ls = np.linalg.lstsq(X, Y, rcond=None)[0].T
    assert_allclose(model.dynamics_[0], ls, rtol=1e-6, atol=1e-9)
    assert_allclose(model.A_[0], A_TRUE, atol=0.01)  # and it recovers the truth
    assert_allclose(model.B_[0], B_TRUE, atol=0.01)


def test_dynamics_reg_is_the_scale_free_ridge_towards_persistence(linear_data):
    seqs, X, Y = linear_data
    reg = 0.3
    model = _one_phase(seqs, reg)
    G = X.T @ X
    penalty = np.r_[reg * np.diag(G)[:2], 0.0, 0.0, 0.0]  # states only: not actions nor bias
    prior = np.hstack([np.eye(2), np.zeros((2, 3))])  # each state column predicts itself
    expected = np.linalg.solve(G + np.diag(penalty), X.T @ Y + np.diag(penalty) @ prior.T).T
    assert_allclose(model.dynamics_[0], expected, rtol=1e-6, atol=1e-9)
    # between the least squares and persistence, entry by entry
    ls = np.linalg.lstsq(X, Y, rcond=None)[0].T[:, :2]
    assert np.all(np.abs(model.A_[0] - np.eye(2)) < np.abs(ls - np.eye(2)))


def test_large_dynamics_reg_gives_persistence_and_free_actions(linear_data):
    seqs, X, Y = linear_data
    model = _one_phase(seqs, 1e4)
    assert_allclose(model.A_[0], np.eye(2), atol=1e-4)  # |A - I| falls as 1 / dynamics_reg
    # the actions and the offset are then the least squares of s' - s on [a, 1]
    free = np.linalg.lstsq(X[:, 2:], Y - X[:, :2], rcond=None)[0].T
    assert_allclose(model.dynamics_[0, :, 2:], free, rtol=1e-4, atol=1e-5)
    assert_allclose(model.B_[0], B_TRUE, atol=0.02)  # not shrunk: actions are uncorrelated


def test_dynamics_reg_prior_follows_the_regressor_columns(linear_data):
    seqs, X, Y = linear_data
    model = _one_phase(seqs, 1e4, regressor_columns=[1])
    assert model.A_.shape == (1, 2, 1)
    # state column 1 predicts itself, column 0 gets nothing from it
    assert_allclose(model.A_[0, :, 0], [0.0, 1.0], atol=1e-3)


def test_dynamics_reg_undoes_the_attenuation_of_a_noisily_sensed_integrator():
    """A position driven by a velocity command, p' = p + 0.01 v, sensed with 5 mm white noise:
    least squares on the sensed positions attenuates the self-coefficient to about
    1 - sigma^2 / var(p) (errors in the regressor), so the model's open-loop prediction under
    the true commands drifts towards the mean; the persistence ridge pulls it back."""
    rng = np.random.default_rng(3)
    sigma, seqs, truth = 5e-3, [], []
    for _ in range(6):
        v = np.repeat(rng.normal(0.0, 0.5, (10, 1)), 30, axis=0)
        p = rng.uniform(-0.1, 0.1) + np.r_[0.0, np.cumsum(0.01 * v[:-1, 0])][:, None]
        seqs.append((p + sigma * rng.standard_normal(p.shape), v))
        truth.append(p)
    sensed = np.vstack([s[:-1] for s, _ in seqs])

    def drift(model):
        a, b, c = model.A_[0, 0, 0], model.B_[0, 0, 0], model.c_[0, 0]
        errors = []
        for (_, v), p in zip(seqs, truth, strict=True):
            x = p[0, 0]
            for t in range(len(p) - 1):
                x = a * x + b * v[t, 0] + c
            errors.append(abs(x - p[-1, 0]))
        return float(np.mean(errors))

    plain, ridge = _one_phase(seqs, 0.0), _one_phase(seqs, 10.0)
    assert_allclose(1.0 - plain.A_[0, 0, 0], sigma ** 2 / sensed.var(), rtol=0.1)
    assert abs(1.0 - ridge.A_[0, 0, 0]) < 0.1 * (1.0 - plain.A_[0, 0, 0])
    assert drift(plain) > 0.01  # m, after 299 steps
    assert drift(ridge) < 0.2 * drift(plain)
    assert_allclose(ridge.B_[0, 0, 0], 0.01, rtol=0.01)


@pytest.mark.parametrize(("name", "value"), [("dynamics_reg", -0.1), ("min_phase_length", 0)])
def test_bad_options_raise(linear_data, name, value):
    with pytest.raises(ValueError, match=name):
        STARHMM(1, n_restarts=1, **{name: value}).fit(linear_data[0])


# ---------------------------------------------------------------------- persistence


def test_options_round_trip_through_save_and_load(flicker_data, tmp_path):
    seqs, labels = flicker_data
    model = _flicker_model(seqs, labels, 3, dynamics_reg=0.25)
    loaded = STARHMM.load(model.save(tmp_path / "model"))
    assert loaded.min_phase_length == 3
    assert loaded.dynamics_reg == 0.25
    assert loaded.min_transition_count == 3
    assert_array_equal(loaded.transition_mask_, model.transition_mask_)
    assert_array_equal(loaded.dynamics_, model.dynamics_)
    for s, a in seqs:
        assert_array_equal(loaded.predict(s, a), model.predict(s, a))
        assert_allclose(loaded.predict_proba(s, a), model.predict_proba(s, a), rtol=1e-12)


def test_a_file_without_the_options_loads_with_the_defaults(flicker_data, tmp_path):
    seqs, labels = flicker_data
    model = _flicker_model(seqs, labels, 3, dynamics_reg=0.25)
    path = model.save(tmp_path / "model.npz")
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["__metadata__"]))
    del meta["hyper"]["min_phase_length"], meta["hyper"]["dynamics_reg"]
    arrays["__metadata__"] = np.array(json.dumps(meta))
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    loaded = STARHMM.load(old)
    assert loaded.min_phase_length == 1
    assert loaded.dynamics_reg == 0.0
    assert_array_equal(loaded.dynamics_, model.dynamics_)
    s, a = seqs[0]
    assert_array_equal(loaded.predict(s, a), model.predict(s, a))
