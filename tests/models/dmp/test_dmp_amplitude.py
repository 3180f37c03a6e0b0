"""Kroemer's amplitude modification: the two scenarios of thesis figure 2.5 (eta = 0.25).

The demonstration goes from 0 to 0.05 and overshoots (peak 0.065), approaching its goal from
above, inside a workspace bound of 0.075 (0.025 above the goal). Reading of the figure used here
(an absolute bound of 0.075 cannot contain a goal at 0.1): the bound keeps its 0.025 margin above
the goal when the goal moves to 0.1; the goal -0.05 must be reached from above, never going
below it.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from models.dmp import DMP, minimum_jerk

MARGIN = 0.075 - 0.05


def _overshooting_demo() -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.0, 1001)
    Y = 0.05 * minimum_jerk(t, [0.0], [1.0], 1.0)[:, 0] + 3.5 * t**4 * (1 - t) ** 3
    return t, Y[:, None]


def _fit(rule: str) -> DMP:
    t, Y = _overshooting_demo()
    return DMP(1, n_basis=30, amplitude_rule=rule, eta=0.25, attractor="minimum_jerk").fit(t, Y)


def test_demo_respects_its_bound_and_approaches_from_above() -> None:
    _, Y = _overshooting_demo()
    assert Y.max() == pytest.approx(0.0651, abs=1e-3)
    assert Y.max() < 0.075


@pytest.mark.parametrize("rule", ["standard", "kroemer"])
def test_both_rules_reproduce_the_demonstration(rule: str) -> None:
    _, Y = _overshooting_demo()
    _, Yr, _, _ = _fit(rule).rollout(dt=0.001)
    assert np.sqrt(np.mean((Yr - Y) ** 2)) < 1e-3 * 0.05


def test_larger_goal_stays_inside_the_workspace_bound() -> None:
    goal = 0.1
    bound = goal + MARGIN
    _, Ys, _, _ = _fit("standard").rollout(duration=2.0, dt=0.002, goal=[goal])
    _, Yk, _, _ = _fit("kroemer").rollout(duration=2.0, dt=0.002, goal=[goal])
    _, Y = _overshooting_demo()
    overshoot = Y.max() - 0.05
    assert Ys.max() > bound + 0.004  # standard scaling doubles the whole demonstration
    assert_allclose(Ys.max(), 2 * Y.max(), rtol=0.01)
    assert Yk.max() < bound - 0.004  # new amplitude: at most 1.25x the demonstrated overshoot
    assert Yk.max() - goal <= 1.25 * overshoot + 1e-4
    assert_allclose([Ys[-1, 0], Yk[-1, 0]], goal, atol=1e-4)


def test_goal_on_the_other_side_is_reached_from_above() -> None:
    goal = -0.05
    t, Ys, _, _ = _fit("standard").rollout(duration=2.0, dt=0.002, goal=[goal])
    _, Yk, Ydk, _ = _fit("kroemer").rollout(duration=2.0, dt=0.002, goal=[goal])
    # standard: mirrored, it plunges below the goal (to -0.065) and approaches from below
    assert Ys.min() < goal - 0.01
    # new amplitude: never below the goal, and still above it while approaching
    assert Yk.min() >= goal - 1e-5
    approach = (t > 0.6) & (t < 0.95)
    assert np.all(Yk[approach, 0] > goal + 1e-4)
    assert np.all(Ydk[approach, 0] < 0.0)  # descending onto the goal
    assert_allclose(Yk[-1, 0], goal, atol=1e-4)


def test_kroemer_amplitude_formula() -> None:
    dmp = _fit("kroemer")
    assert_allclose(dmp.amplitude(np.zeros(1), np.array([0.05])), [0.05])
    assert_allclose(dmp.amplitude(np.zeros(1), np.array([0.1])), [0.75 * 0.05 + 0.25 * 0.1])
    assert_allclose(dmp.amplitude(np.zeros(1), np.array([-0.05])), [0.05])  # sign kept
    assert_allclose(dmp.amplitude(np.zeros(1), np.array([0.0])), [0.75 * 0.05])  # no collapse
    std = _fit("standard")
    assert_allclose(std.amplitude(np.zeros(1), np.array([-0.05])), [-0.05])
