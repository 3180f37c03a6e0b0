"""Primitive library: the four frames, learning from several demonstrations, rollout, files."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.dmp import (
    FRAMES,
    Demonstration,
    Primitive,
    load_primitives,
    minimum_jerk,
    quat_conjugate,
    quat_exp,
    quat_multiply,
    quat_to_matrix,
    save_primitives,
)

Q_HAND = np.array([0.0, 1.0, 0.0, 0.0])
GOAL_O = np.array([-0.12, 0.0, 0.02])  # reach goal in the object frame


def _box(yaw: float, xyz) -> np.ndarray:
    return np.concatenate([xyz, quat_exp(np.array([0.0, 0.0, 0.5 * yaw]))])


def _to_world(p_O: np.ndarray, X: np.ndarray) -> np.ndarray:
    return p_O @ quat_to_matrix(X[3:]).T + X[:3]


def _reach(box: np.ndarray, T: float, n: int, start_O) -> Demonstration:
    t = np.linspace(0.0, T, n)
    p_O = minimum_jerk(t, start_O, GOAL_O, T)
    return Demonstration(t, {"right_hand": np.column_stack([_to_world(p_O, box),
                                                             np.tile(Q_HAND, (n, 1))])}, box)


def _demos() -> list[Demonstration]:
    """Three reaches to the same goal on the box, of different lengths, boxes and starts."""
    return [
        _reach(_box(0.0, [0.6, -0.1, 0.1]), 1.0, 201, [-0.4, -0.3, 0.3]),
        _reach(_box(0.5, [0.5, 0.1, 0.1]), 1.3, 313, [-0.45, -0.2, 0.25]),
        _reach(_box(-0.3, [0.55, 0.0, 0.12]), 0.8, 171, [-0.35, -0.35, 0.3]),
    ]


@pytest.mark.parametrize("frame", ["object", "object_start"])
def test_object_frames_learn_one_goal_from_demonstrations_of_different_lengths(frame) -> None:
    prim = Primitive.learn("reach", _demos(), frame=frame, n_basis=20)
    assert_allclose(prim.dmp.goal_, GOAL_O, atol=1e-12)
    assert_allclose(prim.dmp.duration_, np.mean([1.0, 1.3, 0.8]))
    assert prim.frame == frame


def test_object_pose_trajectory_object_versus_object_start() -> None:
    """A pushed box: "object" follows it per sample, "object_start" uses its first pose."""
    t = np.linspace(0.0, 1.0, 201)
    box0 = _box(0.0, [0.6, 0.0, 0.1])
    push = minimum_jerk(t, [0.0], [0.15], 1.0)[:, 0]
    boxes = np.tile(box0, (len(t), 1))
    boxes[:, 0] += push
    contact_O = np.array([-0.1, 0.0, 0.0])
    hand = np.column_stack([_to_world(np.tile(contact_O, (len(t), 1)), box0), np.tile(Q_HAND,
                                                                                     (len(t), 1))])
    hand[:, 0] += push  # the hand pushes the box 15 cm along +x
    demo = Demonstration(t, {"right_hand": hand}, boxes)
    start = Primitive.learn("push", demo, frame="object_start", n_basis=20)
    assert_allclose(start.dmp.goal_, contact_O + [0.15, 0.0, 0.0], atol=1e-12)
    follow = Primitive.learn("push", demo, frame="object", n_basis=20)
    assert_allclose(follow.dmp.goal_, contact_O, atol=1e-12)
    with pytest.raises(ValueError, match=r"object_pose must have shape \(7,\) or \(201, 7\)"):
        Primitive.learn("push", Demonstration(t, {"right_hand": hand}, boxes[:5]))


def test_hand_start_learns_the_mean_displacement_and_relative_orientation() -> None:
    demos = []
    for T, n, p0, turn in ((1.0, 201, [0.3, 0.2, 0.4], 0.4), (1.5, 301, [0.5, -0.1, 0.2], 0.4)):
        t = np.linspace(0.0, T, n)
        p = minimum_jerk(t, p0, np.add(p0, [0.05, 0.0, 0.1]), T)
        angle = minimum_jerk(t, [0.0], [turn], T)[:, 0]
        q = quat_multiply(Q_HAND, quat_exp(np.outer(0.5 * angle, [0.0, 0.0, 1.0])))  # body z
        demos.append(Demonstration(t, {"left_hand": np.column_stack([p, q])}))
    prim = Primitive.learn("up", demos, frame="hand_start", n_basis=20)
    assert_allclose(prim.dmp.y0_, 0.0, atol=1e-15)
    assert_allclose(prim.dmp.goal_, [0.05, 0.0, 0.1], atol=1e-12)
    turned = Primitive.learn("turn", demos[1], frame="hand_start", orientation="dmp")
    odmp = turned.orientation["left_hand"]
    assert_allclose(odmp.q0_, [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    assert_allclose(odmp.goal_, quat_exp(np.array([0.0, 0.0, 0.2])), atol=1e-12)
    assert_allclose(quat_multiply(quat_conjugate(demos[1].hand_poses["left_hand"][0, 3:]),
                                  demos[1].hand_poses["left_hand"][-1, 3:]), odmp.goal_,
                    atol=1e-12)  # fmt: skip


def test_rollout_steps_start_and_end() -> None:
    prim = Primitive.learn("reach", _demos(), frame="object_start", n_basis=20, tau=1.2)
    start = np.array([-0.3, -0.25, 0.2])
    for dt in (0.01, 0.007, 0.003):
        t, Y, Yd = prim.rollout(start, dt)
        n_steps = int(np.ceil((prim.duration - 1e-9) / dt - 1e-9))
        assert len(t) == n_steps + 1 and Y.shape == Yd.shape == (n_steps + 1, 3)
        assert_allclose(t, dt * np.arange(n_steps + 1))
        assert_array_equal(Y[0], start)
        assert_array_equal(Yd[0], 0.0)
        assert_array_equal(Yd[-1], 0.0)  # the source holds the end with zero velocity
        assert np.linalg.norm(Y[-1] - GOAL_O) < 2e-3
        # the velocities are the rate of the positions (second-order integration)
        assert_allclose(np.diff(Y[:-1], axis=0) / dt, 0.5 * (Yd[1:-1] + Yd[:-2]), atol=5e-3)
    # the start velocity enters the first steps, as for a re-trigger mid-run
    v = np.array([0.3, 0.0, -0.2])
    _, Y, Yd = prim.rollout(start, 0.01, velocity=v)
    assert_array_equal(Yd[0], v)
    assert_allclose((Y[1] - Y[0]) / 0.01, v, atol=0.05)
    # from the demonstrated start at the demonstrated speed it is the minimum-jerk reach
    demo = Primitive.learn("reach", _demos()[0], frame="object", n_basis=30)
    t, Y, _ = demo.rollout(np.array([-0.4, -0.3, 0.3]), 0.01)
    assert_allclose(Y, minimum_jerk(t, [-0.4, -0.3, 0.3], GOAL_O, 1.0), atol=2e-4)


def test_rollout_and_frame_pose_check_their_arguments() -> None:
    prim = Primitive.learn("reach", _demos()[0], frame="hand_start", n_basis=20)
    with pytest.raises(ValueError, match=r"start must have shape \(3\)"):
        prim.rollout(np.zeros(6), 0.01)
    with pytest.raises(ValueError, match=r"velocity must have shape \(3\)"):
        prim.rollout(np.zeros(3), 0.01, velocity=np.zeros(2))
    with pytest.raises(ValueError, match="dt"):
        prim.rollout(np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="hand_positions"):
        prim.frame_pose()
    R, origin = prim.frame_pose([[0.1, 0.2, 0.3]])
    assert_array_equal(R, np.eye(3))
    assert_array_equal(origin, [[0.1, 0.2, 0.3]])
    obj = Primitive.learn("reach", _demos()[0], frame="object_start", n_basis=20)
    with pytest.raises(ValueError, match="object_pose"):
        obj.frame_pose()
    box = _box(0.5, [0.5, 0.1, 0.1])
    R, origin = obj.frame_pose(object_pose=box)
    assert_allclose(R, quat_to_matrix(box[3:]))
    assert_allclose(origin, box[None, :3])
    R, origin = Primitive.learn("r", _demos()[0], frame="world", n_basis=20).frame_pose()
    assert_array_equal(R, np.eye(3))
    assert_array_equal(origin, np.zeros((1, 3)))


def test_save_and_load_keep_every_frame(tmp_path) -> None:
    demo = _demos()[1]
    t = demo.t
    turn = quat_exp(np.outer(minimum_jerk(t, [0.0], [0.3], t[-1])[:, 0], [0.0, 0.5, 0.0]))
    demo.hand_poses["right_hand"][:, 3:] = quat_multiply(turn, Q_HAND)
    prims = [Primitive.learn(f"reach_{f}", demo, frame=f, orientation="dmp", n_basis=20,
                             tau=1.1) for f in FRAMES]  # fmt: skip
    loaded = load_primitives(save_primitives(tmp_path / "library", prims))
    assert [p.frame for p in loaded] == list(FRAMES)
    for a, b in zip(prims, loaded, strict=True):
        start = np.array([-0.3, -0.2, 0.2])
        for got, want in zip(b.rollout(start, 0.01), a.rollout(start, 0.01), strict=True):
            assert_array_equal(got, want)
        assert_array_equal(b.orientation["right_hand"].goal_, a.orientation["right_hand"].goal_)
        assert b.tau == a.tau and b.hands == a.hands
