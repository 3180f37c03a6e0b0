"""Executing a motor primitive on the learned multi-phase model instead of the robot.

A primitive's commanded hand velocities follow from its DMP alone, given where the hands start
in its frame; the phase model then predicts what they do to the state (the hands, the box, the
contacts) and which phases the task goes through [1]_. Both the maximum-likelihood rollout (the
most likely phase and the mean state at every step, for prototypes) and stochastic samples (for
the transition probabilities, so that they carry the primitives' failure rates) are batched over
samples (:func:`models.phase.rollout_batch`, re-exported here).

The state has no object orientation, so object-frame velocities are taken as world velocities:
exact for an object that is not turned about the vertical, a rotation by its yaw otherwise.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 5.5.1.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.dmp import Primitive
from models.phase import action_features, rollout_batch
from models.validation import check_array

__all__ = [
    "HAND_COLUMNS",
    "initial_phase",
    "phase_actions",
    "primitive_actions",
    "rollout_batch",
]

#: hand name -> columns of its position relative to the object in the phase state
HAND_COLUMNS = {"left_hand": (0, 1, 2), "right_hand": (3, 4, 5)}


def primitive_actions(primitive: Primitive, state: np.ndarray, dt: float,
                      settle_steps: int = 0,
                      hands: Sequence[str] = ("left_hand", "right_hand")) -> np.ndarray:
    """Commanded hand velocities (T, 3 * len(hands)) of ``primitive`` started in ``state``.

    Parameters
    ----------
    primitive : Primitive
        Its frame is ``"object_start"``/``"object"`` (the start is the hands' positions relative
        to the object, from ``state``) or ``"hand_start"`` (the start is zero).
    state : ndarray, shape (ds,)
        Phase-model state; :data:`HAND_COLUMNS` locate the hands relative to the object.
    dt : float
        Control period (s).
    settle_steps : int
        Steps of zero velocity appended (the hands hold while the phase settles).
    hands : sequence of str
        Order of the hands in the action vector (3 numbers each).

    Returns
    -------
    ndarray, shape (T, 3 * len(hands))
        Row t is the velocity commanded from step t to t + 1 (m/s).
    """
    s = check_array(state, "state", ndim=1)
    unknown = set(primitive.hands) - set(hands)
    if unknown:
        raise ValueError(f"primitive {primitive.name!r} moves hands {sorted(unknown)} that are "
                         f"not in hands {list(hands)}")
    if primitive.frame in ("object", "object_start"):
        start = np.concatenate([s[list(HAND_COLUMNS[h])] for h in primitive.hands])
    elif primitive.frame == "hand_start":
        start = np.zeros(3 * len(primitive.hands))
    else:
        raise ValueError(f"primitive {primitive.name!r}: the phase state cannot start a "
                         f"{primitive.frame!r}-frame primitive")
    _, _, Yd = primitive.rollout(start, dt)
    out = np.zeros((len(Yd) + int(settle_steps), 3 * len(hands)))
    for j, h in enumerate(primitive.hands):
        i = list(hands).index(h)
        out[: len(Yd), 3 * i: 3 * i + 3] = Yd[:, 3 * j: 3 * j + 3]
    return out


def phase_actions(primitive: Primitive, state: np.ndarray, dt: float,
                  settle_steps: int = 0) -> np.ndarray:
    """The phase model's actions (T, 12) of ``primitive`` started in ``state``.

    :func:`models.phase.action_features` of :func:`primitive_actions` (both hands, left then
    right): the actions the model was fitted on (:func:`models.phase.demonstration_sequence`).
    """
    return action_features(primitive_actions(primitive, state, dt, settle_steps))


def initial_phase(model, state: np.ndarray) -> int:
    """Most likely phase of a first state, ``argmax p(z_0) p(levels of s_0 | z_0)``."""
    s = check_array(state, "state", shape=(model.n_states_in_,))
    return int(np.argmax(np.log(model.startprob_) + model.initial_log_likelihood(s[None])[0]))
