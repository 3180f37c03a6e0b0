"""Touch-only material classification ([1]_) in a Drake diagram.

A stroke in the ``tactile_bench`` station with a :class:`systems.tactile.TactileClassifier` fed
by its ``vibration.window`` output.

The diagram: ``TrajectorySource`` (the stroke's palm poses, :func:`diagrams.tactile.stroke_poses`)
-> station (one plate, the tactile pin, the vibration sensor with the robot's own vibrations *in
the loop*) -> ``TactileClassifier`` -> loggers of ``material.label`` and ``material.scores``.

:func:`surface_plate` rebuilds a data-set surface (:func:`diagrams.tactile.plan_surfaces`) as a
plate, relief seed included, so a learned classifier can be tried on a line of that surface that
was never stroked for learning (:func:`held_out_starts`; :func:`heldout_stroke_dataset` is a small
data set for this, with the protocol's 0.24 m/s motion and 11.2 cm strokes, 0.46 s each, since a
held-out stroke is classified on its own). The robot's own vibration is in the loop:
:func:`motion_vibration` draws the learned data set's motion-tied model (a hum per joint that
follows the simulated joint speed, joint noise, its level rule) for a
:class:`systems.tactile.MotionVibration` fed by the station's arm velocity and added to the
sensor's output (``robot`` argument). :func:`robot_noise` is the earlier approximation (the
station's ``RobotNoise``: one hum line at the data set's mean frequency, white noise), kept for
comparison: with it the held-out strokes' vibration differs from the learned strokes' one.

The classifier sees exactly the segments the learning pipeline cuts from a data-set stroke: its
``period`` defaults to the model's segment hop (``segment_duration - overlap``) and, with the
sensor window one segment long (the bench's ``window_s``), each decision adds the word of one
segment to the stroke's counts; its first decision comes when the window holds the first
``window_s`` of the constant-speed part, i.e. the data set's first segment (``offset``), and its
last when the window holds the data set's last segment. :func:`stroke_signal` cuts the logged
``vibration.signal`` as the data set cuts its strokes, so the accumulated counts can be checked
against the model's ``word_counts`` of that signal (they are equal).

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Section 6.4.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial
from tqdm import tqdm

from diagrams.scenario import PlateConfig, Scenario, load_scenario
from diagrams.station import make_station
from diagrams.tactile._dataset_plan import DatasetConfig, region_starts
from diagrams.tactile._robot_vibration import FADE_SPEED
from diagrams.tactile._stroke import StrokeConfig, pin_offset, stroke_poses, stroke_scenario
from models.tactile import MaterialClassifier
from systems.tactile import MotionVibration, TactileClassifier

__all__ = [
    "ClassifiedStroke",
    "build_classified_stroke",
    "classify_held_out_lines",
    "dataset_stroke",
    "held_out_starts",
    "heldout_stroke_dataset",
    "motion_vibration",
    "robot_noise",
    "run_classified_stroke",
    "stroke_signal",
    "surface_plate",
]


@dc.dataclass
class ClassifiedStroke:
    """Result of one classified stroke (:func:`run_classified_stroke`).

    Attributes
    ----------
    t : ndarray, shape (K,)
        Times of the logged decisions (s).
    labels : ndarray of int, shape (K,)
        The ``material.label`` index at each (-1: no decision yet).
    scores : ndarray, shape (K, n_classes)
        The ``material.scores`` at each.
    label : int
        The final (accumulated) decision, an index into the model's ``classes_``.
    material : int
        That class (-1 without a decision).
    wall_time, build_time : float
        Wall-clock time of the simulation and of building the diagram (s).
    t_signal, signal : ndarray, shape (S,)
        The station's ``vibration.signal`` logged at the sensor rate (to compare the features the
        classifier accumulated with those of the logged stroke).
    counts : ndarray, shape (n_words,)
        The word counts the classifier accumulated over the stroke.
    """

    t: np.ndarray
    labels: np.ndarray
    scores: np.ndarray
    label: int
    material: int
    wall_time: float
    build_time: float
    t_signal: np.ndarray
    signal: np.ndarray
    counts: np.ndarray


def heldout_stroke_dataset(n_passes: int = 3, processes: int = 2,
                           materials: tuple[str, ...] | None = None,
                           second_instances: tuple[str, ...] | None = None) -> DatasetConfig:
    """A small data set to learn from before classifying held-out strokes in a diagram.

    The small preset's 4 materials and 6 surfaces, 3 regions per surface 7 mm apart (leaving 2
    held-out lines between them, :func:`held_out_starts`), each of ``n_passes`` parallel passes
    0.6 mm apart, with the data-set protocol's motion (``diagrams.tactile`` plan, rule 1: 0.24 m/s,
    so the reliefs' fundamentals land at 24-160 Hz, inside what 50 ms segments resolve; rule 2: 1 N
    preload; a 20 ms speed ramp). Rule for the length: a held-out stroke is classified on its
    own, so every stroke keeps ~0.5 s of constant speed (what a stroke gave the classifier
    before, about two of the full data set's 0.22 s passes), on the longest plate the bench's
    100k-triangle collision mesh allows at the 0.25 mm grid with 3 regions across: 11.2 cm
    strokes (0.46 s kept) on 12 x 2.5 cm plates (images 17.5 mm wide, to fit in the plate).

    Parameters
    ----------
    n_passes : int
        Passes per learned region.
    processes : int
        Worker processes of :func:`diagrams.tactile.build_dataset` (does not change the data).
    materials, second_instances : tuple of str, optional
        Other materials (names in ``DATASET_MATERIALS``) and second instances than the small
        preset's (e.g. all 17 materials, no second instances).

    Returns
    -------
    DatasetConfig

    Examples
    --------
    >>> from diagrams.tactile import heldout_stroke_dataset, held_out_starts
    >>> config = heldout_stroke_dataset(n_passes=1)
    >>> config.materials, config.n_regions, config.stroke_length, config.n_stroke_samples
    (('ridges_2mm', 'studs', 'sandpaper_coarse', 'mosaic'), 3, 0.112, 2283)
    >>> config.stroke_speed, config.press_depth
    (0.24, 0.002)
    >>> [round(y, 4) for _, y in held_out_starts(config)]  # held-out lines (plate frame, m)
    [-0.0035, 0.0035]
    """
    full = DatasetConfig()
    small = DatasetConfig.small(seed=0, processes=processes)
    if materials is not None:
        small = dc.replace(small, materials=tuple(materials),
                           second_instances=tuple(second_instances or ()))
    elif second_instances is not None:
        small = dc.replace(small, second_instances=tuple(second_instances))
    return dc.replace(small, stroke_length=0.112,
                      stroke_speed=full.stroke_speed, press_depth=full.press_depth,
                      press_time=full.press_time, settle_time=full.settle_time,
                      accel_time=full.accel_time, plate_size=(0.12, 0.025),
                      image_view_size=0.0175, n_regions=3, n_passes=n_passes)


def surface_plate(config, surface: dict, xyz: tuple[float, float, float] | None = None
                  ) -> PlateConfig:
    """The plate ``"surface"`` of a planned data-set surface.

    Same relief, size and resolution as the strokes of :func:`diagrams.tactile.simulate_surface`;
    ``xyz`` (m) defaults to the bench's first plate position.
    """
    if xyz is None:
        xyz = load_scenario("tactile_bench").plates[0].xyz
    return PlateConfig(
        name="surface", kind=surface["kind"], params=dict(surface["params"]),
        seed=surface["relief_seed"], size=list(config.plate_size), xyz=list(xyz),
        resolution=config.plate_resolution,
    )


def held_out_starts(config) -> list[tuple[float, float]]:
    """Stroke starts (plate frame, m) on the ``n_regions - 1`` lines between the learned ones.

    Each line is ``region_spacing / 2`` from the nearest learned line, so (for a spacing of at
    least 2 pin diameters) the pin never touches a learned track.
    """
    ys = np.array([y for _, y in region_starts(config)])
    mids = 0.5 * (ys[:-1] + ys[1:])
    return [(-0.5 * config.stroke_length, float(y)) for y in mids]


def dataset_stroke(config, start: tuple[float, float]) -> StrokeConfig:
    """The data set's task-space motion (``DatasetConfig`` stroke parameters) from ``start``."""
    return StrokeConfig(
        plate="surface", start=tuple(start), angle_deg=0.0, length=config.stroke_length,
        speed=config.stroke_speed, press_depth=config.press_depth, press_time=config.press_time,
        settle_time=config.settle_time, lift_time=0.0, approach_height=config.approach_height,
        accel_time=config.accel_time,
    )


def robot_noise(config, rng: np.random.Generator, meta: dict) -> dict:
    """In-loop robot vibrations of one stroke with the learned data set's statistics.

    Parameters
    ----------
    config : DatasetConfig
        The learned data set's config (spreads, ``hum_harmonics``, ``hum_power_share``).
    rng : numpy.random.Generator
        Draws this stroke's hum fundamental (the data set's mean x U(0.98, 1.02)), hum level
        (x U(1 -+ ``hum_level_spread``)), joint-noise level (log-normal, ``joint_noise_spread``)
        and noise seed.
    meta : dict
        The learned data set's metadata (:func:`diagrams.tactile.load_tactile_dataset`): its
        level rule (``robot_level_rule``) and its passes' hum fundamentals.

    Returns
    -------
    dict
        ``VibrationConfig`` fields: ``robot_hum_hz``, ``robot_hum_amplitudes`` (N),
        ``robot_broadband_std`` (N) and ``noise_seed``: the hum's rms is the level rule's hum
        share of the median texture rms, the white noise's rms at the sensor output its joint
        noise share.
    """
    from systems.tactile import simulate_sensor

    rule = meta["robot_level_rule"]
    hz = np.mean([q["hum_hz_mean"] for s in meta["strokes"] for q in s["passes"]])
    tex = rule["texture_rms_median"]
    share = rule["hum_power_share"]
    harmonics = np.asarray(config.hum_harmonics, float)
    hum_rms = np.sqrt(share) * tex * rng.uniform(1 - config.hum_level_spread,
                                                 1 + config.hum_level_spread)
    amps = harmonics * hum_rms * np.sqrt(2.0 / np.sum(harmonics**2))
    impulse = np.zeros(5000)
    impulse[0] = 1.0
    white_gain = np.sqrt(np.sum(simulate_sensor(impulse, 2e-4) ** 2))  # output rms per input std
    noise_rms = np.sqrt(1 - share) * tex * np.exp(config.joint_noise_spread * rng.standard_normal())
    return {
        "robot_hum_hz": float(hz * rng.uniform(0.98, 1.02)),
        "robot_hum_amplitudes": [float(a) for a in amps],
        "robot_broadband_std": float(noise_rms / white_gain),
        "noise_seed": int(rng.integers(0, 2**31)),
    }


def motion_vibration(config, rng: np.random.Generator, meta: dict, n_joints: int = 7) -> dict:
    """The learned data set's motion-tied robot vibration for one in-loop stroke.

    The keyword arguments of :class:`systems.tactile.MotionVibration` (after ``n_joints``,
    ``rate_hz`` and ``window_seconds``): the model of :func:`diagrams.tactile.robot_vibration`
    (hum per joint at ``hum_hz_per_rad_s`` x its speed with ``hum_harmonics``, joint noise
    proportional to the summed joint speed), its phases and this stroke's levels drawn with
    ``rng`` as the data set draws them per pass (hum x U(1 -+ ``hum_level_spread``), noise x a
    log-normal factor of spread ``joint_noise_spread``), scaled by the learned data set's level
    rule (``meta["robot_level_rule"]``: ``hum_scale``, ``noise_scale``). Unlike
    :func:`robot_noise` (one hum line at the data set's mean frequency) it follows the stroke's
    simulated joint speeds, as the learned strokes' vibration does, with the same fade-in speed
    (``fade_speed``: :data:`diagrams.tactile._robot_vibration.FADE_SPEED`).

    Parameters
    ----------
    config : DatasetConfig
        The learned data set's config.
    rng : numpy.random.Generator
        Draws the phases, the levels and the white sequence's seed.
    meta : dict
        The learned data set's metadata (:func:`diagrams.tactile.load_tactile_dataset`).
    n_joints : int
        The arm's joints.

    Returns
    -------
    dict
    """
    rule = meta["robot_level_rule"]
    start = rng.uniform(0, 2 * np.pi, n_joints)
    psi = np.array([rng.uniform(0, 2 * np.pi, n_joints) for _ in config.hum_harmonics])
    hum_level = float(rng.uniform(1 - config.hum_level_spread, 1 + config.hum_level_spread))
    noise_level = float(np.exp(config.joint_noise_spread * rng.standard_normal()))
    return {"n_joints": int(n_joints), "hz_per_rad_s": float(config.hum_hz_per_rad_s),
            "harmonics": tuple(float(a) for a in config.hum_harmonics),
            "start_phases": start, "harmonic_phases": psi,
            "hum_amplitude": float(rule["hum_scale"]) * hum_level,
            "noise_amplitude": float(rule["noise_scale"]) * noise_level,
            "seed": int(rng.integers(0, 2**31)), "fade_speed": FADE_SPEED}


def build_classified_stroke(
    stroke: StrokeConfig, plate: PlateConfig, model, noise: dict | None = None,
    scenario: Scenario | str = "tactile_bench", offset: float | None = None,
    accumulate: bool = True, period: float | None = None, robot: dict | None = None,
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
        Time (s) of the first classification; default: when the window holds the first
        ``window_s`` of the constant-speed part (the data set's first samples), placed half a
        sensor sample before the sensor's update so that float rounding cannot shift it.
    period : float, optional
        Seconds between classifications; default the model's segment hop
        (``segment_duration - overlap``): with a one-segment window (the bench's) the classifier
        then accumulates exactly the learning pipeline's segments (a longer window would count
        each segment several times).
    robot : dict, optional
        Keyword arguments of :class:`systems.tactile.MotionVibration` (see
        :func:`motion_vibration`) without ``rate_hz`` / ``window_seconds``: the motion-tied robot
        vibration, fed by the station's arm velocity, added to the sensor's signal and window
        (the sensor is linear: the same as at its input). The classifier and the signal logger
        see the sum.

    Returns
    -------
    diagram, classifier, label_logger, scores_logger, signal_logger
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
    if not isinstance(model, MaterialClassifier):
        model = MaterialClassifier.load(model)
    if offset is None:
        # the logged sample at time t is the sensor's output before its update at t, which is
        # what a classifier event at t sees too: the window at t2 + window - 1.5 / rate ends
        # with the sample logged at t2 + window - 1 / rate, the data set's samples start at t2
        offset = stroke.stroke_window[0] + v.window_s - 1.5 / v.rate_hz
    if period is None:
        period = model.bag_.segment_duration - model.bag_.overlap
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(sc))
    t, poses = stroke_poses(stroke, plate, pin_offset(sc.arms[0].hand_model), sc.control_period)
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, poses.T)))
    source.set_name("stroke")
    builder.Connect(source.get_output_port(),
                    station.GetInputPort(f"{sc.arms[0].hand_name}.pose_desired"))
    classifier = builder.AddSystem(TactileClassifier(
        model, window_size=window, period=period, offset=offset,
        accumulate=accumulate))
    window_port = station.GetOutputPort("vibration.window")
    signal_port = station.GetOutputPort("vibration.signal")
    if robot is not None:
        vib = builder.AddSystem(MotionVibration(rate_hz=v.rate_hz, window_seconds=v.window_s,
                                                **robot))
        builder.Connect(station.GetOutputPort(f"{sc.arms[0].name}.velocity"),
                        vib.GetInputPort("arm.velocity"))
        adders = []
        for port, name in ((window_port, "robot.window"), (signal_port, "robot.signal")):
            add = builder.AddSystem(Adder(2, port.size()))
            builder.Connect(port, add.get_input_port(0))
            builder.Connect(vib.GetOutputPort(name), add.get_input_port(1))
            adders.append(add.get_output_port())
        window_port, signal_port = adders
    builder.Connect(window_port, classifier.GetInputPort("vibration.window"))
    # the label and scores every window_s (for plots); the signal at the sensor rate
    labels = LogVectorOutput(classifier.GetOutputPort("material.label"), builder, v.window_s)
    scores = LogVectorOutput(classifier.GetOutputPort("material.scores"), builder, v.window_s)
    signal = LogVectorOutput(signal_port, builder, 1.0 / v.rate_hz)
    labels.set_name("label_logger")
    scores.set_name("scores_logger")
    signal.set_name("signal_logger")
    diagram = builder.Build()
    diagram.set_name("tactile_classification")
    return diagram, classifier, labels, scores, signal


def run_classified_stroke(
    stroke: StrokeConfig, plate: PlateConfig, model, noise: dict | None = None,
    scenario: Scenario | str = "tactile_bench", offset: float | None = None,
    accumulate: bool = True, period: float | None = None, robot: dict | None = None,
) -> ClassifiedStroke:
    """Build (:func:`build_classified_stroke`) and simulate one stroke to its end.

    The parameters are those of :func:`build_classified_stroke`; the scenario's
    ``simulator_config`` is applied to the ``Simulator``. The final decision is the classifier's
    state after the last window of the constant-speed part.

    Returns
    -------
    ClassifiedStroke
    """
    wall = time.perf_counter()
    diagram, classifier, labels, scores, signal = build_classified_stroke(
        stroke, plate, model, noise, scenario, offset, accumulate, period, robot)
    build = time.perf_counter() - wall
    simulator = Simulator(diagram)
    base = load_scenario(scenario) if isinstance(scenario, str) else scenario
    ApplySimulatorConfig(base.simulator_config, simulator)
    context = simulator.get_context()
    # 1 ms past the end, so that the decision at the stroke's end time is taken
    wall = time.perf_counter()
    simulator.AdvanceTo(stroke.stroke_window[1] + 1e-3)
    wall = time.perf_counter() - wall
    llog, slog, vlog = labels.FindLog(context), scores.FindLog(context), signal.FindLog(context)
    cctx = classifier.GetMyContextFromRoot(context)
    final = int(classifier.GetOutputPort("material.label").Eval(cctx)[0])
    return ClassifiedStroke(
        t=llog.sample_times(), labels=llog.data()[0].astype(int), scores=slog.data().T,
        label=final, material=int(classifier.classes[final]) if final >= 0 else -1,
        wall_time=wall, build_time=build, t_signal=vlog.sample_times(), signal=vlog.data()[0],
        counts=classifier.word_counts(cctx),
    )


def classify_held_out_lines(config, meta: dict, model, robot_seed: int = 61,
                            progress: bool = False) -> list[tuple[dict, tuple, ClassifiedStroke]]:
    """Every surface of a learned data set stroked on its held-out lines, each in a new diagram.

    The surfaces of ``meta`` in order, on the lines of :func:`held_out_starts` in order, each
    run by :func:`run_classified_stroke` with the learned data set's motion-tied robot vibration
    in the loop (:func:`motion_vibration`, all drawn from one generator seeded ``robot_seed``).

    Parameters
    ----------
    config : DatasetConfig
        The learned data set's config (e.g. :func:`heldout_stroke_dataset`).
    meta : dict
        Its metadata (:func:`diagrams.tactile.load_tactile_dataset`).
    model : MaterialClassifier or str or Path
        The learned classifier, or the path of its saved file.
    robot_seed : int
        Seed of the robot-vibration draws.
    progress : bool
        A ``tqdm`` bar over the strokes.

    Returns
    -------
    list of (surface, start, ClassifiedStroke)
        ``surface`` a ``meta["surfaces"]`` entry, ``start`` the line's start (plate frame, m).
    """
    lines = held_out_starts(config)
    rng = np.random.default_rng(robot_seed)
    out = []
    with tqdm(total=len(meta["surfaces"]) * len(lines), desc="held-out strokes (in diagram)",
              disable=not progress) as bar:
        for surface in meta["surfaces"]:
            plate = surface_plate(config, surface)
            for start in lines:
                result = run_classified_stroke(dataset_stroke(config, start), plate, model,
                                               robot=motion_vibration(config, rng, meta))
                out.append((surface, start, result))
                bar.update()
    return out


def stroke_signal(result: ClassifiedStroke, stroke: StrokeConfig, n_samples: int) -> np.ndarray:
    """The logged ``vibration.signal`` of a classified stroke, cut as the data set cuts strokes.

    As :func:`diagrams.tactile.simulate_surface` does: ``n_samples`` (the config's
    ``n_stroke_samples``) from the first sample logged at or after the start of the
    constant-speed part.

    Returns
    -------
    ndarray, shape (n_samples,)

    Raises
    ------
    ValueError
        When fewer than ``n_samples`` samples were logged from that start.
    """
    first = int(np.searchsorted(result.t_signal, stroke.stroke_window[0] - 1e-9))
    out = result.signal[first:first + int(n_samples)]
    if len(out) != int(n_samples):
        raise ValueError(f"n_samples must be <= {len(out)} (samples logged from the stroke's "
                         f"start), got {n_samples}")
    return out
