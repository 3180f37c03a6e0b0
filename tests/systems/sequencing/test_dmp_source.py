"""DmpTrajectorySource: holding, playing in the object frame, switching, re-triggering, errors."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from models.dmp import (
    Demonstration,
    Primitive,
    minimum_jerk,
    quat_exp,
    quat_multiply,
    quat_to_matrix,
)
from systems.sequencing import DmpTrajectorySource

HANDS = ("left_hand", "right_hand")
BOX_A = np.array([0.6, -0.1, 0.1, 1.0, 0.0, 0.0, 0.0])
_qz = quat_exp(np.array([0.0, 0.0, 0.5 * np.deg2rad(40.0)]))
BOX_B = np.concatenate([[0.5, 0.15, 0.12], _qz])  # moved and turned by 40 degrees
START = {"left_hand": np.array([0.3, 0.3, 0.4, 0, 1, 0, 0.0]),
         "right_hand": np.array([0.3, -0.3, 0.4, 0, 1, 0, 0.0])}  # fmt: skip


def _to_world(p_O: np.ndarray, X_WO: np.ndarray) -> np.ndarray:
    return p_O @ quat_to_matrix(X_WO[3:]).T + X_WO[:3]


def _reach_demo(hand: str = "right_hand", box: np.ndarray = BOX_A) -> Demonstration:
    """Reach to (-0.12, 0, 0.02) in the box frame, the last part along the box's +x axis."""
    t = np.linspace(0.0, 1.0, 401)
    late = np.minimum(t * 1.6, 1.0)
    p_O = np.column_stack([
        minimum_jerk(t, [-0.4], [-0.12], 1.0)[:, 0],
        minimum_jerk(late, [-0.35], [0.0], 1.0)[:, 0],
        minimum_jerk(late, [0.3], [0.02], 1.0)[:, 0],
    ])  # fmt: skip
    q = np.tile(START[hand][3:], (len(t), 1))
    return Demonstration(t, {hand: np.column_stack([_to_world(p_O, box), q])}, box)


def _retreat_demo() -> Demonstration:
    t = np.linspace(0.0, 0.6, 241)
    p_O = minimum_jerk(t, [-0.12, 0.0, 0.02], [-0.3, 0.0, 0.25], 0.6)
    q = np.tile(START["right_hand"][3:], (len(t), 1))
    return Demonstration(t, {"right_hand": np.column_stack([_to_world(p_O, BOX_A), q])}, BOX_A)


class Rig:
    """The source in closed loop with perfectly tracking hands (measured = desired)."""

    def __init__(self, source: DmpTrajectorySource, box: np.ndarray, track: bool = True) -> None:
        builder = DiagramBuilder()
        self.source = builder.AddSystem(source)
        for name in ("primitive.index", "primitive.trigger", "object.pose"):
            builder.ExportInput(source.GetInputPort(name), name)
        for h in HANDS:
            if track:
                builder.Connect(source.GetOutputPort(f"{h}.pose_desired"),
                                source.GetInputPort(f"{h}.pose"))  # fmt: skip
            else:
                builder.ExportInput(source.GetInputPort(f"{h}.pose"), f"{h}.pose")
        self.diagram = builder.Build()
        self.sim = Simulator(self.diagram)
        self.ctx = self.sim.get_mutable_context()
        self.src_ctx = source.GetMyContextFromRoot(self.ctx)
        self.diagram.GetInputPort("object.pose").FixValue(self.ctx, box)
        self.set(-1, 0)
        if not track:
            for h in HANDS:
                self.diagram.GetInputPort(f"{h}.pose").FixValue(self.ctx, START[h])
        # with tracking, the hands start where the source's initial_poses put them
        self.sim.Initialize()
        self.log: dict[str, list] = {}

    def set(self, index: int, trigger: int) -> None:
        self.diagram.GetInputPort("primitive.index").FixValue(self.ctx, [float(index)])
        self.diagram.GetInputPort("primitive.trigger").FixValue(self.ctx, [float(trigger)])

    def out(self, name: str) -> np.ndarray:
        return self.source.GetOutputPort(name).Eval(self.src_ctx).copy()

    def run_until(self, t_end: float) -> None:
        """Advance and log the outputs half a period after every update."""
        dt = self.source.control_period
        t = self.ctx.get_time()
        k = int(np.floor(t / dt - 0.5 + 1e-9)) + 1 if t > 0 else 0  # next unlogged update
        while (k + 0.5) * dt <= t_end + 1e-12:
            self.sim.AdvanceTo((k + 0.5) * dt)
            for name in ("right_hand.pose_desired", "right_hand.velocity_desired",
                         "right_hand.acceleration_desired", "left_hand.pose_desired",
                         "primitive.phase", "primitive.done"):
                self.log.setdefault(name, []).append(self.out(name))
            self.log.setdefault("t", []).append(k * dt)
            k += 1

    def logged(self, name: str) -> np.ndarray:
        return np.array(self.log[name])


def _source(primitives: list[Primitive], period: float = 0.01) -> DmpTrajectorySource:
    return DmpTrajectorySource(primitives, HANDS, control_period=period, initial_poses=START)


@pytest.fixture(scope="module")
def library() -> list[Primitive]:
    reach = Primitive.learn("reach", _reach_demo(), n_basis=30)
    retreat = Primitive.learn("retreat", _retreat_demo(), n_basis=20)
    both = Primitive.learn(
        "both", Demonstration(_reach_demo().t, {**_reach_demo("left_hand").hand_poses,
                                                **_reach_demo().hand_poses}, BOX_A),
    )  # fmt: skip
    return [reach, retreat, both]


def test_holds_the_measured_pose_before_any_trigger(library) -> None:
    rig = Rig(_source(library, 0.01), BOX_A, track=False)
    rig.run_until(0.1)
    for h in HANDS:
        assert_allclose(rig.out(f"{h}.pose_desired"), START[h])
        assert_allclose(rig.out(f"{h}.velocity_desired"), np.zeros(6))
    assert rig.out("primitive.done")[0] == 1.0
    assert rig.out("primitive.phase")[0] == 1.0


def test_reach_to_a_moved_box_follows_the_model_and_approaches_along_the_box_axis(library):
    source = _source(library, 0.01)
    rig = Rig(source, BOX_B)
    rig.run_until(0.05)
    rig.set(source.primitive_index("reach"), 1)
    rig.run_until(1.6)
    t = rig.logged("t")
    P = rig.logged("right_hand.pose_desired")
    V = rig.logged("right_hand.velocity_desired")
    done = rig.logged("primitive.done")[:, 0]
    k0 = int(np.argmax(t >= 0.05 - 1e-9))  # the first update after the trigger was set
    # the same trajectory as the model's rollout from the start pose, in the moved box frame
    prim = source.primitive("reach")
    R = quat_to_matrix(BOX_B[3:])
    y0 = (START["right_hand"][:3] - BOX_B[:3]) @ R
    _, Y, Yd, Ydd = prim.dmp.rollout(dt=0.01, y0=y0)
    n = len(Y)
    A = rig.logged("right_hand.acceleration_desired")
    assert_allclose(P[k0 : k0 + n, :3], _to_world(Y, BOX_B), atol=1e-9)
    assert_allclose(V[k0 + 1 : k0 + n - 1, 3:], Yd[1:-1] @ R.T, atol=1e-9)
    assert_allclose(A[k0 + 1 : k0 + n - 1, 3:], Ydd[1:-1] @ R.T, atol=1e-7)
    assert_allclose(A[:, :3], 0.0)  # orientation held
    assert_allclose(P[:, 3:], np.tile(START["right_hand"][3:], (len(P), 1)))  # held
    # the goal, relative to the moved box, and the approach along the box's +x axis
    goal_W = _to_world(np.array([-0.12, 0.0, 0.02]), BOX_B)
    amplitude = np.linalg.norm(goal_W - START["right_hand"][:3])
    assert np.linalg.norm(P[-1, :3] - goal_W) < 1e-3 * amplitude
    vel = V[k0 + int(0.85 * n) : k0 + n - 3, 3:]
    cos = vel @ R[:, 0] / np.linalg.norm(vel, axis=1)
    assert np.all(cos > np.cos(np.deg2rad(5.0)))
    # done: 0 while running, 1 from the end of the movement on, then the pose is held
    assert np.all(done[k0 : k0 + n - 1] == 0.0)
    assert np.all(done[k0 + n :] == 1.0)
    assert_allclose(P[k0 + n :], np.tile(P[k0 + n], (len(P) - k0 - n, 1)))
    assert_allclose(V[k0 + n :], 0.0)
    phase = rig.logged("primitive.phase")[:, 0]
    assert phase[k0] == 1.0 and 0.0 < phase[k0 + n - 1] < 0.02


def test_switching_mid_run_is_continuous_and_retrigger_restarts(library) -> None:
    source = _source(library, 0.005)
    rig = Rig(source, BOX_A)
    rig.set(0, 1)  # reach
    rig.run_until(0.5)
    rig.set(1, 2)  # switch to the retreat while the reach is still moving fast
    rig.run_until(1.5)
    t = rig.logged("t")
    P = rig.logged("right_hand.pose_desired")[:, :3]
    V = rig.logged("right_hand.velocity_desired")[:, 3:]
    phase = rig.logged("primitive.phase")[:, 0]
    k = int(np.argmax(t >= 0.5 - 1e-9))  # the first update after the switch
    assert np.linalg.norm(V[k - 1]) > 0.1
    assert phase[k] == 1.0 and phase[k - 1] < 0.2
    steps = np.linalg.norm(np.diff(P, axis=0), axis=1)
    assert steps.max() < 0.01  # never a jump: at most ~2 m/s * 5 ms
    assert_allclose(V[k], V[k - 1], atol=1e-12)  # the new primitive starts at the old velocity
    # then it turns round smoothly: finite acceleration (< 25 m/s^2 here), no velocity jump
    assert np.max(np.linalg.norm(np.diff(V[k:], axis=0), axis=1)) < 25.0 * 0.005
    retreat_goal = _to_world(np.array([-0.3, 0.0, 0.25]), BOX_A)
    assert np.linalg.norm(P[-1] - retreat_goal) < 2e-3
    assert rig.out("primitive.done")[0] == 1.0
    # re-trigger the same primitive: it restarts from where the hand is
    rig.set(1, 3)
    rig.run_until(1.6)
    assert rig.out("primitive.done")[0] == 0.0
    assert_allclose(rig.out("primitive.phase")[0], np.exp(-np.log(100) * 0.095 / 0.6), rtol=1e-6)


def test_negative_index_stops_and_holds(library) -> None:
    rig = Rig(_source(library, 0.01), BOX_A)
    rig.set(0, 1)
    rig.run_until(0.3)
    rig.set(-1, 2)
    rig.run_until(0.6)
    P = rig.logged("right_hand.pose_desired")
    assert_allclose(P[-1], P[-25])
    assert_allclose(rig.out("right_hand.velocity_desired"), 0.0)
    assert rig.out("primitive.done")[0] == 1.0


def test_control_period_only_changes_the_sampling(library) -> None:
    finals = []
    for period in (0.005, 0.01):
        rig = Rig(_source(library, period), BOX_B)
        rig.set(0, 1)
        rig.run_until(0.8)
        t = rig.logged("t")
        P = rig.logged("right_hand.pose_desired")[:, :3]
        finals.append(P[np.argmin(np.abs(t - 0.4))])
    assert_allclose(finals[0], finals[1], atol=2e-4)


def test_two_hand_primitive_and_orientation_dmp(library) -> None:
    source = _source(library, 0.01)
    rig = Rig(source, BOX_B)
    rig.set(source.primitive_index("both"), 1)
    rig.run_until(1.2)
    for h, y_goal in (("left_hand", [-0.12, 0.0, 0.02]), ("right_hand", [-0.12, 0.0, 0.02])):
        assert np.linalg.norm(rig.out(f"{h}.pose_desired")[:3]
                              - _to_world(np.array(y_goal), BOX_B)) < 1e-3  # fmt: skip
    # a turning hand: the orientation DMP's goal is fixed relative to the box
    t = np.linspace(0, 1, 401)
    demo = _reach_demo()
    turn = quat_exp(np.outer(minimum_jerk(t, [0.0], [0.6], 1.0)[:, 0], [0.5, 0.0, 0.0]))
    demo.hand_poses["right_hand"][:, 3:] = quat_multiply(turn, START["right_hand"][3:])
    prim = Primitive.learn("turn", demo, orientation="dmp")
    rig = Rig(_source([prim]), BOX_B)
    rig.set(0, 1)
    rig.run_until(1.2)
    q = rig.out("right_hand.pose_desired")[3:]
    q_goal = quat_multiply(BOX_B[3:], prim.orientation["right_hand"].goal_)
    assert abs(abs(q @ q_goal) - 1.0) < 1e-5
    assert_allclose(rig.out("left_hand.pose_desired"), START["left_hand"])  # idle hand holds


def test_library_save_and_load(library, tmp_path) -> None:
    t = np.linspace(0, 1, 401)
    demo = _reach_demo()
    turn = quat_exp(np.outer(minimum_jerk(t, [0.0], [0.6], 1.0)[:, 0], [0.0, 0.5, 0.0]))
    demo.hand_poses["right_hand"][:, 3:] = quat_multiply(turn, START["right_hand"][3:])
    prims = [*library, Primitive.learn("turn", demo, orientation="dmp", tau=1.5)]
    source = _source(prims)
    loaded = DmpTrajectorySource.load(source.save(tmp_path / "library"), HANDS, 0.01,
                                      initial_poses=START)  # fmt: skip
    assert loaded.primitive_names == ("reach", "retreat", "both", "turn")
    assert loaded.primitive("turn").tau == 1.5
    assert loaded.primitive("both").hands == ("left_hand", "right_hand")
    logs = []
    for src in (source, loaded):
        rig = Rig(src, BOX_B)
        rig.set(src.primitive_index("turn"), 1)
        rig.run_until(0.8)
        logs.append(rig.logged("right_hand.pose_desired"))
    assert_allclose(logs[0], logs[1], atol=1e-14)


def test_world_frame_primitive_ignores_the_object_pose() -> None:
    """A world-frame reach plays the model's world trajectory wherever the object is (its pose is
    not read: even an invalid one is never used)."""
    reach = Primitive.learn("reach_world", _reach_demo(), frame="world", n_basis=30)
    rig = Rig(_source([reach]), np.zeros(7))
    rig.set(0, 1)
    rig.run_until(1.6)
    P = rig.logged("right_hand.pose_desired")
    _, Y, _, _ = reach.dmp.rollout(dt=0.01, y0=START["right_hand"][:3])
    assert_allclose(P[: len(Y), :3], Y, atol=1e-9)
    assert_allclose(P[-1, :3], reach.dmp.goal_, atol=1e-3 * np.ptp(Y, axis=0).max())


def test_bad_input_raises_clear_errors(library) -> None:
    source = DmpTrajectorySource(library, HANDS)
    with pytest.raises(ValueError, match="unknown primitive name 'grasp'"):
        source.primitive_index("grasp")
    rig = Rig(_source(library), BOX_A)
    rig.set(7, 1)
    with pytest.raises(ValueError, match="primitive.index 7 is out of range"):
        rig.run_until(0.05)
    rig = Rig(_source(library), np.zeros(7))  # a zero quaternion: no silent NaN
    rig.set(0, 1)
    with pytest.raises(ValueError, match="object.pose is invalid"):
        rig.run_until(0.05)
    with pytest.raises(ValueError, match="names must be unique"):
        DmpTrajectorySource([library[0], library[0]], HANDS)
    with pytest.raises(ValueError, match="not in hand_names"):
        DmpTrajectorySource(library, ("left_hand",))
    no_box = _reach_demo()
    no_box.object_pose = None
    with pytest.raises(ValueError, match="has no object_pose"):
        Primitive.learn("reach", no_box)
    with pytest.raises(ValueError, match="3 per hand"):
        Primitive("x", library[0].dmp, ("left_hand", "right_hand"))
    with pytest.raises(ValueError, match="frame must be one of"):
        Primitive("x", library[0].dmp, ("right_hand",), frame="table")
    bad = _reach_demo()
    bad.hand_poses["right_hand"][3, 0] = np.nan
    with pytest.raises(ValueError, match="contains NaN"):
        Primitive.learn("reach", bad)


# --------------------------------------------------------------------------- in the station
TARGET_B = np.array([0.0, -0.20, 0.082])  # right palm before the grasp, in the box frame


def _record_station_reach(move_time: float = 1.5, settle: float = 0.8) -> Demonstration:
    """Command a reach to TARGET_B in the bimanual_box station and log the measured palm."""
    from pydrake.trajectories import PiecewisePolynomial

    from diagrams.playback import play_through_station
    from diagrams.station import make_station

    station = make_station("bimanual_box")
    ctx0 = station.CreateDefaultContext()
    p0 = station.GetOutputPort("right_hand.pose").Eval(ctx0).copy()
    box = station.GetOutputPort("box.pose").Eval(ctx0).copy()
    s0 = (p0[:3] - box[:3]) @ quat_to_matrix(box[3:])
    t = np.linspace(0.0, move_time + settle, 181)
    late = np.minimum(t * 1.6 / move_time, 1.0)
    p_B = np.column_stack([
        minimum_jerk(t, [s0[0]], [TARGET_B[0]], move_time)[:, 0],
        minimum_jerk(t, [s0[1]], [TARGET_B[1]], move_time)[:, 0],  # ends moving along +y_box
        minimum_jerk(late, [s0[2]], [TARGET_B[2]], 1.0)[:, 0],
    ])  # fmt: skip
    poses = np.column_stack([_to_world(p_B, box), np.tile(p0[3:], (len(t), 1))])
    command = PiecewisePolynomial.CubicShapePreserving(t, poses.T, zero_end_point_derivatives=True)
    run = play_through_station(station, {"right_hand.pose_desired": command},
                               {"right_hand.pose": 0.01}, move_time + settle)
    return Demonstration(run.times["right_hand.pose"], {"right_hand": run.data["right_hand.pose"]},
                         box)


def test_station_plays_a_learned_reach_to_a_moved_box_within_joint_limits() -> None:
    """bimanual_box: learn a reach from a recorded station run, play it to a moved, turned box."""
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    from diagrams.scenario import load_scenario
    from diagrams.station import make_station

    primitive = Primitive.learn("reach_right", _record_station_reach(), orientation="dmp")
    scenario = load_scenario("bimanual_box")
    scenario.boxes[0].xyz = [0.55, 0.06, 0.825]
    scenario.boxes[0].yaw_deg = 15.0
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario))
    source = builder.AddSystem(DmpTrajectorySource([primitive], control_period=0.01))
    for h in HANDS:
        builder.Connect(station.GetOutputPort(f"{h}.pose"), source.GetInputPort(f"{h}.pose"))
        builder.Connect(source.GetOutputPort(f"{h}.pose_desired"),
                        station.GetInputPort(f"{h}.pose_desired"))  # fmt: skip
    builder.Connect(station.GetOutputPort("box.pose"), source.GetInputPort("object.pose"))
    for name, value in (("primitive.index", 0.0), ("primitive.trigger", 1.0)):
        constant = builder.AddSystem(ConstantVectorSource([value]))
        constant.set_name(name)
        builder.Connect(constant.get_output_port(), source.GetInputPort(name))
    logs = {name: LogVectorOutput(station.GetOutputPort(name), builder, publish_period=0.001)
            for name in ("right_arm.position", "right_arm.velocity", "left_arm.position",
                         "left_arm.velocity", "right_hand.pose", "left_hand.pose",
                         "box.pose")}  # fmt: skip
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(primitive.duration + 0.5)
    ctx = simulator.get_context()
    data = {name: log.FindLog(ctx).data().T for name, log in logs.items()}
    box = data["box.pose"][-1]
    R = quat_to_matrix(box[3:])
    error = data["right_hand.pose"][-1, :3] - _to_world(TARGET_B, box)
    assert abs(error @ R[:, 1]) < 0.01  # along the approach direction (+y of the box)
    assert np.linalg.norm(error) < 0.01
    assert np.linalg.norm(data["box.pose"][-1, :3] - data["box.pose"][0, :3]) < 1e-3  # untouched
    left = data["left_hand.pose"][:, :3]
    assert np.max(np.linalg.norm(left - left[0], axis=1)) < 2e-3  # the idle hand holds
    plant = station.GetSubsystemByName("plant")
    for arm in ("left_arm", "right_arm"):
        inst = plant.GetModelInstanceByName(arm)
        lo = plant.GetPositionsFromArray(inst, plant.GetPositionLowerLimits())
        hi = plant.GetPositionsFromArray(inst, plant.GetPositionUpperLimits())
        vmax = plant.GetVelocitiesFromArray(inst, plant.GetVelocityUpperLimits())
        q, v = data[f"{arm}.position"], data[f"{arm}.velocity"]
        assert np.all((q >= lo) & (q <= hi)), arm
        assert np.all(np.abs(v) <= vmax), (arm, np.max(np.abs(v) / vmax))
