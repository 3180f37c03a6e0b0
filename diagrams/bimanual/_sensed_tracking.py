"""Phase tracking on the SENSED state in the station: a :class:`systems.phase.SensedPhaseState`
and a :class:`systems.phase.PhaseEstimator` running a STARHMM fitted on sensed states.

:func:`fit_sensed_tracking` fits, on logged demonstrations, what runs in the loop: the STARHMM
of ``benchmarks/phase_sensing.py`` (``sensed_model_params()``, initialised from the sensed
contact patterns, never from the ground truth) on the offline sensed states
(:func:`models.phase._sensing.sensed_sequence`), and, as the rule-based baseline, the
:class:`models.phase._threshold_rule.ThresholdPhaseRule` grid-searched on the same training
states and their ground truth. The ground truth of the training demonstrations also names the
learned phases (Hungarian match of the training Viterbi labels): scoring only, nothing in the
loop reads it.

:func:`run_sensed_demonstration` plays a scripted grasp-and-lift
(:func:`diagrams.bimanual.run_demonstration`) with the sensed state and the estimator in the
loop, fed the teacher's commanded palm velocities; :func:`in_loop_labels` and
:func:`in_loop_agreement` score the logged belief against the ground-truth phase of the same
run, and :func:`in_loop_rule_labels` the rule on the same online sensed state.

Timing as :mod:`diagrams.bimanual._phase_tracking`: the sensed state updates at the control
period from t = 0, the estimator from one period later (``FIRST_SAMPLE``); a log at ``t_k`` sees
both before their update at ``t_k``, so row ``k + 1`` of ``phase.belief`` and ``phase.sensed``
is sample ``k``. The updates at ``t_k`` read the station after the plant's step at ``t_k`` (one
plant step (5 ms) fresher than the logged contacts the ground truth is computed from).
"""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder

from diagrams.bimanual._demonstrations import Demonstration, DemonstrationConfig, run_demonstration
from diagrams.bimanual._phase_tracking import connect_teacher_actions
from models.phase import FIRST_SAMPLE, STARHMM, match_phases
from models.phase._sensed_model import sensed_model_params
from models.phase._sensing import SensorModel, sensed_sequence
from models.phase._threshold_rule import ThresholdPhaseRule
from models.validation import check_scalar
from systems.phase import PhaseEstimator, SensedPhaseState

__all__ = [
    "SensedTracking",
    "add_sensed_phase_estimation",
    "fit_sensed_tracking",
    "in_loop_agreement",
    "in_loop_labels",
    "in_loop_rule_labels",
    "run_sensed_demonstration",
]

N_PHASES = 5


@dc.dataclass
class SensedTracking:
    """What :func:`fit_sensed_tracking` learned.

    Attributes
    ----------
    model : STARHMM
        Fitted on the sensed states (22) and action features (12).
    naming : ndarray of int, shape (5,)
        Learned phase -> true phase, matched on the training demonstrations (scoring only).
    rule : ThresholdPhaseRule
        The threshold-and-hysteresis baseline, thresholds chosen on the training ground truth.
    sensors : SensorModel
        The sensor figures the training states were sensed with.
    train_accuracy : float
        Per-step training accuracy of the named Viterbi labels.
    """

    model: STARHMM
    naming: np.ndarray
    rule: ThresholdPhaseRule
    sensors: SensorModel
    train_accuracy: float


def fit_sensed_tracking(
    demos: Sequence[dict], sensors: SensorModel, noise_seed: int = 0, random_state: int = 0,
    max_iter: int = 60,
) -> SensedTracking:
    """Fit the sensed-state STARHMM and the threshold rule on logged demonstrations.

    Parameters
    ----------
    demos : sequence of dict of ndarray
        Demonstrations of :func:`models.phase.load_demonstrations` (with ``phase``: it names
        the learned phases and fits the rule, never the STARHMM).
    sensors : SensorModel
        Sensor figures and ``noise_scale`` of the offline sensed states.
    noise_seed : int
        The sensor noise: ``numpy.random.default_rng([noise_seed, round(10 noise_scale)])``
        draws it for the demonstrations in order (as ``benchmarks/phase_sensing.py``).
    random_state : int
        The STARHMM's seed.
    max_iter : int
        EM iterations (one run; the benchmark's settings otherwise: ``tol=1e-6``,
        ``reg=1e-6``, moves made fewer than ``max(2, n // 5)`` times pruned).

    Returns
    -------
    SensedTracking
    """
    if not isinstance(sensors, SensorModel):
        raise ValueError(f"sensors must be a SensorModel, got {type(sensors).__name__}")
    if len(demos) < 2:
        raise ValueError(f"demos must hold at least 2 demonstrations, got {len(demos)}")
    noise_seed = check_scalar(noise_seed, "noise_seed", kind=int, low=0)
    rng = np.random.default_rng([noise_seed, int(round(10 * sensors.noise_scale))])
    seqs = [sensed_sequence(d, sensors, rng) for d in demos]
    truth = [np.asarray(d["phase"], int)[FIRST_SAMPLE:] for d in demos]
    model = STARHMM(N_PHASES, **sensed_model_params(), n_restarts=1, max_iter=max_iter,
                    tol=1e-6, reg=1e-6, random_state=random_state,
                    min_transition_count=max(2, len(demos) // 5)).fit(seqs)
    labels = np.concatenate([model.predict(s, a) for s, a in seqs])
    true = np.concatenate(truth)
    naming = match_phases(true, labels, N_PHASES, N_PHASES)
    rule = ThresholdPhaseRule().fit([s for s, _ in seqs], truth)
    return SensedTracking(model, naming, rule, sensors,
                          float(np.mean(naming[labels] == true)))


def add_sensed_phase_estimation(
    builder: DiagramBuilder, station: Diagram, model: STARHMM, period: float,
    vibration_rate: float, sensors: SensorModel, noise_seed: int = 0, prefix: str = "phase",
) -> tuple[SensedPhaseState, PhaseEstimator]:
    """Add the sensed state and the estimator, fed by ``station``'s output ports.

    Parameters
    ----------
    builder : DiagramBuilder
        Holds ``station`` (hand-box and box-table contact pairs and a vibration sensor).
    station : Diagram
    model : STARHMM
        Fitted on sensed states (22) and action features (12).
    period : float
        Control period (s).
    vibration_rate : float
        Sample rate of the station's vibration sensor (Hz).
    sensors : SensorModel
    noise_seed : int
        The sensed state's ``seed`` parameter (its biases and white noise).
    prefix : str
        Names: ``<prefix>.sensed_state`` and ``<prefix>.estimator``.

    Returns
    -------
    (SensedPhaseState, PhaseEstimator)
        The estimator's ``action`` input (12) is not connected.
    """
    window = station.GetOutputPort("vibration.window").size()
    rms_samples = max(1, round(period * vibration_rate))
    sensed = builder.AddSystem(SensedPhaseState(period, window, rms_samples, sensors,
                                                seed=noise_seed, name=f"{prefix}.sensed_state"))
    for i in range(sensed.num_input_ports()):  # each input is the station output of its name
        port = sensed.get_input_port(i)
        builder.Connect(station.GetOutputPort(port.get_name()), port)
    estimator = builder.AddSystem(
        PhaseEstimator(model, period, start_time=FIRST_SAMPLE * period,
                       name=f"{prefix}.estimator"))
    builder.Connect(sensed.GetOutputPort("phase.sensed"), estimator.GetInputPort("state"))
    return sensed, estimator


def run_sensed_demonstration(
    tracking: SensedTracking, config: DemonstrationConfig | None = None,
    noise_seed: int | None = None, sensors: SensorModel | None = None,
) -> Demonstration:
    """A scripted grasp-and-lift with the sensed state and the estimator in the loop.

    Parameters
    ----------
    tracking : SensedTracking
        The fitted model (``tracking.model``).
    config : DemonstrationConfig, optional
    noise_seed : int, optional
        The sensed state's seed; default ``config.seed``.
    sensors : SensorModel, optional
        Default ``tracking.sensors`` (the figures the model was fitted with).

    Returns
    -------
    Demonstration
        With, at the control period on the times of ``t``: ``phase.action`` (T, 6) the
        commanded velocities, ``phase.sensed`` (T, 22) the ``phase.sensed_sampled`` port (row
        ``k + 1``: the sensed state the estimator read at ``t_k``), ``phase.belief`` (T, K) and
        ``phase.most_likely`` (T,) (row ``k + 1``: the estimate for sample ``k``).
    """
    config = config or DemonstrationConfig()
    seed = config.seed if noise_seed is None else noise_seed
    sensors = tracking.sensors if sensors is None else sensors

    def add(builder, station, plan):
        from diagrams.scenario import load_scenario

        scenario = load_scenario(config.scenario)
        period = scenario.control_period
        sensed, estimator = add_sensed_phase_estimation(
            builder, station, tracking.model, period, scenario.vibration.rate_hz, sensors,
            noise_seed=seed)
        return {"phase.action": connect_teacher_actions(builder, plan, estimator),
                "phase.sensed": sensed.GetOutputPort("phase.sensed_sampled"),
                "phase.belief": estimator.GetOutputPort("phase.belief"),
                "phase.most_likely": estimator.GetOutputPort("phase.most_likely")}

    demo = run_demonstration(config, add_systems=add)
    demo.arrays["phase.most_likely"] = demo.arrays["phase.most_likely"][:, 0].astype(np.int64)
    demo.meta["noise_scale"] = float(sensors.noise_scale)
    demo.meta["noise_seed"] = int(seed)
    return demo


def _check_run(demo: Demonstration | dict) -> dict:
    arrays = demo.arrays if isinstance(demo, Demonstration) else demo
    missing = [k for k in ("phase", "phase.most_likely", "phase.sensed") if k not in arrays]
    if missing:
        raise ValueError(f"demo must be a run of run_sensed_demonstration, it misses {missing}")
    if len(arrays["phase"]) < FIRST_SAMPLE + 3:
        raise ValueError(f"demo is too short: {len(arrays['phase'])} samples")
    return arrays


def in_loop_labels(demo: Demonstration | dict, naming: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The estimator's named most likely phase and the true phase, sample by sample.

    Parameters
    ----------
    demo : Demonstration or dict
        A run of :func:`run_sensed_demonstration`.
    naming : ndarray of int, shape (K,)
        Learned phase -> true phase (:attr:`SensedTracking.naming`).

    Returns
    -------
    (estimated, true) : ndarray of int, shape (T - 1 - FIRST_SAMPLE,) each
        Samples ``FIRST_SAMPLE .. T - 2`` (the last sample's estimate is not logged).
    """
    arrays = _check_run(demo)
    naming = np.asarray(naming, int)
    most = arrays["phase.most_likely"][FIRST_SAMPLE + 1:]
    return naming[most], np.asarray(arrays["phase"], int)[FIRST_SAMPLE:FIRST_SAMPLE + len(most)]


def in_loop_rule_labels(demo: Demonstration | dict, rule: ThresholdPhaseRule
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The threshold rule's phases on the online sensed state of the run (causal: what it
    would give in the loop) and the true phase, on the samples of :func:`in_loop_labels`."""
    arrays = _check_run(demo)
    states = arrays["phase.sensed"][FIRST_SAMPLE + 1:]
    return (rule.predict(states),
            np.asarray(arrays["phase"], int)[FIRST_SAMPLE:FIRST_SAMPLE + len(states)])


def in_loop_agreement(demos: Sequence[Demonstration | dict], naming: np.ndarray) -> float:
    """Per-step agreement of the in-loop estimate with the ground truth over runs (in [0, 1])."""
    if len(demos) == 0:
        raise ValueError("demos must hold at least one run")
    pairs = [in_loop_labels(d, naming) for d in demos]
    hits = sum(int(np.sum(e == t)) for e, t in pairs)
    return hits / sum(len(t) for _, t in pairs)
