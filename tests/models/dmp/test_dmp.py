"""Discrete DMP: imitation, generalisation, temporal scaling, batch rollouts, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from models.dmp import DMP, dmp_step, minimum_jerk

Y0 = np.array([0.1, -0.2, 0.3])
GOAL = np.array([0.5, 0.1, 0.25])
AMPLITUDE = np.abs(GOAL - Y0)


def _demo(n: int = 501, duration: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, duration, n)
    return t, minimum_jerk(t, Y0, GOAL, duration)


@pytest.mark.parametrize("attractor", ["goal", "minimum_jerk"])
@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_minimum_jerk_is_reproduced_within_one_percent(attractor: str, dt: float) -> None:
    t, Y = _demo()
    dmp = DMP(3, n_basis=25, attractor=attractor).fit(t, Y)
    tr, Yr, Ydr, _ = dmp.rollout(dt=dt)
    ref = minimum_jerk(tr, Y0, GOAL, 1.5)
    rms = np.sqrt(np.mean((Yr - ref) ** 2, axis=0)) / AMPLITUDE
    assert tr[-1] == pytest.approx(1.5)
    assert np.all(rms <= 0.01), rms
    assert np.all(rms <= 2e-3)  # in fact much better than the acceptance threshold
    assert_allclose(Yr[0], Y0)
    assert_allclose(Ydr[0], 0.0)


def test_new_goal_and_start_are_reached_at_rest() -> None:
    t, Y = _demo()
    dmp = DMP(3, n_basis=25).fit(t, Y)
    y0 = np.array([0.0, 0.0, 0.5])
    goal = np.array([0.7, -0.3, 0.1])
    amp = np.abs(goal - y0)
    _, Yr, Ydr, _ = dmp.rollout(duration=2.0 * 1.5, dt=0.005, y0=y0, goal=goal)
    assert_allclose(Yr[0], y0)
    assert np.all(np.abs(Yr[-1] - goal) <= 1e-3 * amp), (Yr[-1] - goal) / amp
    assert np.all(np.abs(Ydr[-1]) <= 1e-3 * amp / 1.5)


def test_tau_two_traverses_the_same_path_in_twice_the_time() -> None:
    t, Y = _demo()
    dmp = DMP(3, n_basis=25).fit(t, Y)
    t1, Y1, Yd1, Ydd1 = dmp.rollout(dt=0.004, tau=1.0)
    t2, Y2, Yd2, Ydd2 = dmp.rollout(dt=0.004, tau=2.0)
    assert t2[-1] == pytest.approx(2 * t1[-1])
    # same control period: equal up to the (second-order) discretisation error
    assert_allclose(Y2[::2], Y1, atol=1e-5 * AMPLITUDE.max())
    assert_allclose(Yd2[::2], 0.5 * Yd1, atol=1e-4)
    # a step scaled with tau: the discretisation is the same, so the paths are identical
    t3, Y3, Yd3, Ydd3 = dmp.rollout(dt=0.008, tau=2.0)
    assert_allclose(t3, 2 * t1)
    assert_allclose(Y3, Y1, atol=1e-12)
    assert_allclose(Yd3, 0.5 * Yd1, atol=1e-12)
    assert_allclose(Ydd3, 0.25 * Ydd1, atol=1e-10)


def test_goal_change_during_execution_with_the_step_function() -> None:
    t, Y = _demo()
    dmp = DMP(3, n_basis=25, attractor="minimum_jerk").fit(t, Y)
    y, z, x = Y0.copy(), np.zeros(3), 1.0
    goal = GOAL.copy()
    amp = dmp.amplitude(Y0, goal)
    path = []
    for k in range(600):  # 3 s at 5 ms
        if k == 100:  # switch the goal a third of the way through the movement
            goal = np.array([0.2, 0.3, 0.0])
            amp = dmp.amplitude(Y0, goal)
        y_prev = y
        y, z, x, yd, _ = dmp.step(y, z, x, goal, amp, 0.005, y0=Y0)
        path.append(y)
        assert np.max(np.abs(y - y_prev)) < 0.02  # no jump at the switch
    assert_allclose(path[-1], goal, atol=1e-4)
    assert_allclose(yd, 0.0, atol=1e-3)


def test_step_function_matches_rollout() -> None:
    t, Y = _demo()
    dmp = DMP(3, n_basis=20).fit(t, Y)
    _, Yr, Ydr, Yddr = dmp.rollout(dt=0.01)
    y, z, x = Y0.copy(), np.zeros(3), 1.0
    amp = dmp.amplitude(Y0, GOAL)
    for k in range(1, len(Yr)):
        y, z, x, yd, ydd = dmp_step(
            y, z, x, GOAL, amp, dmp.weights_, dmp.centers_, dmp.widths_, dmp.gains_,
            dmp.duration_, 0.01,
        )  # fmt: skip
        assert_allclose(y, Yr[k], atol=1e-12)
    assert_allclose(yd, Ydr[-1], atol=1e-10)
    assert_allclose(ydd, Yddr[-1], atol=1e-8)


def test_batch_rollout_matches_single_rollouts(rng: np.random.Generator) -> None:
    t, Y = _demo()
    dmp = DMP(3, n_basis=15).fit(t, Y)
    B = 6
    y0 = Y0 + rng.normal(scale=0.1, size=(B, 3))
    goals = GOAL + rng.normal(scale=0.1, size=(B, 3))
    W = dmp.get_weights() + rng.normal(scale=5.0, size=(B, 45))
    tb, Yb, Ydb, Yddb = dmp.rollout_batch(dt=0.01, y0=y0, goal=goals, weights=W)
    assert Yb.shape == (B, len(tb), 3)
    single = DMP(3, n_basis=15).fit(t, Y)
    for i in range(B):
        single.set_weights(W[i])
        _, Yi, Ydi, Yddi = single.rollout(dt=0.01, y0=y0[i], goal=goals[i])
        assert_allclose(Yb[i], Yi, atol=1e-12)
        assert_allclose(Ydb[i], Ydi, atol=1e-10)
        assert_allclose(Yddb[i], Yddi, atol=1e-8)
    # one shared weight vector, many goals
    _, Yg, _, _ = dmp.rollout_batch(dt=0.01, goal=goals)
    assert Yg.shape == (B, len(tb), 3)
    assert_allclose(Yg[:, -1], goals, atol=2e-3)
    # positions only: the same positions, for both the shared and the per-rollout weights
    for kwargs in ({"goal": goals}, {"y0": y0, "goal": goals, "weights": W}):
        _, Yfull, _, _ = dmp.rollout_batch(dt=0.01, **kwargs)
        _, Ypos, Yd_none, Ydd_none = dmp.rollout_batch(dt=0.01, derivatives=False, **kwargs)
        assert Yd_none is None and Ydd_none is None
        assert_allclose(Ypos, Yfull, atol=1e-14)
    moving = DMP(3, n_basis=15, attractor="minimum_jerk").fit(t, Y)
    _, Ym, _, _ = moving.rollout_batch(dt=0.01, goal=goals)
    _, Ym_pos, _, _ = moving.rollout_batch(dt=0.01, goal=goals, derivatives=False)
    assert_allclose(Ym_pos, Ym, atol=1e-14)


def test_weights_round_trip_and_change_the_rollout() -> None:
    t, Y = _demo()
    dmp = DMP(3, n_basis=10).fit(t, Y)
    w = dmp.get_weights()
    assert w.shape == (30,)
    _, Ya, _, _ = dmp.rollout(dt=0.01)
    dmp.set_weights(w + 50.0)
    _, Yb, _, _ = dmp.rollout(dt=0.01)
    assert np.max(np.abs(Ya - Yb)) > 1e-3
    dmp.set_weights(w)
    assert_allclose(dmp.get_weights(), w)
    with pytest.raises(ValueError, match=r"w must have shape \(30\)"):
        dmp.set_weights(np.zeros(29))


def test_several_demonstrations_are_averaged() -> None:
    t = np.linspace(0, 1, 301)
    Ya = minimum_jerk(t, [0.0], [1.0], 1.0)
    Yb = minimum_jerk(t, [0.0], [2.0], 1.0)
    dmp = DMP(1, n_basis=20).fit([t, t], [Ya, Yb])
    assert_allclose(dmp.goal_, [1.5])
    # both are minimum-jerk shapes, so each is reproduced from its own start and goal
    for Yd in (Ya, Yb):
        _, Yr, _, _ = dmp.rollout(dt=1 / 300, goal=Yd[-1])
        assert np.sqrt(np.mean((Yr - Yd) ** 2)) / Yd[-1, 0] < 0.005


def test_zero_amplitude_dimension_uses_a_fixed_amplitude() -> None:
    t = np.linspace(0, 1, 301)
    bump = 0.1 * np.sin(np.pi * t) ** 2  # out and back: g - y0 = 0
    Y = np.column_stack([minimum_jerk(t, [0.0], [0.4], 1.0)[:, 0], bump])
    dmp = DMP(2, n_basis=25).fit(t, Y)
    assert dmp.fixed_amplitude_.tolist() == [False, True]
    _, Yr, _, _ = dmp.rollout(dt=1 / 300, y0=[0.0, 0.5], goal=[0.8, 0.5])
    assert_allclose(Yr[:, 1] - 0.5, bump, atol=2e-3)  # the bump survives a shifted start


def test_save_and_load(tmp_path) -> None:
    t, Y = _demo()
    dmp = DMP(3, n_basis=12, amplitude_rule="kroemer", attractor="minimum_jerk").fit(t, Y)
    path = dmp.save(tmp_path / "reach")
    loaded = DMP.load(path)
    _, Ya, _, _ = dmp.rollout(dt=0.01, goal=[0.0, 0.0, 0.0])
    _, Yb, _, _ = loaded.rollout(dt=0.01, goal=[0.0, 0.0, 0.0])
    assert_allclose(Ya, Yb)
    assert loaded.amplitude_rule == "kroemer" and loaded.attractor == "minimum_jerk"


def test_bad_input_raises_clear_errors() -> None:
    t, Y = _demo()
    bad = Y.copy()
    bad[10, 1] = np.nan
    with pytest.raises(ValueError, match="Y contains NaN"):
        DMP(3).fit(t, bad)
    t_bad = t.copy()
    t_bad[20] = t_bad[19]
    with pytest.raises(ValueError, match="t must be strictly increasing"):
        DMP(3).fit(t_bad, Y)
    with pytest.raises(ValueError, match="at least n_basis = 30 samples"):
        DMP(3, n_basis=30).fit(t[:20], Y[:20])
    with pytest.raises(ValueError, match=r"Y must have shape \(501, 3\)"):
        DMP(3).fit(t, Y[:, :2])
    dmp = DMP(3, n_basis=10).fit(t, Y)
    with pytest.raises(ValueError, match=r"goal must have shape \(3,\) or \(B, 3\)"):
        dmp.rollout(goal=[0.0, 1.0])
    with pytest.raises(ValueError, match=r"y0 must have shape \(3,\)"):
        dmp.rollout(y0=[0.0, 1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="tau must be > 0"):
        dmp.rollout(tau=0.0)
    with pytest.raises(ValueError, match="different batch sizes"):
        dmp.rollout_batch(goal=np.zeros((2, 3)), y0=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="amplitude_rule must be one of"):
        DMP(3, amplitude_rule="mirror").fit(t, Y)
    with pytest.raises(ValueError, match="not fitted"):
        DMP(3).rollout()
