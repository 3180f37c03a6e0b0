"""One stroke of the tactile pin across a textured plate in the ``tactile_bench`` station.

The hand starts with the pin ``approach_height`` (default 1 mm) above the stroke's start (the
scenario's initial posture is solved for it), presses the pin ``press_depth`` below the plate's
top, drags it in a straight line at ``speed`` and lifts it (``lift_time = 0``: ends at the end of
the stroke). The same task-space motion is used for every stroke. Logged at the sensor rate: the
vibration signal and the pin's contact force; at the control rate: the pin's position.

:func:`run_stroke` builds a station for one stroke. :class:`StrokeRig` builds it once for a plate
and runs many strokes on it, each from a fresh Context whose arm posture, differential-IK state,
desired-state interpolator and held hand command are set for that stroke's start (the same
initial state a station built for that start has), which saves a station build per stroke.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

import sdf
from diagrams.bimanual import min_jerk
from diagrams.scenario import PlateConfig, Scenario, load_scenario
from diagrams.station import make_station
from systems.pose_vector import pose_to_vector

__all__ = [
    "StrokeConfig",
    "StrokeResult",
    "StrokeRig",
    "pin_offset",
    "run_stroke",
    "stroke_poses",
    "stroke_scenario",
]

PALM_RPY_DEG = (180.0, 0.0, 180.0)  # palm facing down, as in tactile_bench.yaml


@dc.dataclass
class StrokeConfig:
    """A straight stroke on one plate (lengths in metres, times in seconds).

    ``start`` is the pin's start on the plate relative to the plate's top centre (plate frame);
    the stroke runs ``length`` along ``angle_deg`` (plate frame, 0 = +x) at ``speed`` (m/s). The
    pin is pressed ``press_depth`` below the plate's top in ``press_time`` from
    ``approach_height`` above it, held for ``settle_time``, and lifted in ``lift_time`` after the
    stroke (0: no lift). With ``accel_time`` > 0 the pin's speed rises from 0 to ``speed`` along a
    minimum-jerk profile in ``accel_time`` (covering ``speed * accel_time / 2`` of ``length``)
    instead of stepping to it; :attr:`stroke_window` is the constant-speed part after it.

    Examples
    --------
    >>> from diagrams.tactile import StrokeConfig
    >>> stroke = StrokeConfig(length=0.03, speed=0.06, press_time=0.03, settle_time=0.03,
    ...                       lift_time=0.0)
    >>> print(f"{stroke.duration:.2f} s, constant speed from {stroke.stroke_window[0]:.2f} s")
    0.56 s, constant speed from 0.06 s
    """

    plate: str = "ridges_2mm"
    start: tuple[float, float] = (-0.025, 0.0)
    angle_deg: float = 0.0
    length: float = 0.05
    speed: float = 0.05
    press_depth: float = 1e-3  # on the 500 N/m pin spring: a 0.5 N load at rest
    press_time: float = 0.08
    settle_time: float = 0.04
    lift_time: float = 0.03
    approach_height: float = 1e-3
    accel_time: float = 0.0

    def __post_init__(self):
        for name in ("length", "speed", "press_time", "approach_height"):
            if not getattr(self, name) > 0:
                raise ValueError(f"StrokeConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("press_depth", "settle_time", "lift_time", "accel_time"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"StrokeConfig.{name} must be >= 0, got {getattr(self, name)}")
        if not self.speed * self.accel_time / 2 < self.length:
            raise ValueError(f"StrokeConfig.accel_time ({self.accel_time} s) leaves no "
                             f"constant-speed part of the {self.length} m stroke")

    @property
    def duration(self) -> float:
        """Total time of the motion, s."""
        return self.stroke_window[1] + self.lift_time

    @property
    def stroke_window(self) -> tuple[float, float]:
        """Start and end time of the constant-speed part, s (after the ``accel_time`` ramp)."""
        t2 = self.press_time + self.settle_time + self.accel_time
        return t2, t2 + (self.length - 0.5 * self.speed * self.accel_time) / self.speed


@dc.dataclass
class StrokeResult:
    """Logs of one stroke.

    Attributes
    ----------
    t_sensor : ndarray, shape (Ts,)
        Sample times of the sensor logs (s).
    vibration : ndarray, shape (Ts,)
        The ``vibration.signal`` output (newton-equivalents at the pin tip).
    force : ndarray, shape (Ts, 3)
        The ``pin.contact_force`` output (N).
    t : ndarray, shape (T,)
        Sample times of the pin position (s), at the control period.
    pin : ndarray, shape (T, 3)
        Pin tip position in the world (m), from the measured palm pose.
    joint_velocity : ndarray, shape (T, n_joints)
        The arm's measured joint velocities (rad/s), at the control period (``arm.velocity``).
    stroke_window : tuple of float
        Start and end time of the constant-speed part (s).
    rate_hz : float
        Sensor rate (Hz).
    wall_time : float
        Wall-clock time of the simulation (s; NaN when not timed).
    """

    t_sensor: np.ndarray
    vibration: np.ndarray
    force: np.ndarray
    t: np.ndarray
    pin: np.ndarray
    joint_velocity: np.ndarray
    stroke_window: tuple[float, float]
    rate_hz: float
    wall_time: float

    def stroke_samples(self) -> np.ndarray:
        """The vibration signal during the constant-speed part of the stroke."""
        a, b = self.stroke_window
        return self.vibration[(self.t_sensor >= a) & (self.t_sensor <= b)]


def pin_offset(hand_model: str = "hand.sdf") -> RigidTransform:
    """Pose of the pin tip in the palm-contact frame (fingers closed, pin spring at rest).

    Parameters
    ----------
    hand_model : str
        A hand model file of ``sdf/`` with ``palm_contact`` and ``pin_tip`` frames.

    Returns
    -------
    RigidTransform
    """
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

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
    """The scenario with the hand starting ``approach_height`` above the stroke's start.

    With ``only_plate`` only the stroked plate is loaded, which keeps the build fast; the contact
    pairs are moved to the stroked plate. ``scenario`` (a name or a ``Scenario``) is not
    modified.

    Raises
    ------
    ValueError
        When the scenario has no plate named ``config.plate``.
    """
    scenario = load_scenario(scenario) if isinstance(scenario, str) else dc.replace(scenario)
    plate = _plate(scenario, config.plate)
    X_C_tip = pin_offset(scenario.arms[0].hand_model)
    X_WP = _plate_frame(plate)
    p0 = X_WP @ np.array([config.start[0], config.start[1], config.approach_height])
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
        dc.replace(pair, body_b=[plate_body], frame_body=plate_body)
        for pair in scenario.contact_pairs
    ]
    return scenario.validate()


def stroke_poses(
    config: StrokeConfig, plate: PlateConfig, X_C_tip: RigidTransform, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """The commanded palm poses of a stroke at the control period ``dt``.

    Returns
    -------
    t : numpy.ndarray, shape (T,)
        Times, s.
    poses : numpy.ndarray, shape (T, 7)
        Palm-contact pose vectors in the world (``systems.pose_vector`` layout).
    """
    X_WP = _plate_frame(plate)
    direction = np.array(
        [np.cos(np.radians(config.angle_deg)), np.sin(np.radians(config.angle_deg))]
    )
    start = np.asarray(config.start, float)
    t1 = config.press_time
    t2, t3 = config.stroke_window
    t4 = t3 + config.lift_time
    t = np.arange(0.0, t4 + 0.5 * dt, dt)
    # pin height above the plate's top: approach_height -> -press_depth (min-jerk), held, lifted
    h0 = config.approach_height
    z = np.where(t < t1, h0 + (-config.press_depth - h0) * min_jerk(t / t1), -config.press_depth)
    if config.lift_time > 0:
        up = (2e-3 + config.press_depth) * min_jerk((t - t3) / config.lift_time)
        z = np.where(t > t3, -config.press_depth + up, z)
    ta = config.accel_time
    t_ramp = t2 - ta  # the speed ramp starts here (min-jerk speed profile over ta)
    if ta > 0:
        tau = np.clip((t - t_ramp) / ta, 0.0, 1.0)
        ramp = config.speed * ta * (2.5 * tau**4 - 3.0 * tau**5 + tau**6)  # integral of min_jerk
        s = np.where(t < t2, ramp, 0.5 * config.speed * ta + (t - t2) * config.speed)
    else:
        s = (t - t2) * config.speed
    s = np.clip(s, 0.0, config.length)
    xy = start[None] + s[:, None] * direction[None]
    p_P = np.column_stack([xy, z])
    p_W = (X_WP.rotation().matrix() @ p_P.T).T + X_WP.translation()
    return t, np.array([_palm_pose_for_pin(p, X_C_tip) for p in p_W])


class StrokeRig:
    """A station with one plate, built once, that runs many strokes on that plate.

    Parameters
    ----------
    plate : str
        Name of the plate in ``scenario`` (the only plate loaded).
    scenario : Scenario or str
        The bench (default ``tactile_bench``).
    first : StrokeConfig, optional
        The station is built with its initial posture at this stroke's start (default: a stroke
        from the plate's centre).
    meshcat : Meshcat, optional
        Visualise.
    """

    def __init__(
        self,
        plate: str,
        scenario: Scenario | str = "tactile_bench",
        first: StrokeConfig | None = None,
        meshcat=None,
    ):
        from diagrams.arm_control import make_control_plant

        first = first or StrokeConfig(plate=plate, start=(0.0, 0.0))
        if first.plate != plate:
            raise ValueError(f"first.plate ({first.plate!r}) must be plate ({plate!r})")
        self.scenario = stroke_scenario(first, scenario)
        self.plate = _plate(self.scenario, plate)
        arm = self.scenario.arms[0]
        self._arm = arm
        self.X_C_tip = pin_offset(arm.hand_model)
        self.dt = self.scenario.control_period
        self.rate_hz = self.scenario.vibration.rate_hz if self.scenario.vibration else None
        t, poses = stroke_poses(first, self.plate, self.X_C_tip, self.dt)
        builder = DiagramBuilder()
        station = builder.AddSystem(make_station(self.scenario, meshcat=meshcat))
        self._source = builder.AddSystem(
            TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, poses.T))
        )
        self._source.set_name("stroke")
        builder.Connect(
            self._source.get_output_port(), station.GetInputPort(f"{arm.hand_name}.pose_desired")
        )
        self._vib = self._force = None
        if self.rate_hz is not None:
            period = 1.0 / self.rate_hz
            self._vib = LogVectorOutput(station.GetOutputPort("vibration.signal"), builder, period)
            self._force = LogVectorOutput(
                station.GetOutputPort("pin.contact_force"), builder, period
            )
        self._pose = LogVectorOutput(
            station.GetOutputPort(f"{arm.hand_name}.pose"), builder, self.dt
        )
        self._qdot = LogVectorOutput(
            station.GetOutputPort(f"{arm.name}.velocity"), builder, self.dt
        )
        self.diagram = builder.Build()
        self.diagram.set_name("tactile_stroke")
        self.station = station
        self._plant = station.GetSubsystemByName("plant")
        self._arm_instance = self._plant.GetModelInstanceByName(arm.name)
        self._dik = station.GetSubsystemByName(f"{arm.name}.diff_ik")
        self._interp = station.GetSubsystemByName(f"{arm.name}.desired_state")
        self._hold = station.GetSubsystemByName(f"{arm.hand_name}.command")
        self._control = make_control_plant(
            self._plant,
            self._arm_instance,
            self._plant.GetModelInstanceByName(arm.hand_name),
            str(sdf.model_path(arm.arm_model)),
            RigidTransform(RollPitchYaw(np.radians(arm.base_rpy_deg)), arm.base_xyz),
        )

    def initial_posture(self, config: StrokeConfig) -> tuple[np.ndarray, np.ndarray]:
        """Arm joint positions (7,) and palm pose vector (7,) for ``config``'s start.

        The pin is then ``approach_height`` above the start, as the station solves it.
        """
        from diagrams.arm_control import solve_initial_posture

        p0 = _plate_frame(self.plate) @ np.array(
            [config.start[0], config.start[1], config.approach_height]
        )
        pose = _palm_pose_for_pin(p0, self.X_C_tip)
        X = RigidTransform(RotationMatrix(_quat(pose[3:])), pose[:3])
        seed = np.asarray(self._arm.joint_seed)
        q = solve_initial_posture(self._control, X, seed, self._arm.name)
        return q, pose

    def prepare(self, config: StrokeConfig):
        """Load ``config``'s motion and return a fresh root Context at its initial state.

        The motion is loaded into the diagram's stroke source (so it changes the diagram); run
        the returned Context with a ``Simulator`` and read the logs with :meth:`result`.
        """
        if config.plate != self.plate.name:
            raise ValueError(f"config.plate must be {self.plate.name!r}, got {config.plate!r}")
        t, poses = stroke_poses(config, self.plate, self.X_C_tip, self.dt)
        self._source.UpdateTrajectory(PiecewisePolynomial.FirstOrderHold(t, poses.T))
        q, pose = self.initial_posture(config)
        context = self.diagram.CreateDefaultContext()
        plant_context = self._plant.GetMyMutableContextFromRoot(context)
        self._plant.SetPositions(plant_context, self._arm_instance, q)
        self._plant.SetVelocities(plant_context, self._arm_instance, np.zeros(len(q)))
        self._dik.SetPositions(self._dik.GetMyMutableContextFromRoot(context), q)
        self._interp.set_initial_position(self._interp.GetMyMutableContextFromRoot(context), q)
        hold_context = self._hold.GetMyMutableContextFromRoot(context)
        hold_context.get_mutable_discrete_state(0).SetFromVector(pose)
        return context

    def run(self, config: StrokeConfig) -> StrokeResult:
        """Simulate one stroke from a fresh Context; see the module docstring."""
        context = self.prepare(config)
        simulator = Simulator(self.diagram, context)
        ApplySimulatorConfig(self.scenario.simulator_config, simulator)
        wall = time.perf_counter()
        simulator.AdvanceTo(config.duration)
        wall = time.perf_counter() - wall
        return self._result(context, config, wall)

    def result(self, context, config: StrokeConfig) -> StrokeResult:
        """The logs of a stroke simulated from :meth:`prepare`'s Context."""
        return self._result(context, config, float("nan"))

    def _result(self, context, config: StrokeConfig, wall: float) -> StrokeResult:
        plog = self._pose.FindLog(context)
        palm = plog.data().T
        pin = np.array(
            [
                (RigidTransform(RotationMatrix(_quat(q[3:])), q[:3]) @ self.X_C_tip).translation()
                for q in palm
            ]
        )
        if self._vib is not None:
            vlog, flog = self._vib.FindLog(context), self._force.FindLog(context)
            t_sensor, vibration, force = vlog.sample_times(), vlog.data()[0], flog.data().T
        else:
            t_sensor, vibration, force = np.zeros(0), np.zeros(0), np.zeros((0, 3))
        return StrokeResult(
            t_sensor=t_sensor,
            vibration=vibration,
            force=force,
            t=plog.sample_times(),
            pin=pin,
            joint_velocity=self._qdot.FindLog(context).data().T,
            stroke_window=config.stroke_window,
            rate_hz=self.rate_hz,
            wall_time=wall,
        )


def run_stroke(
    config: StrokeConfig | None = None, scenario: Scenario | str = "tactile_bench", meshcat=None
) -> StrokeResult:
    """Simulate one stroke in a station built for it; see the module docstring."""
    config = config or StrokeConfig()
    rig = StrokeRig(config.plate, scenario, first=config, meshcat=meshcat)
    simulator = Simulator(rig.diagram)
    ApplySimulatorConfig(rig.scenario.simulator_config, simulator)
    wall = time.perf_counter()
    simulator.AdvanceTo(config.duration)
    wall = time.perf_counter() - wall
    return rig._result(simulator.get_context(), config, wall)


def _quat(wxyz: np.ndarray):
    from pydrake.common.eigen_geometry import Quaternion

    return Quaternion(wxyz / np.linalg.norm(wxyz))
