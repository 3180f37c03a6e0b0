"""The state a task bundle is learned and planned on: the phase state or the sensed state.

A bundle's phase model, phase names, start states and policies are all functions of one state
vector per control period. Two are built in:

- ``"phase"``: :func:`models.phase.demonstration_sequence`'s 16 numbers, whose contact flags
  are computed from the simulator's contact forces with a hysteresis
  (:data:`models.phase.STATE_NAMES`);
- ``"sensed"``: :func:`models.phase.sensed_sequence`'s 22 numbers, what the robot's own sensors
  report through sensor models with noise, bias and bandwidth
  (:data:`models.phase.SENSED_STATE_NAMES`); no column is computed with a contact threshold.
  Its STARHMM conditions the transitions on
  :func:`models.phase.sensed_dynamic_transition_features` (no level column: a level is set by
  the phase itself, so in a rollout it cannot drive the phase's exit).

A :class:`StateSpace` says where each space keeps what the learning reads: the planning
features (box position and height, both hands relative to the box), the columns whose per-phase
levels name the phases (left hand, right hand, box on/off the table) and the model's settings.
Nothing here reads ground-truth phases.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from models.phase import (
    CONTACT_COLUMNS,
    PLANNING_COLUMNS,
    SENSED_LEVEL_COLUMNS,
    SENSED_STATE_NAMES,
    STATE_NAMES,
    SensorModel,
    demonstration_sequence,
    phase_model_params,
    sensed_model_params,
    sensed_sequence,
)
from models.validation import check_positive_scalar, check_rng

__all__ = ["STATE_SPACES", "StateSpace", "state_space"]


@dataclass(frozen=True)
class StateSpace:
    """Where a state keeps what a task bundle is learned from.

    Attributes
    ----------
    name : str
        ``"phase"`` or ``"sensed"``.
    names : tuple of str
        Column names of the state (ds,).
    planning_columns : tuple of int
        The planner's kernel features: box x, y, height, left hand xyz and right hand xyz
        relative to the box (9 columns, m).
    pattern_columns : tuple of int
        Level columns whose per-phase constants name the phase: left hand-box contact, right
        hand-box contact, then the box-table cue (3 columns).
    off_table_cue : bool
        The third pattern column is high when the box is OFF the table (a lift indicator),
        not when it rests on it.
    model_params : callable
        ``() -> dict`` of :class:`models.phase.STARHMM` hyper-parameters for this state.
    """

    name: str
    names: tuple[str, ...]
    planning_columns: tuple[int, ...]
    pattern_columns: tuple[int, int, int]
    off_table_cue: bool
    model_params: Callable[[], dict]

    def column(self, name: str) -> int:
        """Index of the column called ``name``."""
        if name not in self.names:
            raise ValueError(f"the {self.name} state has no column {name!r}; it has "
                             f"{list(self.names)}")
        return self.names.index(name)

    def sequences(self, demonstrations: Sequence[Mapping[str, np.ndarray]],
                  noise_scale: float = 1.0,
                  rng: int | np.random.Generator | None = None
                  ) -> list[tuple[np.ndarray, np.ndarray]]:
        """States (T_i - FIRST_SAMPLE, ds) and action features (T_i - FIRST_SAMPLE, 12) of
        each demonstration.

        Parameters
        ----------
        demonstrations : sequence of mapping
            Logged demonstrations (``diagrams.bimanual.Demonstration.arrays``).
        noise_scale : float
            Sensed state only: the sensor models' noise and bias scale
            (:class:`models.phase.SensorModel`).
        rng : int or numpy.random.Generator or None
            Sensed state only: draws the sensor noise, demonstration after demonstration.
        """
        if self.name == "phase":
            return [demonstration_sequence(dict(d)) for d in demonstrations]
        sensors = SensorModel(check_positive_scalar(noise_scale, "noise_scale"))
        gen = check_rng(rng)
        return [sensed_sequence(dict(d), sensors, gen) for d in demonstrations]


STATE_SPACES = {
    "phase": StateSpace("phase", tuple(STATE_NAMES), tuple(PLANNING_COLUMNS),
                        tuple(CONTACT_COLUMNS), False, phase_model_params),
    "sensed": StateSpace(
        "sensed", tuple(SENSED_STATE_NAMES),
        tuple(SENSED_STATE_NAMES.index(n) for n in (
            "box_x", "box_y", "box_height", "left_rel_x", "left_rel_y", "left_rel_z",
            "right_rel_x", "right_rel_y", "right_rel_z")),
        tuple(SENSED_LEVEL_COLUMNS), True,
        # transitions on features a sampled rollout moves (no level column): the planner rolls
        # the model out, and with them its rollouts follow the demonstrated phase order
        partial(sensed_model_params, transition_features="dynamic")),
}


def state_space(name: str) -> StateSpace:
    """The built-in :class:`StateSpace` called ``name`` (one of :data:`STATE_SPACES`)."""
    if name not in STATE_SPACES:
        raise ValueError(f"state must be one of {sorted(STATE_SPACES)}, got {name!r}")
    return STATE_SPACES[name]
