"""One stroke of the tactile pin across a textured plate in the ``tactile_bench`` station.

The hand starts with the pin 1 mm above the stroke's start (the scenario's initial posture is
solved for it), presses the pin ``press_depth`` below the plate's top, drags it in a straight
line at ``speed`` and lifts it. The same task-space motion is used for every stroke. Logged at
the sensor rate: the vibration signal and the pin's contact force; at the control rate: the
pin's position.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from diagrams.scenario import PlateConfig, Scenario, load_scenario
from diagrams.station import make_station
from diagrams.teacher import min_jerk
from systems.pose_vector import pose_to_vector

__all__ = ["StrokeConfig", "StrokeResult", "pin_offset", "run_stroke", "stroke_scenario"]

PALM_RPY_DEG = (180.0, 0.0, 180.0)  # palm facing down, as in tactile_bench.yaml


@dc.dataclass
class StrokeConfig:
    """A straight stroke on one plate (lengths in metres, times in seconds).

    ``start`` is the pin's start on the plate relative to the plate's top centre (plate frame);
    the stroke runs ``length`` along ``angle_deg`` (plate frame, 0 = +x).
    """

    plate: str = "ridges_2mm"
    start: tuple[float, float] = (-0.025, 0.0)
    angle_deg: float = 0.0
    length: float = 0.05
    speed: float = 0.05
    press_depth: float = 3e-4
    press_time: float = 0.08
    settle_time: float = 0.04
    lift_time: float = 0.03

    @property
    def duration(self) -> float:
        return self.press_time + self.settle_time + self.length / self.speed + self.lift_time


@dc.dataclass
class StrokeResult:
    """Logs of one stroke: ``t_sensor`` (Ts,), ``vibration`` (Ts,), ``force`` (Ts, 3) in N,
    ``t`` (T,) and the pin position ``pin`` (T, 3); ``stroke_window`` = (start, end) time of the
    constant-speed part; ``wall_time`` in s."""

    t_sensor: np.ndarray
    vibration: np.ndarray
    force: np.ndarray
    t: np.ndarray
    pin: np.ndarray
    stroke_window: tuple[float, float]
    rate_hz: float
    wall_time: float

    def stroke_samples(self) -> np.ndarray:
        """The vibration signal during the constant-speed part of the stroke."""
        a, b = self.stroke_window
        return self.vibration[(self.t_sensor >= a) & (self.t_sensor <= b)]


def pin_offset(hand_model: str = "hand.sdf") -> RigidTransform:
    """Pose of the pin tip in the palm-contact frame (fingers closed, pin spring at rest), from
    the hand model file in ``sdf/``."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    import sdf

    plant = MultibodyPlant(0.0)
    (hand,) = Parser(plant).AddModels(str(sdf.model_path(hand_model)))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    palm = plant.GetFrameByName("palm_contact", hand)
    return plant.GetFrameByName("pin_tip", hand).CalcPose(context, palm)


def _plate(scenario: Scenario, name: str) -> PlateConfig:
    for plate in scenario.plates:
        if plate.name == name:
            return plate
    raise ValueError(f"no plate named {name!r}; plates: {[p.name for p in scenario.plates]}")


def _plate_frame(plate: PlateConfig) -> RigidTransform:
    return RigidTransform(RollPitchYaw(0.0, 0.0, np.radians(plate.yaw_deg)), plate.xyz)


def _palm_pose_for_pin(p_W_tip: np.ndarray, X_C_tip: RigidTransform) -> np.ndarray:
    R = RotationMatrix(RollPitchYaw(np.radians(PALM_RPY_DEG)))
    X_W_tip = RigidTransform(R @ X_C_tip.rotation(), p_W_tip)
    return pose_to_vector(X_W_tip @ X_C_tip.inverse())


def stroke_scenario(
    config: StrokeConfig, scenario: Scenario | str = "tactile_bench", only_plate: bool = True
) -> Scenario:
    """The scenario with the hand starting 1 mm above the stroke's start (and, with
    ``only_plate``, only the stroked plate loaded, which keeps the build fast)."""
    scenario = load_scenario(scenario) if isinstance(scenario, str) else dc.replace(scenario)
    plate = _plate(scenario, config.plate)
    X_C_tip = pin_offset(scenario.arms[0].hand_model)
    X_WP = _plate_frame(plate)
    p0 = X_WP @ np.array([config.start[0], config.start[1], 1e-3])
    start = _palm_pose_for_pin(p0, X_C_tip)
    arm = dc.replace(scenario.arms[0])
    arm.initial_hand_xyz = start[:3].tolist()
    arm.initial_hand_rpy_deg = list(PALM_RPY_DEG)
    scenario.arms = [arm] + scenario.arms[1:]
    if only_plate:
        scenario.plates = [plate]
    # the pin-surface pair follows the stroked plate (its distribution in the plate's frame)
    plate_body = f"{plate.name}::plate"
    scenario.contact_pairs = [
        dc.replace(pair, body_b=plate_body, frame_body=plate_body)
        for pair in scenario.contact_pairs
    ]
    return scenario.validate()


def run_stroke(
    config: StrokeConfig | None = None, scenario: Scenario | str = "tactile_bench", meshcat=None
) -> StrokeResult:
    """Simulate one stroke; see the module docstring."""
    config = config or StrokeConfig()
    scenario = stroke_scenario(config, scenario)
    plate = _plate(scenario, config.plate)
    hand = scenario.arms[0].hand_name
    X_WP = _plate_frame(plate)
    X_C_tip = pin_offset(scenario.arms[0].hand_model)
    dt = scenario.control_period
    direction = np.array(
        [np.cos(np.radians(config.angle_deg)), np.sin(np.radians(config.angle_deg))]
    )
    start = np.asarray(config.start, float)
    t1 = config.press_time
    t2 = t1 + config.settle_time
    t3 = t2 + config.length / config.speed
    t4 = t3 + config.lift_time
    t = np.arange(0.0, t4 + 0.5 * dt, dt)
    # pin height above the plate's top: 1 mm -> -press_depth (min-jerk), held, then +2 mm
    z = np.where(
        t < t1, 1e-3 + (-config.press_depth - 1e-3) * min_jerk(t / t1), -config.press_depth
    )
    z = np.where(
        t > t3,
        -config.press_depth + (2e-3 + config.press_depth) * min_jerk((t - t3) / config.lift_time),
        z,
    )
    s = np.clip((t - t2) * config.speed, 0.0, config.length)
    xy = start[None] + s[:, None] * direction[None]
    p_P = np.column_stack([xy, z])
    p_W = (X_WP.rotation().matrix() @ p_P.T).T + X_WP.translation()
    poses = np.array([_palm_pose_for_pin(p, X_C_tip) for p in p_W])

    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, meshcat=meshcat))
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, poses.T)))
    source.set_name("stroke")
    builder.Connect(source.get_output_port(), station.GetInputPort(f"{hand}.pose_desired"))
    rate = scenario.vibration.rate_hz
    vib = LogVectorOutput(station.GetOutputPort("vibration.signal"), builder, 1.0 / rate)
    force = LogVectorOutput(station.GetOutputPort("pin.contact_force"), builder, 1.0 / rate)
    pose = LogVectorOutput(station.GetOutputPort(f"{hand}.pose"), builder, dt)
    diagram = builder.Build()
    diagram.set_name("tactile_stroke")
    simulator = Simulator(diagram)
    wall = time.perf_counter()
    simulator.AdvanceTo(t4)
    wall = time.perf_counter() - wall
    ctx = simulator.get_context()
    vlog, flog, plog = vib.FindLog(ctx), force.FindLog(ctx), pose.FindLog(ctx)
    palm = plog.data().T
    pin = np.array(
        [
            (RigidTransform(RotationMatrix(_quat(q[3:])), q[:3]) @ X_C_tip).translation()
            for q in palm
        ]
    )
    return StrokeResult(
        t_sensor=vlog.sample_times(),
        vibration=vlog.data()[0],
        force=flog.data().T,
        t=plog.sample_times(),
        pin=pin,
        stroke_window=(t2, t3),
        rate_hz=rate,
        wall_time=wall,
    )


def _quat(wxyz: np.ndarray):
    from pydrake.common.eigen_geometry import Quaternion

    return Quaternion(wxyz / np.linalg.norm(wxyz))
