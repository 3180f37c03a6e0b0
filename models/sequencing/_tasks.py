"""The two tasks of the bimanual box experiment as rewards on the phase model's state [1]_.

- ``"lift"``: a reward for the box's final height and a penalty for its left-right distance from
  the table centre, discount 0.99;
- ``"push-left"``: a reward for moving the box to the left (+y) and a penalty for its height,
  discount 0.95 (the lower discount asks for a quick push).

A reward is computed from a primitive's predicted (or simulated) state path, one value per
sample, reading the columns ``box_height`` and ``box_y`` of the state the task is given
(``state_names``: the phase state's by default, the sensed state's for a bundle learned on it); the
lift reward is paid when the trial ends (the task primitive's transition into the
absorbing state), the push reward for every primitive. The reward weights are not given by the
thesis; these are chosen so that a 10 cm lift or push is worth 1.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 5.5.2.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from models.phase import STATE_NAMES
from models.validation import check_array

__all__ = ["TASKS", "LiftTask", "PushLeftTask", "make_task"]


def _column(state_names: Sequence[str], name: str) -> int:
    if name not in state_names:
        raise ValueError(f"state_names must name a column {name!r}, got {list(state_names)}")
    return list(state_names).index(name)


@dataclass(frozen=True)
class LiftTask:
    """Lift the box, and end near the table centre.

    Attributes
    ----------
    height_weight : float
        Reward per metre of final box height above its start (a predicted height below the
        start counts as 0).
    centre_weight : float
        Penalty per metre of final left-right distance from ``centre_y``.
    centre_y : float
        Table centre (m, world y).
    gamma : float
        Discount per primitive.
    state_names : tuple of str
        Column names of the planned state (it must have ``box_height`` and ``box_y``).
    """

    height_weight: float = 10.0
    centre_weight: float = 5.0
    centre_y: float = 0.0
    gamma: float = 0.99
    name: str = "lift"
    state_names: tuple[str, ...] = tuple(STATE_NAMES)

    def reward(self, paths: np.ndarray, terminal: bool) -> np.ndarray:
        """Reward of each sampled path (m, T + 1, ds) of one primitive, shape (m,)."""
        p = check_array(paths, "paths", ndim=3)
        if not terminal:
            return np.zeros(len(p))
        end = p[:, -1]
        # a box cannot end below the table: a model path that says so scores as on the table
        height = np.maximum(end[:, _column(self.state_names, "box_height")], 0.0)
        y = end[:, _column(self.state_names, "box_y")]
        return self.height_weight * height - self.centre_weight * np.abs(y - self.centre_y)


@dataclass(frozen=True)
class PushLeftTask:
    """Push the box to the left (+y) quickly, without lifting it.

    Attributes
    ----------
    left_weight : float
        Reward per metre the box moves to the left during a primitive.
    height_weight : float
        Penalty per metre of the box's highest point above its start during a primitive.
    gamma : float
        Discount per primitive.
    state_names : tuple of str
        Column names of the planned state (it must have ``box_height`` and ``box_y``).
    """

    left_weight: float = 10.0
    height_weight: float = 20.0
    gamma: float = 0.95
    name: str = "push-left"
    state_names: tuple[str, ...] = tuple(STATE_NAMES)

    def reward(self, paths: np.ndarray, terminal: bool) -> np.ndarray:
        """Reward of each sampled path (m, T + 1, ds) of one primitive, shape (m,)."""
        p = check_array(paths, "paths", ndim=3)
        y = p[:, :, _column(self.state_names, "box_y")]
        h = p[:, :, _column(self.state_names, "box_height")]
        return self.left_weight * (y[:, -1] - y[:, 0]) - self.height_weight * np.maximum(
            h.max(axis=1), 0.0)


TASKS = {"lift": LiftTask, "push-left": PushLeftTask}


def make_task(name: str, state_names: Sequence[str] = STATE_NAMES) -> LiftTask | PushLeftTask:
    """The task called ``name`` (one of :data:`TASKS`) with its default weights, on the state
    whose columns are ``state_names``."""
    if name not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}, got {name!r}")
    names = tuple(str(n) for n in state_names)
    for column in ("box_height", "box_y"):
        _column(names, column)
    return TASKS[name](state_names=names)
