"""Phase tracking in the station: a :class:`systems.phase.PhaseStateFeatures` and a
:class:`systems.phase.PhaseEstimator` wired to the ``bimanual_box`` station's outputs.

:func:`add_phase_estimation` adds both to a builder that holds the station; the estimator's
``action`` input (the action features of the commanded palm velocities, 12, through a
:class:`systems.phase.PhaseActionFeatures`) is left to the caller: the teacher's plan in a
scripted demonstration (:func:`run_tracked_demonstration`), the DMP source in a learned one.

Timing: the features update at the control period from t = 0; the estimator from one period
later (``models.phase.FIRST_SAMPLE``: the plant's sampled contact results are empty
at t = 0), so its updates match the rows of ``demonstration_sequence`` of the same run, with
one caveat, measured: a periodic discrete update at ``t_k`` reads the station *after* the plant's
1 ms step at ``t_k`` while a periodic log at ``t_k`` reads it before, so the estimator sees each
sample 1 ms fresher than the logged demonstrations (its belief can switch one sample earlier at a
contact event).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from diagrams.bimanual._demonstrations import Demonstration, DemonstrationConfig, run_demonstration
from models.phase import FIRST_SAMPLE, STARHMM
from systems.phase import PhaseActionFeatures, PhaseEstimator, PhaseStateFeatures

__all__ = ["add_phase_estimation", "run_tracked_demonstration"]

def add_phase_estimation(
    builder: DiagramBuilder, station: Diagram, model: STARHMM, period: float,
    vibration_rate: float, prefix: str = "phase",
) -> tuple[PhaseStateFeatures, PhaseEstimator]:
    """Add the state features and the estimator, fed by ``station``'s output ports.

    Parameters
    ----------
    builder : DiagramBuilder
        Holds ``station`` (a :func:`diagrams.station.make_station` diagram with the hand-box and
        box-table contact pairs and a vibration sensor).
    station : Diagram
    model : STARHMM
        Fitted on :func:`models.phase.demonstration_sequence` states (16) and actions (12).
    period : float
        Control period (s): the demonstrations' sampling period.
    vibration_rate : float
        Sample rate of the station's vibration sensor (Hz).
    prefix : str
        Names: ``<prefix>.state`` and ``<prefix>.estimator``.

    Returns
    -------
    (PhaseStateFeatures, PhaseEstimator)
        The estimator's ``action`` input (12, :class:`systems.phase.PhaseActionFeatures`) is
        not connected.
    """
    window = station.GetOutputPort("vibration.window").size()
    rms_samples = max(1, round(period * vibration_rate))
    features = builder.AddSystem(
        PhaseStateFeatures(period, window, rms_samples, name=f"{prefix}.state")
    )
    for i in range(features.num_input_ports()):  # each input is the station output of its name
        port = features.get_input_port(i)
        builder.Connect(station.GetOutputPort(port.get_name()), port)
    estimator = builder.AddSystem(
        PhaseEstimator(model, period, start_time=FIRST_SAMPLE * period,
                       name=f"{prefix}.estimator")
    )
    builder.Connect(features.GetOutputPort("phase.state"), estimator.GetInputPort("state"))
    return features, estimator


def connect_teacher_actions(builder: DiagramBuilder, plan, estimator) -> OutputPort:
    """Feed ``estimator``'s ``action`` input with :class:`PhaseActionFeatures` of the teacher's
    planned palm velocities (``plan``, a :class:`diagrams.bimanual.GraspPlan`; first-order hold).

    Returns
    -------
    OutputPort
        The planned velocities (6: left then right palm, m/s), for a logger.
    """
    velocity = np.hstack([plan.left_velocity, plan.right_velocity]).T
    source = builder.AddSystem(
        TrajectorySource(PiecewisePolynomial.FirstOrderHold(plan.t, velocity))
    )
    source.set_name("teacher.velocity")
    actions = builder.AddSystem(PhaseActionFeatures())
    builder.Connect(source.get_output_port(), actions.GetInputPort("command"))
    builder.Connect(actions.GetOutputPort("phase.action"), estimator.GetInputPort("action"))
    return source.get_output_port()


def run_tracked_demonstration(
    model: STARHMM, config: DemonstrationConfig | None = None
) -> Demonstration:
    """A scripted grasp-and-lift (:func:`diagrams.bimanual.run_demonstration`) with the
    phase estimator in the loop, fed the teacher's commanded palm velocities.

    Returns the demonstration with three more logged arrays (control-period samples, the same
    times as ``t``): ``phase.action`` (T, 6) the commanded velocities the estimator's action
    features are computed from, ``phase.state`` (T, 16) the online state, ``phase.belief``
    (T, K) and
    ``phase.most_likely`` (T,). A periodic log at ``t_k`` sees the estimator before its update
    at ``t_k``: row ``k + 1`` of the beliefs is the filter's estimate for sample ``k``.
    """
    config = config or DemonstrationConfig()

    def add(builder, station, plan):
        from diagrams.scenario import load_scenario

        scenario = load_scenario(config.scenario)
        period = scenario.control_period
        features, estimator = add_phase_estimation(builder, station, model, period,
                                                   scenario.vibration.rate_hz)
        return {"phase.action": connect_teacher_actions(builder, plan, estimator),
                "phase.state": features.GetOutputPort("phase.state"),
                "phase.belief": estimator.GetOutputPort("phase.belief"),
                "phase.most_likely": estimator.GetOutputPort("phase.most_likely")}

    demo = run_demonstration(config, add_systems=add)
    demo.arrays["phase.most_likely"] = demo.arrays["phase.most_likely"][:, 0].astype(np.int64)
    return demo
