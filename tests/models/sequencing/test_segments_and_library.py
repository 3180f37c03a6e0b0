"""Phase runs, transition segments, the learned library and the phase names."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.sequencing import (
    LibraryEntry,
    Segment,
    learn_transition_primitives,
    moving_hands,
    phase_runs,
    primitive_actions,
    task_primitive,
    transition_segments,
)


def test_phase_runs_merge_flicker_into_the_run_before():
    z = np.array([0] * 10 + [1] * 2 + [0] * 5 + [1] * 8 + [3] * 6)
    assert phase_runs(z, min_length=3) == [(0, 0, 17), (1, 17, 25), (3, 25, 31)]
    assert phase_runs(z, min_length=1)[1] == (1, 10, 12)
    with pytest.raises(ValueError, match="min_length"):
        phase_runs(z, min_length=0)


def test_moving_hands_by_path_length():
    t = np.linspace(0, 1, 11)[:, None]
    hands = {"left_hand": t * [0.0, 0.05, 0.0], "right_hand": t * [0.0, 0.0, 0.01]}
    assert moving_hands(hands, min_path=0.02) == ("left_hand",)
    assert moving_hands(hands, min_path=0.005) == ("left_hand", "right_hand")


def test_transition_segments_end_a_margin_into_the_target_phase():
    z = np.array([0] * 20 + [1] * 30 + [3] * 10)
    T = len(z)
    left = np.zeros((T, 3))
    left[:20, 1] = np.linspace(0.3, 0.1, 20)  # moves until phase 1 starts
    left[20:, 1] = 0.1
    right = np.zeros((T, 3))
    right[20:55, 1] = np.linspace(-0.3, -0.1, 35)
    right[55:, 1] = -0.1
    segs = transition_segments([z], [{"left_hand": left, "right_hand": right}], margin=8,
                               min_length=5)
    assert segs == [Segment(0, 0, 1, 0, 28, ("left_hand", "right_hand")),
                    Segment(0, 1, 3, 20, 58, ("right_hand",))]
    # clipped at the end of the target run
    segs = transition_segments([z], [{"left_hand": left, "right_hand": right}], margin=100,
                               min_length=5)
    assert segs[1].stop == T


def _demo(push: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A left-hand approach-and-push demonstration with a box moving in y (kinematic)."""
    t = np.arange(0.0, 2.0, 0.01)
    s = np.clip(t / 1.5, 0.0, 1.0)
    blend = s**3 * (10 - 15 * s + 6 * s**2)
    box_y = 0.05 + rng.normal(0, 0.01)
    start = np.array([0.6, 0.32, 1.0])
    goal = np.array([0.6, box_y + 0.15 - push, 0.9])
    left = start + blend[:, None] * (goal - start)
    box = np.tile([0.6, box_y, 0.825, 1.0, 0.0, 0.0, 0.0], (len(t), 1))
    pose = np.hstack([left, np.tile([0.0, 1.0, 0.0, 0.0], (len(t), 1))])
    right = np.tile([0.6, -0.32, 1.0, 0.0, 1.0, 0.0, 0.0], (len(t), 1))
    return {"t": t, "left_pose": pose, "right_pose": right, "box_pose": box}


def test_learn_transition_primitives_one_per_transition_and_hand_set():
    rng = np.random.default_rng(0)
    demos = [_demo(0.0, rng) for _ in range(4)]
    segs = [Segment(k, 0, 1, 0, len(d["t"]), ("left_hand",)) for k, d in enumerate(demos)]
    segs.append(Segment(0, 1, 3, 0, 50, ("right_hand",)))  # seen once: dropped
    prims, entries = learn_transition_primitives(demos, segs, ["none", "left", "right", "both"],
                                                 min_segments=3)
    assert entries == [LibraryEntry("none_to_left", 0, 1, 4)]
    (p,) = prims
    assert p.frame == "object_start" and p.hands == ("left_hand",)
    # in the latched box frame the goal is the demonstrated palm position relative to the box
    assert_allclose(p.dmp.goal_, [0.0, 0.15, 0.075], atol=1e-6)


def test_task_primitive_moves_both_hands_by_the_displacement():
    prim = task_primitive("task_left", [0.0, 0.1, 0.0], duration=1.2)
    assert prim.frame == "hand_start" and prim.hands == ("left_hand", "right_hand")
    state = np.zeros(16)
    acts = primitive_actions(prim, state, 0.01, settle_steps=20)
    assert acts.shape[1] == 6 and np.all(acts[-20:] == 0.0)
    moved = acts.sum(axis=0) * 0.01
    assert_allclose(moved, [0.0, 0.1, 0.0, 0.0, 0.1, 0.0], atol=2e-3)


def test_primitive_actions_refuse_a_world_frame_primitive():
    prim = task_primitive("x", [0.1, 0.0, 0.0])
    prim.frame = "world"
    with pytest.raises(ValueError, match="world"):
        primitive_actions(prim, np.zeros(16), 0.01)
    assert_array_equal(prim.hands, ("left_hand", "right_hand"))
