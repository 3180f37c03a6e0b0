"""The learned bimanual task system in one closed-loop Diagram.

``NpdpSequencer -> DmpTrajectorySource -> station -> PhaseStateFeatures -> PhaseEstimator ->
NpdpSequencer``: the sequencer picks the next primitive from the phase belief and the
hand-box state (the planning features of the state), the source plays it through the
arms, the estimator filters the phase from what the station senses and the primitives
commanded. A bundle learned on the sensed state (``bundle.state == "sensed"``) runs with a
:class:`systems.phase.SensedPhaseState` in place of the ``PhaseStateFeatures``: its sensor
models (noise, bias, bandwidth; seeded by the trial's ``sensor_seed``) feed both the estimator
and the sequencer, and no contact threshold enters the loop. The ground-truth phase is derived
from the logged contacts after the trial, only to score it.

Timing (docs/ports.md): every system updates at the control period; the sequencer decides at
t = settle time, then whenever the running primitive has been done for the settle time; the
trial ends ``hold_time`` after a task primitive has finished, or at ``max_time``.
"""

from __future__ import annotations

import dataclasses as dc
import gc
import time
from typing import Any

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, MatrixGain, Multiplexer

from diagrams.bimanual._demonstrations import (
    CONTACT_PAIRS,
    DemonstrationConfig,
    ground_truth_phase,
)
from diagrams.bimanual._phase_tracking import add_phase_estimation
from diagrams.bimanual._sensed_tracking import add_sensed_phase_estimation
from diagrams.scenario import Scenario, load_scenario
from diagrams.station import make_station
from models.phase import FIRST_SAMPLE, SensorModel
from models.sequencing import TaskBundle, state_space
from systems.phase import PhaseActionFeatures
from systems.sequencing import DmpTrajectorySource, NpdpSequencer

__all__ = [
    "GROUND_TRUTH_ROLES",
    "TrialConfig",
    "TrialResult",
    "add_bundle_estimation",
    "add_primitive_player",
    "build_task_loop",
    "run_trial",
]

HANDS = ("left_hand", "right_hand")
#: learned phase name -> ground-truth phase index of the teacher's labels (scoring only)
GROUND_TRUTH_ROLES = {"none": 0, "left": 1, "right": 2, "both": 3, "lifted": 4}


@dc.dataclass
class TrialConfig:
    """One trial of a task (lengths in m, angles in degrees, times in s).

    Attributes
    ----------
    task : str
        ``"lift"`` or ``"push-left"``.
    box_y : float
        Box start position, world y (left is +y).
    box_x, box_yaw_deg : float
        Box start position x and yaw.
    box_size : tuple of float, optional
        Box extents; default the scenario's.
    box_mass : float, optional
        Default the scenario's.
    hold_time : float
        Simulated time after the task primitive finished.
    max_time : float
        Longest trial.
    scenario : str
    contact_approximation : str
        Drake's discrete contact approximation, as in the demonstrations
        (:class:`diagrams.bimanual.DemonstrationConfig`); empty keeps the scenario's.
    sensor_seed : int
        Seed of the sensor noise and biases of a bundle learned on the sensed state
        (:class:`systems.phase.SensedPhaseState`'s ``seed``); unused otherwise.
    """

    task: str = "lift"
    box_y: float = 0.08
    box_x: float = 0.6
    box_yaw_deg: float = 0.0
    box_size: tuple[float, float, float] | None = None
    box_mass: float | None = None
    hold_time: float = 1.0
    max_time: float = 25.0
    scenario: str = "bimanual_box"
    contact_approximation: str = dc.field(
        default_factory=lambda: DemonstrationConfig().contact_approximation)
    sensor_seed: int = 0


@dc.dataclass
class TrialResult:
    """What a trial did.

    Attributes
    ----------
    config : TrialConfig
    arrays : dict of str to ndarray
        Control-period logs: ``t`` (T,), ``box_pose`` (T, 7), ``phase.belief`` (T, K),
        ``phase.most_likely`` (T,), ``primitive.index`` (T,), the contact pairs (T, 15) and the
        ground-truth ``phase`` (T,); ``phase.state`` (T, ds, the features' kept sample: row
        ``k + 1`` is what the estimator read at ``t_k``, like ``phase.belief``) and
        ``phase.action`` (T, 6).
    primitives : list of str
        The primitives the sequencer chose, in order.
    meta : dict
        ``success``, ``first_hand``, ``box_start``, ``box_final``, ``lift``, ``max_height``,
        ``trial_time``, ``phase_agreement``, ``real_time_factor`` ...
    """

    config: TrialConfig
    arrays: dict[str, np.ndarray]
    primitives: list[str]
    meta: dict[str, Any]

    def record(self) -> dict[str, Any]:
        """A JSON-ready summary (one entry of ``multiphase evaluate``'s list)."""
        return {"task": self.config.task, "primitives": list(self.primitives),
                **{k: v for k, v in self.meta.items()}}

    def summary(self) -> str:
        """Two lines for people: the chosen primitives and the outcome."""
        m = self.meta
        return (f"{self.config.task}: box at y = {m['box_start'][1]:+.3f} m -> "
                f"{' -> '.join(self.primitives)}\n"
                f"  first hand {m['first_hand']}, box ended at y = {m['box_final'][1]:+.3f} m, "
                f"{100 * m['lift']:.1f} cm up (highest {100 * m['max_height']:.1f} cm); "
                f"{'success' if m['success'] else 'FAILURE'}; phase estimate agrees with the "
                f"ground truth on {100 * m['phase_agreement']:.1f} % of steps; "
                f"{m['trial_time']:.1f} s simulated at {m['real_time_factor']:.2f}x real time")


def trial_scenario(config: TrialConfig) -> Scenario:
    """The scenario with the box placed as ``config`` says."""
    scenario = load_scenario(config.scenario)
    box = scenario.boxes[0]
    if config.box_size is not None:
        box.size = [float(v) for v in config.box_size]
    if config.box_mass is not None:
        box.mass = float(config.box_mass)
    table_z = scenario.table.top_xyz[2] if scenario.table else 0.0
    box.xyz = [float(config.box_x), float(config.box_y), table_z + 0.5 * float(box.size[2])]
    box.yaw_deg = float(config.box_yaw_deg)
    if config.contact_approximation:
        scenario.plant_config.discrete_contact_approximation = config.contact_approximation
    return scenario


def _selection(rows: list[int], n: int) -> np.ndarray:
    D = np.zeros((len(rows), n))
    D[np.arange(len(rows)), rows] = 1.0
    return D


def add_primitive_player(builder: DiagramBuilder, station, bundle: TaskBundle, estimator,
                         period: float):
    """Add the bundle's :class:`DmpTrajectorySource` driving ``station``'s hands.

    The source reads the box pose and the measured hand poses, commands the hands' poses and
    feeds the estimator's ``action`` input with :class:`PhaseActionFeatures` of both hands'
    translational desired velocities.
    Primitives continue from the commanded poses, so a squeeze (hands commanded into the box)
    survives the switch to the next primitive. Its ``primitive.index`` and
    ``primitive.trigger`` inputs are left to the caller.

    Returns
    -------
    source : DmpTrajectorySource
    action : MatrixGain
        The selection of the commanded translational velocities (6) the estimator's action
        features are computed from.
    """
    source = builder.AddSystem(DmpTrajectorySource(bundle.primitives, HANDS, period,
                                                   start_from="desired"))
    builder.Connect(station.GetOutputPort("box.pose"), source.GetInputPort("object.pose"))
    mux = builder.AddSystem(Multiplexer([6, 6]))
    mux.set_name("velocity_desired")
    for i, hand in enumerate(HANDS):
        builder.Connect(station.GetOutputPort(f"{hand}.pose"), source.GetInputPort(f"{hand}.pose"))
        builder.Connect(source.GetOutputPort(f"{hand}.pose_desired"),
                        station.GetInputPort(f"{hand}.pose_desired"))
        builder.Connect(source.GetOutputPort(f"{hand}.velocity_desired"), mux.get_input_port(i))
    action = builder.AddSystem(MatrixGain(_selection([3, 4, 5, 9, 10, 11], 12)))
    action.set_name("translational_velocity_desired")
    builder.Connect(mux.get_output_port(), action.get_input_port())
    features = builder.AddSystem(PhaseActionFeatures())
    builder.Connect(action.get_output_port(), features.GetInputPort("command"))
    builder.Connect(features.GetOutputPort("phase.action"), estimator.GetInputPort("action"))
    return source, action


def _add_phase_state(builder, station, bundle: TaskBundle, period: float, rate: float,
                     sensor_seed: int):
    return add_phase_estimation(builder, station, bundle.phase_model, period, rate)


def _add_sensed_state(builder, station, bundle: TaskBundle, period: float, rate: float,
                      sensor_seed: int):
    return add_sensed_phase_estimation(builder, station, bundle.phase_model, period, rate,
                                       SensorModel(bundle.noise_scale),
                                       noise_seed=int(sensor_seed))


#: the diagram's source of each state of :data:`models.sequencing.STATE_SPACES`: how to add the
#: state system with its phase estimator, and the state system's output ports for the state an
#: update reads and the state of the latest update (from the Context)
STATE_SOURCES = {
    "phase": (_add_phase_state, ("phase.state", "phase.state_sampled")),
    "sensed": (_add_sensed_state, ("phase.sensed", "phase.sensed_sampled")),
}


def add_bundle_estimation(builder: DiagramBuilder, station, bundle: TaskBundle,
                          scenario: Scenario, sensor_seed: int = 0):
    """Add the state the bundle was learned on and its phase estimator, fed by ``station``.

    The state system comes from :data:`STATE_SOURCES`: ``bundle.state == "phase"``, a
    :class:`systems.phase.PhaseStateFeatures`; ``"sensed"``, a
    :class:`systems.phase.SensedPhaseState` with the bundle's noise scale and seed
    ``sensor_seed``.

    Returns
    -------
    state : LeafSystem
    estimator : PhaseEstimator
        Its ``action`` input is not connected.
    ports : dict of str to OutputPort
        ``state`` (the state the estimator reads at an update) and ``sampled`` (the state of the
        latest update, from the Context).
    """
    if bundle.state not in STATE_SOURCES:
        raise ValueError(f"bundle.state must be one of {sorted(STATE_SOURCES)}, got "
                         f"{bundle.state!r}")
    add, names = STATE_SOURCES[bundle.state]
    state, estimator = add(builder, station, bundle, scenario.control_period,
                           scenario.vibration.rate_hz, sensor_seed)
    return state, estimator, {"state": state.GetOutputPort(names[0]),
                              "sampled": state.GetOutputPort(names[1])}


def build_task_loop(bundle: TaskBundle, task: str, scenario: Scenario, meshcat=None,
                    sensor_seed: int = 0):
    """Wire the closed loop for ``task`` around a station of ``scenario``.

    ``sensor_seed`` seeds the sensor models of a bundle learned on the sensed state.

    Returns
    -------
    diagram : Diagram
        Named ``task_loop.<task>``.
    systems : dict of str to System
        ``station``, ``sequencer``, ``source``, ``estimator``, ``features``.
    loggers : dict of str to VectorLogSink
    """
    if task not in bundle.policies:
        raise ValueError(f"the bundle has no policy for task {task!r}; it has "
                         f"{sorted(bundle.policies)}")
    period = scenario.control_period
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, meshcat=meshcat))
    features, estimator, state_ports = add_bundle_estimation(builder, station, bundle, scenario,
                                                             sensor_seed)
    cols = [int(c) for c in bundle.settings["planning_columns"]]
    n_state = len(state_space(bundle.state).names)
    select = builder.AddSystem(MatrixGain(_selection(cols, n_state)))
    select.set_name("planning_features")
    builder.Connect(state_ports["state"], select.get_input_port())
    sequencer = builder.AddSystem(NpdpSequencer(
        bundle.policies[task], n_features=len(cols), n_phases=bundle.phase_model.n_phases,
        period=period, settle_time=float(bundle.settings["settle_time"]),
        name=f"npdp_sequencer.{task}"))
    source, action = add_primitive_player(builder, station, bundle, estimator, period)
    builder.Connect(select.get_output_port(), sequencer.GetInputPort("features"))
    builder.Connect(estimator.GetOutputPort("phase.belief"),
                    sequencer.GetInputPort("phase.belief"))
    builder.Connect(source.GetOutputPort("primitive.done"),
                    sequencer.GetInputPort("primitive.done"))
    for port in ("primitive.index", "primitive.trigger"):
        builder.Connect(sequencer.GetOutputPort(port), source.GetInputPort(port))
    ports = {"box_pose": station.GetOutputPort("box.pose"),
             "phase.state": state_ports["sampled"],
             "phase.action": action.get_output_port(),
             "phase.belief": estimator.GetOutputPort("phase.belief"),
             "phase.most_likely": estimator.GetOutputPort("phase.most_likely"),
             "primitive.index": sequencer.GetOutputPort("primitive.index"),
             **{f"contact.{p}": station.GetOutputPort(f"contact.{p}") for p in CONTACT_PAIRS}}
    loggers = {}
    for name, port in ports.items():
        loggers[name] = LogVectorOutput(port, builder, period)
        loggers[name].set_name(f"log.{name}")
    diagram = builder.Build()
    diagram.set_name(f"task_loop.{task}")
    systems = {"station": station, "sequencer": sequencer, "source": source,
               "estimator": estimator, "features": features}
    return diagram, systems, loggers


def _first_hand(phase: np.ndarray) -> str:
    touched = phase[(phase == 1) | (phase == 2) | (phase == 3)]
    if len(touched) == 0:
        return "none"
    return {1: "left", 2: "right", 3: "both"}[int(touched[0])]


def _success(task: str, lift: np.ndarray, box_y: np.ndarray, phase: np.ndarray,
             t: np.ndarray) -> bool:
    if task == "lift":  # >= 5 cm and still held (both hands, off the table) at the end
        last = t >= t[-1] - 0.5
        return bool(np.all(lift[last] >= 0.05) and phase[-1] == 4)
    return bool(box_y[-1] - box_y[0] >= 0.08 and lift.max() <= 0.02)


def run_trial(bundle: TaskBundle, config: TrialConfig, meshcat=None,
              record: bool = False) -> TrialResult:
    """Run one trial of ``config.task`` in the closed loop and score it.

    Parameters
    ----------
    bundle : TaskBundle
    config : TrialConfig
    meshcat : Meshcat, optional
        With ``record``, the trial is recorded for a replay.
    record : bool

    Returns
    -------
    TrialResult
    """
    scenario = trial_scenario(config)
    diagram, systems, loggers = build_task_loop(bundle, config.task, scenario, meshcat,
                                                sensor_seed=config.sensor_seed)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    context = simulator.get_mutable_context()
    sequencer = systems["sequencer"]
    seq_context = sequencer.GetMyContextFromRoot(context)
    if meshcat is not None and record:
        meshcat.StartRecording()
    simulator.Initialize()
    finished_at = None
    # the loop allocates many small arrays and no reference cycles: Python's cyclic collector
    # would only scan the diagram's objects over and over (~2 % of the loop's CPU time)
    collecting = gc.isenabled()
    gc.disable()
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        while context.get_time() < config.max_time - 1e-9:
            simulator.AdvanceTo(min(context.get_time() + 0.1, config.max_time))
            if finished_at is None and sequencer.get_sequencer_state(seq_context).finished:
                finished_at = context.get_time()
            if finished_at is not None and context.get_time() >= finished_at + config.hold_time:
                break
    finally:
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        if collecting:
            gc.enable()
    if meshcat is not None and record:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    logs = {k: lg.FindLog(context) for k, lg in loggers.items()}
    t = logs["box_pose"].sample_times()
    arrays = {k: lg.data().T for k, lg in logs.items()}
    arrays["t"] = t
    arrays["phase.most_likely"] = arrays["phase.most_likely"][:, 0].astype(np.int64)
    index = arrays.pop("primitive.index")[:, 0].astype(np.int64)
    arrays["primitive.index"] = index
    arrays["phase"] = ground_truth_phase(*(arrays[f"contact.{p}"] for p in CONTACT_PAIRS))
    names = bundle.primitive_names()
    changes = np.flatnonzero(np.diff(np.concatenate([[-1], index])) != 0)
    chosen = [names[index[i]] for i in changes if index[i] >= 0]
    box = arrays["box_pose"]
    lift = box[:, 2] - box[0, 2]
    roles = np.array([GROUND_TRUTH_ROLES.get(n, -1) for n in bundle.phase_names])
    # the belief logged at t_k is the estimate after sample k - 1 (docs/ports.md)
    estimate = roles[arrays["phase.most_likely"][FIRST_SAMPLE + 1:]]
    truth = arrays["phase"][FIRST_SAMPLE:-1]
    agreement = float(np.mean(estimate == truth)) if len(truth) else 0.0
    meta = {
        "success": _success(config.task, lift, box[:, 1], arrays["phase"], t),
        "first_hand": _first_hand(arrays["phase"]),
        "box_start": [float(v) for v in box[0, :3]],
        "box_final": [float(v) for v in box[-1, :3]],
        "lift": float(lift[-1]),
        "max_height": float(lift.max()),
        "trial_time": float(t[-1]),
        "finished": finished_at is not None,
        "phase_agreement": agreement,
        "real_time_factor": float(t[-1] / wall) if wall > 0 else float("inf"),
        # simulated s per CPU s of this process: what the loop costs, whatever else runs
        "cpu_real_time_factor": float(t[-1] / cpu) if cpu > 0 else float("inf"),
    }
    return TrialResult(config, arrays, chosen, meta)
