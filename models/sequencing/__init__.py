"""Sequencing motor primitives: a library cut from demonstrations, planned on the phase model."""

from models.sequencing._bundle import BUNDLE_SCHEMA, TaskBundle
from models.sequencing._learning import (
    DEFAULT_BANDWIDTH,
    learn_task_bundle,
    spread_start_states,
    training_sequences,
)
from models.sequencing._library_learning import (
    TASK_PRIMITIVES,
    TRANSITION_DMP_OPTIONS,
    LibraryEntry,
    learn_transition_primitives,
    task_primitive,
)
from models.sequencing._model_execution import (
    HAND_COLUMNS,
    initial_phase,
    phase_actions,
    primitive_actions,
    rollout_batch,
)
from models.sequencing._phase_roles import PATTERN_NAMES, phase_contact_patterns, phase_names
from models.sequencing._planner import (
    Prototype,
    TaskPlanner,
    applicable_primitives,
    expand_prototypes,
)
from models.sequencing._segments import Segment, moving_hands, phase_runs, transition_segments
from models.sequencing._state_spaces import STATE_SPACES, StateSpace, state_space
from models.sequencing._tasks import TASKS, LiftTask, PushLeftTask, make_task

__all__ = [
    "BUNDLE_SCHEMA",
    "DEFAULT_BANDWIDTH",
    "HAND_COLUMNS",
    "PATTERN_NAMES",
    "STATE_SPACES",
    "TASKS",
    "TASK_PRIMITIVES",
    "TRANSITION_DMP_OPTIONS",
    "LibraryEntry",
    "LiftTask",
    "Prototype",
    "PushLeftTask",
    "Segment",
    "StateSpace",
    "TaskBundle",
    "TaskPlanner",
    "applicable_primitives",
    "expand_prototypes",
    "initial_phase",
    "learn_task_bundle",
    "learn_transition_primitives",
    "make_task",
    "moving_hands",
    "phase_contact_patterns",
    "phase_names",
    "phase_runs",
    "phase_actions",
    "primitive_actions",
    "rollout_batch",
    "spread_start_states",
    "state_space",
    "task_primitive",
    "training_sequences",
    "transition_segments",
]
