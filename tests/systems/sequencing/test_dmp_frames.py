"""DmpTrajectorySource: the four frames, the latched frames and Primitive.rollout's prediction."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from models.dmp import (
    Demonstration,
    Primitive,
    minimum_jerk,
    quat_conjugate,
    quat_exp,
    quat_multiply,
)
from systems.sequencing import DmpTrajectorySource
from tests.systems.sequencing.test_dmp_source import (
    BOX_A,
    BOX_B,
    HANDS,
    START,
    Rig,
    _reach_demo,
    _source,
    _to_world,
)

FRAME_NAMES = ("object", "world", "object_start", "hand_start")


class FullRig(Rig):
    """The test rig, logging every output of the source."""

    def run_until(self, t_end: float) -> None:
        dt = self.source.control_period
        t = self.ctx.get_time()
        k = int(np.floor(t / dt - 0.5 + 1e-9)) + 1 if t > 0 else 0
        while (k + 0.5) * dt <= t_end + 1e-12:
            self.sim.AdvanceTo((k + 0.5) * dt)
            for i in range(self.source.num_output_ports()):
                name = self.source.get_output_port(i).get_name()
                self.log.setdefault(name, []).append(self.out(name))
            self.log.setdefault("t", []).append(k * dt)
            k += 1


def _both_demo() -> Demonstration:
    return Demonstration(_reach_demo().t, {**_reach_demo("left_hand").hand_poses,
                                           **_reach_demo().hand_poses}, BOX_A)  # fmt: skip


def _start_positions(prim: Primitive) -> np.ndarray:
    return np.array([START[h][:3] for h in prim.hands])


@pytest.mark.parametrize("frame", FRAME_NAMES)
@pytest.mark.parametrize("period", [0.01, 0.007])
def test_source_commands_the_rollout_mapped_to_the_world(frame, period) -> None:
    """pose_desired and velocity_desired equal Primitive.rollout in the world, to 1e-12."""
    prim = Primitive.learn("both", _both_demo(), frame=frame, n_basis=20, tau=1.3)
    source = _source([prim], period)
    rig = FullRig(source, BOX_B)
    rig.run_until(0.05)
    t_trigger = rig.ctx.get_time()
    rig.set(0, 1)
    rig.run_until(0.05 + prim.duration + 0.1)
    k0 = int(np.argmax(rig.logged("t") >= t_trigger))  # the update that saw the trigger
    R, origin = prim.frame_pose(_start_positions(prim), BOX_B)
    start = ((_start_positions(prim) - origin) @ R).ravel()
    t, Y, Yd = prim.rollout(start, period)
    assert_allclose(t, period * np.arange(len(t)))
    H = len(prim.hands)
    P_W = (Y.reshape(len(t), H, 3) @ R.T + origin).reshape(len(t), 3 * H)
    V_W = (Yd.reshape(len(t), H, 3) @ R.T).reshape(len(t), 3 * H)
    rows = slice(k0, k0 + len(t))
    got_p = np.column_stack([rig.logged(f"{h}.pose_desired")[rows, :3] for h in prim.hands])
    got_v = np.column_stack([rig.logged(f"{h}.velocity_desired")[rows, 3:] for h in prim.hands])
    assert_allclose(got_p, P_W, rtol=0, atol=1e-12)
    assert_allclose(got_v, V_W, rtol=0, atol=1e-12)
    done = rig.logged("primitive.done")[:, 0]
    assert np.all(done[k0 : k0 + len(t) - 1] == 0.0) and np.all(done[k0 + len(t) - 1 :] == 1.0)
    # the rollout ends where the source ends: at the goal, held with zero velocity
    assert_allclose(rig.logged("right_hand.pose_desired")[-1, :3], P_W[-1, 3:], atol=1e-12)
    assert_allclose(Yd[-1], 0.0)
    goal_W = prim.dmp.goal_.reshape(H, 3) @ R.T + origin
    assert np.max(np.abs(P_W[-1] - goal_W.ravel())) < 2e-3


def test_rollout_velocity_matches_a_retrigger_mid_run() -> None:
    """A re-trigger starts from the current desired velocity: rollout(..., velocity=v)."""
    prim = Primitive.learn("reach", _reach_demo(), frame="world", n_basis=20)
    rig = Rig(_source([prim]), BOX_B)
    rig.set(0, 1)
    rig.run_until(0.4)
    p, v = rig.out("right_hand.pose_desired")[:3], rig.out("right_hand.velocity_desired")[3:]
    assert np.linalg.norm(v) > 0.3
    rig.set(0, 2)
    rig.run_until(1.6)
    k0 = int(np.argmax(rig.logged("t") >= 0.4 - 1e-9))
    _, Y, Yd = prim.rollout(p, 0.01, velocity=v)
    assert_allclose(rig.logged("right_hand.pose_desired")[k0 : k0 + len(Y), :3], Y, atol=1e-12)
    assert_allclose(rig.logged("right_hand.velocity_desired")[k0 : k0 + len(Y), 3:], Yd,
                    atol=1e-12)  # fmt: skip


@pytest.mark.parametrize(("frame", "goal_box"), [("object_start", BOX_B), ("object", BOX_A)])
def test_object_start_latches_the_object_pose_at_the_trigger(frame, goal_box) -> None:
    """The object moves mid-run: the "object_start" goal stays, the "object" goal follows."""
    prim = Primitive.learn("reach", _reach_demo(), frame=frame, n_basis=30)
    rig = Rig(_source([prim]), BOX_B)
    rig.set(0, 1)
    rig.run_until(0.3)
    rig.diagram.GetInputPort("object.pose").FixValue(rig.ctx, BOX_A)  # pushed away
    rig.run_until(1.4)
    goal_W = _to_world(np.array([-0.12, 0.0, 0.02]), goal_box)
    assert np.linalg.norm(rig.out("right_hand.pose_desired")[:3] - goal_W) < 1e-3
    # a new trigger latches the new pose
    rig.set(0, 2)
    rig.run_until(2.8)
    goal_A = _to_world(np.array([-0.12, 0.0, 0.02]), BOX_A)
    assert np.linalg.norm(rig.out("right_hand.pose_desired")[:3] - goal_A) < 1e-3
    assert len(rig.source.state_names) == rig.src_ctx.get_discrete_state_vector().size()
    index = rig.source.state_names.index("object_start[0]")
    latched = rig.src_ctx.get_discrete_state_vector().value()[index : index + 7]
    assert_allclose(latched, BOX_A if frame == "object_start" else [0, 0, 0, 1, 0, 0, 0])


def test_hand_start_moves_each_hand_by_the_demonstrated_displacement() -> None:
    """Both hands 10 cm up, learned from two demonstrations of different lengths and starts."""
    demos = []
    for T, n, offset in ((1.0, 201, 0.0), (1.4, 281, 0.2)):
        t = np.linspace(0.0, T, n)
        poses = {}
        for h in HANDS:
            p0 = START[h][:3] + offset
            p = minimum_jerk(t, p0, p0 + [0.0, 0.0, 0.1], T)
            poses[h] = np.column_stack([p, np.tile(START[h][3:], (n, 1))])
        demos.append(Demonstration(t, poses))
    up = Primitive.learn("up", demos, frame="hand_start", n_basis=20)
    assert_allclose(up.dmp.goal_, np.tile([0.0, 0.0, 0.1], 2), atol=1e-12)
    assert_allclose(up.dmp.duration_, 1.2)
    here = {"left_hand": np.array([0.5, 0.25, 0.2, 0, 1, 0, 0.0]),
            "right_hand": np.array([0.45, -0.2, 0.3, 0, 1, 0, 0.0])}  # fmt: skip
    rig = Rig(DmpTrajectorySource([up], HANDS, initial_poses=here), BOX_A)
    rig.set(0, 1)
    rig.run_until(1.4)
    for h in HANDS:
        assert_allclose(rig.out(f"{h}.pose_desired")[:3], here[h][:3] + [0, 0, 0.1], atol=1e-3)
        assert_allclose(rig.out(f"{h}.pose_desired")[3:], here[h][3:])


def _turning_demo(axis: np.ndarray) -> Demonstration:
    """The reach of the right hand, turning by 0.6 rad about ``axis`` (world axes)."""
    t = np.linspace(0, 1, 401)
    demo = _reach_demo()
    turn = quat_exp(np.outer(minimum_jerk(t, [0.0], [0.3], 1.0)[:, 0], axis))
    demo.hand_poses["right_hand"][:, 3:] = quat_multiply(turn, START["right_hand"][3:])
    return demo


def test_orientation_dmp_in_the_latched_frames() -> None:
    """object_start: the goal orientation is relative to the latched box; hand_start: to the
    hand's own start orientation."""
    demo = _turning_demo(np.array([0.0, 0.0, 1.0]))
    q_demo = demo.hand_poses["right_hand"][:, 3:]
    for frame in ("object_start", "hand_start"):
        prim = Primitive.learn("turn", demo, frame=frame, orientation="dmp")
        q_new = quat_multiply(quat_exp(np.array([0.2, 0.0, 0.0])), START["right_hand"][3:])
        start = {**START, "right_hand": np.concatenate([START["right_hand"][:3], q_new])}
        rig = Rig(DmpTrajectorySource([prim], HANDS, initial_poses=start), BOX_B)
        rig.set(0, 1)
        rig.run_until(0.3)
        rig.diagram.GetInputPort("object.pose").FixValue(rig.ctx, BOX_A)  # ignored by both
        rig.run_until(1.3)
        q = rig.out("right_hand.pose_desired")[3:]
        if frame == "object_start":
            q_goal = quat_multiply(BOX_B[3:], prim.orientation["right_hand"].goal_)
            assert_allclose(prim.orientation["right_hand"].goal_,
                            quat_multiply(quat_conjugate(BOX_A[3:]), q_demo[-1]), atol=1e-12)
        else:
            rel = quat_multiply(quat_conjugate(q_demo[0]), q_demo[-1])
            assert_allclose(prim.orientation["right_hand"].q0_, [1, 0, 0, 0], atol=1e-12)
            assert_allclose(prim.orientation["right_hand"].goal_, rel, atol=1e-12)
            q_goal = quat_multiply(q_new, rel)
        assert abs(abs(q @ q_goal) - 1.0) < 1e-5, frame
        # the angular velocity is the world-frame rate of the commanded orientation
        rig2 = Rig(DmpTrajectorySource([prim], HANDS, initial_poses=start), BOX_B)
        rig2.set(0, 1)
        rig2.run_until(1.2)
        Q = rig2.logged("right_hand.pose_desired")[:, 3:]
        W = rig2.logged("right_hand.velocity_desired")[:, :3]
        k = 40
        dq = quat_multiply(Q[k + 1], quat_conjugate(Q[k]))
        rate = 2.0 * dq[1:] / 0.01
        assert_allclose(rate, W[k + 1], rtol=0.05, atol=1e-3)
        assert np.linalg.norm(W[k + 1]) > 0.1
