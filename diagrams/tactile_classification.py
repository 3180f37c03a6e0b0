"""Touch-only material classification in a Drake diagram: a stroke in the ``tactile_bench``
station with a :class:`systems.tactile_classifier.TactileClassifier` fed by its
``vibration.window`` output (issue 6 acceptance, "in a diagram").

The diagram: ``TrajectorySource`` (the stroke's palm poses, ``diagrams.tactile_stroke``'s
motion) -> station (one plate, the tactile pin, the ``VibrationSensor`` with the robot's own
vibrations *in the loop*) -> ``TactileClassifier`` -> loggers of ``material.label`` and
``material.scores``.

:func:`surface_plate` rebuilds a data-set surface (``diagrams.tactile_dataset.plan_surfaces``)
as a plate, relief seed included, so a learned classifier can be tried on a line of that surface
that was never stroked for learning (:func:`held_out_starts`). :func:`robot_noise` draws the
robot's vibrations from the data set's distribution (hum fundamental, levels, broadband), which
here reach the signal through the station's ``RobotNoise`` instead of being added offline.

The classifier runs with ``period`` = the sensor window (consecutive windows do not overlap; or
a shorter period for overlapping windows, as the model's segments overlap) and accumulates the
stroke's word counts; its first decision is one window after the constant-speed
part starts (``offset``), so every window it sees is a stroke window, as in learning.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from diagrams.scenario import PlateConfig, Scenario, load_scenario
from diagrams.station import make_station
from diagrams.tactile_stroke import StrokeConfig, pin_offset, stroke_poses, stroke_scenario
from systems.tactile_classifier import TactileClassifier

__all__ = [
    "ClassifiedStroke",
    "build_classified_stroke",
    "dataset_stroke",
    "held_out_starts",
    "robot_noise",
    "run_classified_stroke",
    "surface_plate",
]


@dc.dataclass
class ClassifiedStroke:
    """Result of one classified stroke: ``t`` (K,) decision times (s), ``labels`` (K,) the
    ``material.label`` index at each, ``scores`` (K, n_classes); ``label`` the final
    (accumulated) decision as an index into the model's ``classes_`` and ``material`` that class;
    ``wall_time`` (s) of the simulation and ``build_time`` (s) of the diagram."""

    t: np.ndarray
    labels: np.ndarray
    scores: np.ndarray
    label: int
    material: int
    wall_time: float
    build_time: float


def surface_plate(config, surface: dict, xyz: tuple[float, float, float] | None = None
                  ) -> PlateConfig:
    """The plate ``"surface"`` of a planned data-set surface (same relief, size and resolution
    as ``diagrams.tactile_dataset.simulate_surface`` strokes; ``xyz`` default: the bench's first
    plate position)."""
    if xyz is None:
        xyz = load_scenario("tactile_bench").plates[0].xyz
    return PlateConfig(
        name="surface", kind=surface["kind"], params=dict(surface["params"]),
        seed=surface["relief_seed"], size=list(config.plate_size), xyz=list(xyz),
        resolution=config.plate_resolution,
    )


def held_out_starts(config) -> list[tuple[float, float]]:
    """Stroke starts (plate frame, m) on lines halfway between the data set's regions: each is
    ``region_spacing / 2`` from the nearest learned line, so (for spacing >= 2 pin diameters) the
    pin never touches a learned track. ``n_regions - 1`` lines."""
    ys = (np.arange(config.n_regions) - 0.5 * (config.n_regions - 1)) * config.region_spacing
    mids = 0.5 * (ys[:-1] + ys[1:])
    return [(-0.5 * config.stroke_length, float(y)) for y in mids]


def dataset_stroke(config, start: tuple[float, float]) -> StrokeConfig:
    """The data set's task-space motion (``DatasetConfig`` stroke parameters) from ``start``."""
    return StrokeConfig(
        plate="surface", start=tuple(start), angle_deg=0.0, length=config.stroke_length,
        speed=config.stroke_speed, press_depth=config.press_depth, press_time=config.press_time,
        settle_time=config.settle_time, lift_time=0.0, approach_height=config.approach_height,
    )


def robot_noise(config, rng: np.random.Generator) -> dict:
    """The robot's vibrations of one stroke drawn as the data set draws them: ``robot_hum_hz``,
    ``robot_hum_amplitudes`` (N), ``robot_broadband_std`` (N), ``noise_seed`` (``VibrationConfig``
    fields)."""
    scale = rng.uniform(*config.noise_scale_range)
    return {
        "robot_hum_hz": float(rng.uniform(*config.hum_hz_range)),
        "robot_hum_amplitudes": [float(scale * a) for a in config.hum_amplitudes],
        "robot_broadband_std": float(config.broadband_std * rng.uniform(*config.noise_scale_range)),
        "noise_seed": int(rng.integers(0, 2**31)),
    }


def build_classified_stroke(
    stroke: StrokeConfig, plate: PlateConfig, model, noise: dict | None = None,
    scenario: Scenario | str = "tactile_bench", offset: float | None = None,
    accumulate: bool = True, period: float | None = None,
):
    """The diagram station + stroke source + ``TactileClassifier`` + label/score loggers.

    Parameters
    ----------
    stroke : StrokeConfig
        The motion (``stroke.plate`` must be ``plate.name``).
    plate : PlateConfig
        The only plate on the bench.
    model : MaterialClassifier or path
        The learned classifier (npz of ``MaterialClassifier.save``).
    noise : dict, optional
        ``VibrationConfig`` fields of the robot's vibrations (see :func:`robot_noise`); default:
        the bench's.
    offset : float, optional
        Time (s) of the first classification; default one window after the constant-speed part
        starts.
    period : float, optional
        Seconds between classifications; default the sensor window (windows do not overlap). A
        shorter period accumulates overlapping windows: ``window - period`` is then the segment
        overlap the model learned with (e.g. 5 ms for a model fitted with ``overlap=0.045``).

    Returns
    -------
    diagram, classifier, label_logger, scores_logger
    """
    base = load_scenario(scenario) if isinstance(scenario, str) else dc.replace(scenario)
    if base.vibration is None:
        raise ValueError("scenario must have a vibration sensor (scenario.vibration)")
    if stroke.plate != plate.name:
        raise ValueError(f"stroke.plate ({stroke.plate!r}) must be plate.name ({plate.name!r})")
    base.plates = [plate]
    base.contact_pairs = []
    base.vibration = dc.replace(base.vibration, **(noise or {}))
    sc = stroke_scenario(stroke, base)
    v = sc.vibration
    window = int(round(v.window_s * v.rate_hz))
    if offset is None:
        offset = stroke.stroke_window[0] + v.window_s
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(sc))
    t, poses = stroke_poses(stroke, plate, pin_offset(sc.arms[0].hand_model), sc.control_period)
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, poses.T)))
    source.set_name("stroke")
    builder.Connect(source.get_output_port(),
                    station.GetInputPort(f"{sc.arms[0].hand_name}.pose_desired"))
    classifier = builder.AddSystem(TactileClassifier(
        model, window_size=window, period=period or v.window_s, offset=offset,
        accumulate=accumulate))
    builder.Connect(station.GetOutputPort("vibration.window"),
                    classifier.GetInputPort("vibration.window"))
    # sampled half a window after each decision: the decision made at that event
    labels = LogVectorOutput(classifier.GetOutputPort("material.label"), builder, v.window_s)
    scores = LogVectorOutput(classifier.GetOutputPort("material.scores"), builder, v.window_s)
    labels.set_name("label_logger")
    scores.set_name("scores_logger")
    diagram = builder.Build()
    diagram.set_name("tactile_classification")
    return diagram, classifier, labels, scores


def run_classified_stroke(
    stroke: StrokeConfig, plate: PlateConfig, model, noise: dict | None = None,
    scenario: Scenario | str = "tactile_bench", offset: float | None = None,
    accumulate: bool = True, period: float | None = None,
) -> ClassifiedStroke:
    """Build (:func:`build_classified_stroke`) and simulate one stroke to its end; the final
    decision is the classifier's state after the last window of the constant-speed part."""
    wall = time.perf_counter()
    diagram, classifier, labels, scores = build_classified_stroke(
        stroke, plate, model, noise, scenario, offset, accumulate, period)
    build = time.perf_counter() - wall
    simulator = Simulator(diagram)
    context = simulator.get_context()
    # one control period past the end, so the decision at the stroke's end time is taken
    wall = time.perf_counter()
    simulator.AdvanceTo(stroke.stroke_window[1] + 1e-3)
    wall = time.perf_counter() - wall
    llog, slog = labels.FindLog(context), scores.FindLog(context)
    cctx = classifier.GetMyContextFromRoot(context)
    final = int(classifier.GetOutputPort("material.label").Eval(cctx)[0])
    return ClassifiedStroke(
        t=llog.sample_times(), labels=llog.data()[0].astype(int), scores=slog.data().T,
        label=final, material=int(classifier.classes[final]) if final >= 0 else -1,
        wall_time=wall, build_time=build,
    )
