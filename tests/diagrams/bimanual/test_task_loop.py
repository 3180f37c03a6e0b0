"""The learned task system end to end: demonstrations -> bundle -> closed-loop trials.

The regression test learns a small bundle from 16 simulated demonstrations and runs seeded
trials of both tasks in the closed-loop Diagram, once on the phase state and once on the sensed
state (sensor models with noise, bias and bandwidth; phases named from the sensed levels; no
contact threshold in the loop); the full evaluation (20 + 20 trials on the 30-demonstration
bundle) is a slow test run by ``make bench``.
"""

from __future__ import annotations

import numpy as np
import pytest

from diagrams.bimanual import (
    TrialConfig,
    cached_bundle,
    cached_demonstrations,
    default_bundle_path,
    evaluate,
    run_trial,
)
from models.phase import FIRST_SAMPLE
from models.sequencing import TaskBundle
from tests._regression_data import regression_demonstrations


def _learned(state: str) -> TaskBundle:
    # learned once per machine and learning-code version (the notebook reads the phase one)
    learned, _ = cached_bundle(regression_demonstrations(), progress=False, state=state)
    assert learned.state == state
    return learned


@pytest.fixture(scope="module", params=["phase", "sensed"])
def bundle(request) -> TaskBundle:
    return _learned(request.param)


def test_bundle_has_the_demonstrated_transitions_and_the_task_primitives(bundle):
    names = bundle.primitive_names()
    assert "task_left" in names and "task_up" in names
    transitions = {(bundle.phase_names[e.source], bundle.phase_names[e.target])
                   for e in bundle.entries if not e.is_task}
    assert {("none", "left"), ("none", "right"), ("both", "lifted")} <= transitions
    assert sorted(bundle.phase_names) == sorted(["none", "left", "right", "both", "lifted"])


@pytest.mark.parametrize("box_y", [0.09, -0.07])
def test_lift_starts_with_the_hand_on_the_box_side_and_lifts_towards_the_centre(bundle, box_y):
    result = run_trial(bundle, TrialConfig("lift", box_y=box_y))
    m = result.meta
    assert m["success"], result.summary()
    assert m["first_hand"] == ("left" if box_y > 0 else "right"), result.summary()
    assert abs(m["box_final"][1]) < abs(m["box_start"][1]), result.summary()
    assert result.primitives[-1] == "task_up"
    assert m["phase_agreement"] >= 0.95, result.summary()


def test_push_left_moves_the_box_left_without_lifting_it(bundle):
    result = run_trial(bundle, TrialConfig("push-left", box_y=-0.06))
    m = result.meta
    assert m["success"], result.summary()
    assert m["box_final"][1] - m["box_start"][1] >= 0.08
    assert m["max_height"] <= 0.02
    assert result.primitives[-1] == "task_left"


def test_sensed_bundle_loop_reads_the_sensed_state():
    bundle = _learned("sensed")
    result = run_trial(bundle, TrialConfig("push-left", box_y=-0.06, max_time=3.0))
    state = result.arrays["phase.state"]
    assert state.shape[1] == 22
    # tracker noise on the box's world y (column 18) while it rests: about its 1 mm figure
    rest = state[FIRST_SAMPLE + 20:100, 18] - result.arrays["box_pose"][FIRST_SAMPLE + 19:99, 1]
    assert 0.2e-3 < np.std(rest) < 2e-3
    other = run_trial(bundle, TrialConfig("push-left", box_y=-0.06, max_time=3.0,
                                          sensor_seed=5))
    assert not np.allclose(other.arrays["phase.state"][50:], state[50:])


@pytest.mark.slow
@pytest.mark.parametrize("state", ["phase", "sensed"])
@pytest.mark.parametrize("task", ["lift", "push-left"])
def test_full_evaluation_twenty_trials(task, state):
    # the bundle `make demo` learns (learned here if missing or stale)
    learned, _ = cached_bundle(cached_demonstrations(30, seed=0),
                               path=default_bundle_path(state), progress=False, state=state)
    results = evaluate(learned, task, trials=20, seed=0, progress=False)
    ok = [r.meta["success"] for r in results]
    assert sum(ok) == 20, [r.summary() for r in results if not r.meta["success"]]
    if task == "lift":
        side = np.array([r.meta["box_start"][1] > 0 for r in results])
        first = np.array([r.meta["first_hand"] == "left" for r in results])
        assert np.sum(side == first) >= 19
        assert all(abs(r.meta["box_final"][1]) < abs(r.meta["box_start"][1]) for r in results)
    agreement = np.mean([r.meta["phase_agreement"] for r in results])
    assert agreement >= 0.95


def test_every_state_space_has_a_diagram_source_and_a_bundle_file():
    from diagrams.bimanual._task_jobs import _state_tail
    from diagrams.bimanual._task_loop import STATE_SOURCES
    from models.sequencing import STATE_SPACES

    assert sorted(STATE_SOURCES) == sorted(STATE_SPACES)
    assert default_bundle_path("phase").name == "bimanual_box.npz"
    assert default_bundle_path("sensed").name == "bimanual_box_sensed.npz"
    assert _state_tail("sensed", " ") == " sensed" and _state_tail("phase") == ""
    with pytest.raises(ValueError, match="state must be one of"):
        default_bundle_path("joints")
