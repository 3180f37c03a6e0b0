"""The two tasks of the bimanual box experiment as rewards on the phase model's state [1]_.

- ``"lift"``: a reward for the box's final height and a penalty for its left-right distance from
  the table centre, discount 0.99;
- ``"push-left"``: a reward for moving the box to the left (+y) and a penalty for its height,
  discount 0.95 (the lower discount asks for a quick push).

A reward is computed from a primitive's predicted (or simulated) state path, one value per
sample; the lift reward is paid when the trial ends (the task primitive's transition into the
absorbing state), the push reward for every primitive. The reward weights are not given by the
thesis; these are chosen so that a 10 cm lift or push is worth 1.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 5.5.2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.phase import STATE_NAMES
from models.validation import check_array

__all__ = ["TASKS", "LiftTask", "PushLeftTask", "make_task"]


def _column(name: str) -> int:
    return STATE_NAMES.index(name)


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
    """

    height_weight: float = 10.0
    centre_weight: float = 5.0
    centre_y: float = 0.0
    gamma: float = 0.99
    name: str = "lift"

    def reward(self, paths: np.ndarray, terminal: bool) -> np.ndarray:
        """Reward of each sampled path (m, T + 1, ds) of one primitive, shape (m,)."""
        p = check_array(paths, "paths", ndim=3)
        if not terminal:
            return np.zeros(len(p))
        end = p[:, -1]
        # a box cannot end below the table: a model path that says so scores as on the table
        height = np.maximum(end[:, _column("box_height")], 0.0)
        return (self.height_weight * height
                - self.centre_weight * np.abs(end[:, _column("box_y")] - self.centre_y))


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
    """

    left_weight: float = 10.0
    height_weight: float = 20.0
    gamma: float = 0.95
    name: str = "push-left"

    def reward(self, paths: np.ndarray, terminal: bool) -> np.ndarray:
        """Reward of each sampled path (m, T + 1, ds) of one primitive, shape (m,)."""
        p = check_array(paths, "paths", ndim=3)
        y, h = p[:, :, _column("box_y")], p[:, :, _column("box_height")]
        return self.left_weight * (y[:, -1] - y[:, 0]) - self.height_weight * np.maximum(
            h.max(axis=1), 0.0)


TASKS = {"lift": LiftTask, "push-left": PushLeftTask}


def make_task(name: str) -> LiftTask | PushLeftTask:
    """The task called ``name`` (one of :data:`TASKS`) with its default weights."""
    if name not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}, got {name!r}")
    return TASKS[name]()
