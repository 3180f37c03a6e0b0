"""Learning the whole task system from demonstrations: phases, primitives, policies.

:func:`learn_task_bundle` fits the phase model by EM on the phase state or on the sensed state
(:mod:`models.sequencing._state_spaces`), names its phases from their contact patterns, cuts every
demonstration at the model's Viterbi transitions, learns one DMP per phase
transition and moving-hand set, adds the two task primitives, and plans each task with
:class:`models.sequencing.TaskPlanner` from start states spread over the demonstrations' box
positions. Ground-truth phases, if the demonstrations carry them, are never read.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from tqdm import tqdm

from models.phase import FIRST_SAMPLE, STARHMM, STATE_NAMES
from models.sequencing._bundle import TaskBundle
from models.sequencing._library_learning import (
    TASK_PRIMITIVES,
    LibraryEntry,
    learn_transition_primitives,
    task_primitive,
)
from models.sequencing._phase_roles import phase_contact_patterns, phase_names
from models.sequencing._planner import TaskPlanner
from models.sequencing._segments import transition_segments
from models.sequencing._state_spaces import state_space
from models.sequencing._tasks import make_task
from models.validation import check_rng

__all__ = ["DEFAULT_BANDWIDTH", "learn_task_bundle", "spread_start_states", "training_sequences"]

#: kernel standard deviations of the planning features (m): box position, hands relative to it
DEFAULT_BANDWIDTH = (0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02)
_SENSOR_STREAM = 4099  # the training demonstrations' sensor noise: default_rng([seed, this])


def spread_start_states(first_states: np.ndarray, n: int,
                        box_y_column: int = STATE_NAMES.index("box_y")) -> np.ndarray:
    """Indices of ``n`` of the given first states (k, ds), evenly spread over their box y
    (column ``box_y_column``, rank order), shape (min(n, k),)."""
    S = np.asarray(first_states, float)
    order = np.argsort(S[:, int(box_y_column)], kind="stable")
    pick = np.unique(np.round(np.linspace(0, len(S) - 1, min(int(n), len(S)))).astype(int))
    return order[pick]


def training_sequences(demonstrations: Sequence[Mapping[str, np.ndarray]], state: str = "phase",
                       noise_scale: float = 1.0, random_state: int | np.random.Generator = 0
                       ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (states, action features) sequences :func:`learn_task_bundle` learns from.

    Parameters
    ----------
    demonstrations : sequence of mapping
        As :func:`learn_task_bundle`.
    state, noise_scale, random_state
        As :func:`learn_task_bundle`: the sensed state's noise is drawn from
        ``numpy.random.default_rng([random_state, 4099])`` (an int), demonstration after
        demonstration, so the same arguments give the bundle's own training states (e.g. its
        start states, for planning again on other transitions).

    Returns
    -------
    list of tuple
        ``(states (T_i - FIRST_SAMPLE, ds), actions (T_i - FIRST_SAMPLE, 12))`` per
        demonstration.
    """
    space = state_space(state)
    if space.name == "phase":
        return space.sequences(demonstrations)
    rng = (np.random.default_rng([int(random_state), _SENSOR_STREAM])
           if isinstance(random_state, (int, np.integer))
           else np.random.default_rng(check_rng(random_state).integers(2**63)))
    return space.sequences(demonstrations, noise_scale, rng)


def learn_task_bundle(
    demonstrations: Sequence[Mapping[str, np.ndarray]],
    *,
    scenario: str = "bimanual_box",
    state: str = "phase",
    noise_scale: float = 1.0,
    tasks: Sequence[str] = ("lift", "push-left"),
    n_phases: int = 5,
    n_restarts: int = 3,
    min_transition_count: int = 3,
    min_phase_length: int = 15,
    dynamics_reg: float = 0.3,
    n_starts: int = 20,
    n_samples: int = 8,
    state_noise_scale: float = 1.0,
    dt: float = 0.01,
    settle_time: float = 0.3,
    segment_margin: float = 0.3,
    min_segments: int = 3,
    bandwidth: Sequence[float] = DEFAULT_BANDWIDTH,
    random_state: int = 0,
    progress: bool = True,
) -> TaskBundle:
    """Learn a :class:`TaskBundle` from demonstrations.

    Parameters
    ----------
    demonstrations : sequence of mapping
        Each demonstration's arrays (``diagrams.bimanual.Demonstration.arrays``: ``t``, palm
        poses ``left_pose``/``right_pose``, ``box_pose``, ``action``, the contact pairs,
        ``vibration``).
    scenario : str
        Recorded in the bundle.
    state : str
        What the phase model and the planner read (:data:`models.sequencing.STATE_SPACES`):
        ``"phase"``, the 16-number phase state with its contact flags, or ``"sensed"``, the
        22-number sensed state (sensor models, no contact threshold), with its phases named
        from the learned levels of the tactile areas and the lift indicator.
    noise_scale : float
        ``"sensed"`` only: the sensor models' noise and bias scale
        (:class:`models.phase.SensorModel`); the training demonstrations' sensor noise is
        drawn from ``numpy.random.default_rng([random_state, 4099])`` (an int
        ``random_state``; a Generator seeds it with its first draw).
    tasks : sequence of str
        Tasks to plan (:data:`models.sequencing.TASKS`).
    n_phases, n_restarts : int
        Phase model size and EM restarts.
    min_transition_count, min_phase_length : int
        The phase graph: moves between phases made fewer times than ``min_transition_count``
        by the training Viterbi paths, counted after runs shorter than ``min_phase_length``
        samples are merged, are removed (:class:`models.phase.STARHMM`); the same run length
        cuts the segments.
    dynamics_reg : float
        Ridge of the phase model's autoregression towards persistence
        (:class:`models.phase.STARHMM`): the planner rolls the model out over seconds.
    n_starts : int
        Start states for the prototypes (first states of demonstrations spread over box y).
    n_samples : int
        Model executions per prototype and primitive.
    state_noise_scale : float
        Factor on the phase model's sampled state noise in those executions
        (:class:`models.sequencing.TaskPlanner`).
    dt : float
        Control period of the demonstrations (s).
    settle_time : float
        Hold after each primitive (s), in planning and at run time.
    segment_margin : float
        How long a segment runs past the start of its target phase (s).
    min_segments : int
        Fewest demonstration segments a transition primitive is learned from.
    bandwidth : sequence of float
        Kernel standard deviations of the planning features (m).
    random_state : int
        Seeds EM and the model sampling.
    progress : bool
        Show a progress bar over the learning steps.
    """
    if len(demonstrations) < 2:
        raise ValueError(f"demonstrations must hold at least 2 demonstrations, got "
                         f"{len(demonstrations)}")
    required = ("t", "left_pose", "right_pose", "box_pose", "action", "vibration")
    for k, d in enumerate(demonstrations):
        missing = [key for key in required if key not in d]
        if missing:
            raise ValueError(f"demonstrations[{k}] lacks the arrays {missing} (expected those "
                             f"of diagrams.bimanual.Demonstration)")
    space = state_space(state)
    rng = check_rng(random_state)
    steps = tqdm(total=3 + len(tasks), desc="learning", disable=not progress)
    sequences = training_sequences(demonstrations, space.name, noise_scale,
                                   random_state if isinstance(random_state, (int, np.integer))
                                   else rng)
    params = {**space.model_params(), "min_transition_count": min_transition_count,
              "min_phase_length": min_phase_length, "dynamics_reg": dynamics_reg}
    model = STARHMM(n_phases, **params, n_restarts=n_restarts,
                    random_state=int(rng.integers(2**31))).fit(sequences)
    steps.update()
    names = phase_names(model, space.pattern_columns, space.off_table_cue)
    patterns = phase_contact_patterns(model, space.pattern_columns, space.off_table_cue)
    lift_targets = [k for k in range(n_phases) if not patterns[k, -1]]  # no table contact
    phases = []
    for s, a in sequences:
        z = model.predict(s, a)
        phases.append(np.concatenate([np.full(FIRST_SAMPLE, z[0]), z]))
    hands = [{"left_hand": d["left_pose"][:, :3], "right_hand": d["right_pose"][:, :3]}
             for d in demonstrations]
    segments = transition_segments(phases, hands, margin=int(round(segment_margin / dt)),
                                   min_length=min_phase_length)
    primitives, entries = learn_transition_primitives(
        demonstrations, segments, names, lift_targets, min_segments=min_segments)
    for name, displacement in TASK_PRIMITIVES.items():
        primitives.append(task_primitive(name, displacement, dt=dt))
        entries.append(LibraryEntry(name, None, None, 0))
    steps.update()
    first = np.array([s[0] for s, _ in sequences])
    start_index = spread_start_states(first, n_starts, space.column("box_y"))
    starts = first[start_index]
    steps.update()
    policies = {}
    shared: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
    first: TaskPlanner | None = None
    prototypes = None  # the same for every task: expanded once
    for task in tasks:
        planner = TaskPlanner(make_task(task, space.names), space.planning_columns,
                              bandwidth=bandwidth,
                              n_samples=n_samples, state_noise_scale=state_noise_scale,
                              dt=dt, settle_time=settle_time,
                              random_state=int(rng.integers(2**31)))
        # the model's transitions do not depend on the task: drawn once, shared by the tasks
        # (the prototypes are the same: the same model, library and start states)
        draw = (first or planner).model_sampler(model, primitives)
        if prototypes is None:
            prototypes = planner.expand(model, primitives, entries, starts)

        def sampler(i, a, m, gen, draw=draw):
            if (i, a) not in shared:
                shared[(i, a)] = draw(i, a, m, gen)
            return shared[(i, a)]

        policies[task] = planner.fit(model, primitives, entries, starts, sampler=sampler,
                                     prototypes=prototypes).policy_
        first = first or planner
        steps.update()
    steps.close()
    settings = {"state": space.name, "noise_scale": float(noise_scale),
                "planning_columns": [int(c) for c in space.planning_columns], "dt": float(dt),
                "settle_time": float(settle_time), "n_starts": int(len(starts)),
                "n_samples": int(n_samples), "state_noise_scale": float(state_noise_scale),
                "bandwidth": [float(b) for b in bandwidth],
                "n_demonstrations": len(demonstrations), "random_state": int(random_state),
                "start_demonstrations": [int(i) for i in start_index]}
    return TaskBundle(scenario, model, names, primitives, entries, policies, settings)
