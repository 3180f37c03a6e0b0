"""Play commands (hand-pose way-points, grips) through a station and log its outputs.

The one helper behind the scripted demonstrations (:mod:`diagrams.bimanual`) and the
station-recording tests: each commanded input port of the station gets a ``TrajectorySource`` (a
``PiecewisePolynomial``) or a ``ConstantVectorSource`` (a vector), each logged output port a C++
``VectorLogSink``, and one ``Simulator`` runs the whole diagram.
"""

from __future__ import annotations

import dataclasses as dc
import time
from collections.abc import Callable, Mapping

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

__all__ = ["Playback", "play_through_station"]


@dc.dataclass
class Playback:
    """What :func:`play_through_station` logged.

    Attributes
    ----------
    times : dict of str to ndarray, shape (T,)
        Sample times of each logged port (s).
    data : dict of str to ndarray, shape (T, n)
        Logged values of each port, one row per sample.
    context : Context
        The diagram's context at the end (e.g. to evaluate more outputs).
    diagram : Diagram
        The diagram that ran (named ``name``); the station is its subsystem.
    wall_s, cpu_s : float
        Wall and process CPU time of the simulation alone (s).
    """

    times: dict[str, np.ndarray]
    data: dict[str, np.ndarray]
    context: Context
    diagram: Diagram
    wall_s: float
    cpu_s: float


def play_through_station(
    station: Diagram,
    commands: Mapping[str, PiecewisePolynomial | np.ndarray | list],
    logged: Mapping[str, float],
    duration: float,
    meshcat=None,
    record: bool = False,
    add_systems: Callable[[DiagramBuilder, Diagram], Mapping[str, OutputPort]] | None = None,
    added_period: float | None = None,
    name: str = "playback",
    simulator_config: SimulatorConfig | None = None,
) -> Playback:
    """Drive ``station``'s input ports with ``commands`` and log ``logged`` outputs.

    Parameters
    ----------
    station : Diagram
        A station from ``diagrams.station.make_station`` (not yet added to a builder).
    commands : mapping of str to PiecewisePolynomial or array_like
        Input port name (e.g. ``"left_hand.pose_desired"``) -> its trajectory, or a constant
        vector. Unconnected inputs hold the station's initial posture.
    logged : mapping of str to float
        Output port name -> logging period (s).
    duration : float
        Simulated time (s), > 0.
    meshcat : Meshcat, optional
        With ``record``, the run is recorded and published as a Meshcat animation.
    record : bool
        Record the run in ``meshcat``.
    add_systems : callable, optional
        ``add_systems(builder, station) -> {name: OutputPort}`` adds systems of its own (e.g. an
        estimator reading the station) before the diagram is built; each returned port is
        logged every ``added_period`` s under its name.
    added_period : float, optional
        Logging period of the ports of ``add_systems`` (required with it).
    name : str
        Name of the diagram.
    simulator_config : SimulatorConfig, optional
        Applied to the ``Simulator`` with ``ApplySimulatorConfig``, e.g. the scenario's
        ``simulator_config``; default: Drake's defaults.

    Returns
    -------
    Playback

    Raises
    ------
    ValueError
        Naming an unknown input or output port, or a non-positive ``duration`` or period.

    Examples
    --------
    The left hand of an empty bimanual station held still for 0.1 s, its pose logged at 20 Hz:

    >>> from diagrams.playback import play_through_station
    >>> from diagrams.scenario import load_scenario
    >>> from diagrams.station import make_station
    >>> scenario = load_scenario("bimanual_box")
    >>> scenario.boxes, scenario.contact_pairs, scenario.vibration = [], [], None
    >>> station = make_station(scenario)
    >>> start = station.GetOutputPort("left_hand.pose").Eval(station.CreateDefaultContext())
    >>> run = play_through_station(station, {"left_hand.pose_desired": start},
    ...                            {"left_hand.pose": 0.05}, duration=0.1,
    ...                            simulator_config=scenario.simulator_config)
    >>> run.times["left_hand.pose"], run.data["left_hand.pose"].shape
    (array([0.  , 0.05, 0.1 ]), (3, 7))
    >>> print(f"moved {1e3 * abs(run.data['left_hand.pose'][-1, :3] - start[:3]).max():.1f} mm")
    moved 0.0 mm
    """
    if not duration > 0:
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    builder = DiagramBuilder()
    builder.AddSystem(station)
    for port_name, command in commands.items():
        if not station.HasInputPort(port_name):
            raise ValueError(f"the station has no input port {port_name!r}")
        if isinstance(command, PiecewisePolynomial):
            source = builder.AddSystem(TrajectorySource(command))
        else:
            source = builder.AddSystem(ConstantVectorSource(np.asarray(command, dtype=float)))
        source.set_name(f"command.{port_name}")
        builder.Connect(source.get_output_port(), station.GetInputPort(port_name))
    loggers = {}
    for port_name, period in logged.items():
        if not station.HasOutputPort(port_name):
            raise ValueError(f"the station has no output port {port_name!r}")
        if not period > 0:
            raise ValueError(f"logging period of {port_name!r} must be > 0 s, got {period!r}")
        loggers[port_name] = LogVectorOutput(station.GetOutputPort(port_name), builder, period)
        loggers[port_name].set_name(f"log.{port_name}")
    if add_systems is not None:
        if not (added_period is not None and added_period > 0):
            raise ValueError(f"added_period must be > 0 s with add_systems, got {added_period!r}")
        for port_name, port in add_systems(builder, station).items():
            if port_name in loggers:
                raise ValueError(f"add_systems returned the port name {port_name!r} twice")
            loggers[port_name] = LogVectorOutput(port, builder, added_period)
            loggers[port_name].set_name(f"log.{port_name}")
    diagram = builder.Build()
    diagram.set_name(name)
    simulator = Simulator(diagram)
    if simulator_config is not None:
        ApplySimulatorConfig(simulator_config, simulator)
    if meshcat is not None and record:
        meshcat.StartRecording()
    wall, cpu = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(duration)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    if meshcat is not None and record:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    context = simulator.get_context()
    logs = {key: logger.FindLog(context) for key, logger in loggers.items()}
    return Playback(
        times={key: log.sample_times() for key, log in logs.items()},
        data={key: log.data().T for key, log in logs.items()},
        context=context,
        diagram=diagram,
        wall_s=wall,
        cpu_s=cpu,
    )
