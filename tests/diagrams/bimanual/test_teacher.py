"""The scripted teacher's plans (pure numpy, no simulation)."""

import dataclasses as dc

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.math import RigidTransform, RollPitchYaw

from diagrams.bimanual import SEGMENT_NAMES, TeacherConfig, plan_grasp_and_lift

SIZE = np.array([0.2, 0.29, 0.14])
START_LEFT = np.array([0.6, 0.32, 1.0, 0.0, 0.0, 1.0, 0.0])
START_RIGHT = np.array([0.6, -0.32, 1.0, 0.0, 1.0, 0.0, 0.0])


def _plan(seed: int, config: TeacherConfig | None = None, y: float = 0.08, dt: float = 0.01):
    X_WB = RigidTransform(RollPitchYaw(0.0, 0.0, np.radians(3.0)), [0.6, y, 0.82])
    plan = plan_grasp_and_lift(X_WB, SIZE, START_LEFT, START_RIGHT, np.random.default_rng(seed),
                               config, dt=dt)
    return X_WB, plan


def _at(plan, side: str, k: int) -> np.ndarray:
    """The palm position (3,) at the first sample from the start of segment ``k`` on."""
    i = int(np.searchsorted(plan.t, plan.segment_times[k] - 1e-9))
    return getattr(plan, side)[i, :3]


def test_hand_order_is_random_and_independent_of_the_box_side():
    cfg = TeacherConfig()
    firsts = {y: [_plan(s, cfg, y=y)[1].first_hand for s in range(200)] for y in (0.08, -0.08)}
    for y, hands in firsts.items():
        assert 0.4 < hands.count("left") / len(hands) < 0.6, y
    always = dc.replace(cfg, first_left_probability=1.0)
    assert {_plan(s, always)[1].first_hand for s in range(20)} == {"left"}


def test_first_hand_pushes_and_the_second_meets_the_pushed_box():
    assert len(_plan(0, TeacherConfig())[1].segment_times) == SEGMENT_NAMES.index("hold") + 2
    cfg = TeacherConfig(noise=0.0, release_durations=(1.4, 0.8, 0.8, 0.4))
    for seed in range(6):
        X_WB, plan = _plan(seed, cfg, dt=1e-4)  # samples within 0.1 ms of the way-points
        assert len(plan.segment_times) == len(SEGMENT_NAMES) + 1
        lo, hi = cfg.push_distance
        assert lo <= plan.push_distance <= hi
        first = plan.first_hand
        second = "right" if first == "left" else "left"
        sign = 1.0 if first == "left" else -1.0
        R = X_WB.rotation().matrix()
        assert_allclose(plan.push_direction, R @ [0.0, -sign, 0.0], atol=1e-12)
        # the first hand: touches (press depth inside its face), then moves on by the push
        # distance less the settling of the arm's push (press depth - push end depth)
        moved = (_at(plan, first, 3) - _at(plan, first, 2)) @ plan.push_direction
        assert_allclose(moved, plan.push_distance - cfg.press_depth + cfg.push_end_depth,
                        atol=1e-8)
        touch_B = X_WB.inverse() @ _at(plan, first, 2)
        assert_allclose(abs(touch_B[1]), 0.5 * SIZE[1] + 0.014 - cfg.press_depth, atol=1e-8)
        # the second hand waits during the push, then presses on the face of the pushed box
        assert_allclose(_at(plan, second, 2), _at(plan, second, 3), atol=1e-8)
        face_B = X_WB.inverse() @ _at(plan, second, 4)
        expected = -sign * (0.5 * SIZE[1] + 0.014 - cfg.press_depth) - sign * plan.push_distance
        assert_allclose(face_B[1], expected, atol=1e-8)
        # both lift by the lift height and hold, put the box down and let go: the second hand
        # first, each back to its clearance from the face
        down = SEGMENT_NAMES.index("put down")
        for side in ("left", "right"):
            assert_allclose(_at(plan, side, down)[2] - _at(plan, side, 5)[2], cfg.lift_height,
                            atol=1e-8)
            assert_allclose(_at(plan, side, down + 1), _at(plan, side, 5), atol=1e-8)
            end_B = X_WB.inverse() @ getattr(plan, side)[-1, :3]
            s_side = 1.0 if side == "left" else -1.0
            shift = -sign * plan.push_distance
            assert_allclose(end_B[1] - shift,
                            s_side * (0.5 * SIZE[1] + 0.014 + cfg.clearance), atol=1e-8)
        second_lets_go = _at(plan, second, down + 2) - _at(plan, second, down + 1)
        assert np.linalg.norm(second_lets_go) > 0.05
        assert_allclose(_at(plan, first, down + 2), _at(plan, first, down + 1), atol=1e-8)


def test_bad_config_raises():
    with pytest.raises(ValueError, match="durations"):
        _plan(0, TeacherConfig(durations=(1.0, 1.0, 1.0, 1.0, 1.0)))
    with pytest.raises(ValueError, match="push_distance"):
        _plan(0, TeacherConfig(push_distance=(0.05, 0.02)))
