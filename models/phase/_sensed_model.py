"""The STARHMM's configuration for the sensed state: its transition features and settings.

The sensed state itself (22 numbers through sensor models) is :mod:`models.phase._sensing`;
this module says how a STARHMM reads it: which columns are levels, which columns the
transitions are conditioned on (:func:`sensed_transition_features`, or
:func:`sensed_dynamic_transition_features` for rollouts), and the remaining settings
(:func:`sensed_model_params`). Pure numpy.
"""

from __future__ import annotations

import numpy as np

from models.phase._sensing import SENSED_LEVEL_COLUMNS, SENSED_STATE_NAMES
from models.validation import check_array

__all__ = [
    "SENSED_DYNAMIC_TRANSITION_COLUMNS",
    "SENSED_TRANSITION_COLUMNS",
    "sensed_dynamic_transition_features",
    "sensed_model_params",
    "sensed_transition_features",
]

# transition features: relative positions, tactile areas, box height, vibration energy and the
# carried load (not the squeeze forces, the tactile centroids or the box's world position)
SENSED_TRANSITION_COLUMNS = (0, 1, 2, 3, 4, 5, 7, 12, 16, 19, 20, 21)
# the same without the level columns (areas, box_lift): what a phase's own dynamics move
SENSED_DYNAMIC_TRANSITION_COLUMNS = (0, 1, 2, 3, 4, 5, 16, 19, 20)


def sensed_transition_features(states: np.ndarray) -> np.ndarray:
    """STARHMM transition features of a sensed state: ``SENSED_TRANSITION_COLUMNS`` (T, 12).

    Parameters
    ----------
    states : ndarray, shape (T, 22)

    Returns
    -------
    ndarray, shape (T, 12)
    """
    s = check_array(states, "states", shape=(None, len(SENSED_STATE_NAMES)))
    return s[:, SENSED_TRANSITION_COLUMNS]


def sensed_dynamic_transition_features(states: np.ndarray) -> np.ndarray:
    """Transition features a sampled rollout can reach: ``SENSED_DYNAMIC_TRANSITION_COLUMNS``
    and the closer hand's lateral distance ``min(|left_rel_y|, |right_rel_y|)`` (T, 10).

    The transition into ``z_{t+1}`` reads the state at ``t``. A level column (tactile area,
    ``box_lift``) is set by the current phase itself, so in a sample it stays at that phase's
    level until the phase has changed: it can tell a filter that a contact was made, but it
    cannot make a rollout leave the phase. These features are moved by the phase's dynamics
    under the commanded action (the hands' positions relative to the box, box height,
    vibration, carried load). The last column makes "either hand reaches the box" (the box
    frame's y axis is the grasp axis) one threshold instead of a sum of both hands' distances.

    Parameters
    ----------
    states : ndarray, shape (T, 22)

    Returns
    -------
    ndarray, shape (T, 10)
    """
    s = check_array(states, "states", shape=(None, len(SENSED_STATE_NAMES)))
    closer = np.minimum(np.abs(s[:, 1]), np.abs(s[:, 4]))
    return np.hstack([s[:, SENSED_DYNAMIC_TRANSITION_COLUMNS], closer[:, None]])


def sensed_model_params(level_variance: float = 0.002, min_phase_length: int = 10,
                        transition_features: str = "all") -> dict:
    """STARHMM hyper-parameters for the sensed state (a new dict).

    The level columns (:data:`SENSED_LEVEL_COLUMNS`: the two tactile areas, zero until the
    taxels fire, and ``box_lift``) are predicted by the phase's level alone with the fixed
    ``level_variance`` (the project's ``LEVEL_VARIANCE``; 0.01 let EM merge the "both hands"
    phase into "lifted" at 3x noise on the first training split); everything else is
    auto-regressed; transitions on :func:`sensed_transition_features` and the commanded
    action (L2 penalty 0.3). Initialisation ``"contacts"`` on the same columns: the steps'
    sensed patterns (area > 0.5 units, lift > 0.5) - a heuristic on sensed signals, it never
    reads the ground truth (``init="auto"`` picks a likelihood-better but worse-matching
    optimum, see benchmarks/results/phase_sensing.md). ``min_phase_length``: Viterbi runs
    shorter than this are merged before the transition graph is pruned (a 1-2-step flicker
    through another phase at the second hand's impact otherwise keeps spurious moves). The
    run settings (restarts, iterations, ``min_transition_count``, seed) are the caller's.
    ``transition_features``: ``"all"`` (:func:`sensed_transition_features`) or ``"dynamic"``
    (:func:`sensed_dynamic_transition_features`: no level column, plus the closer hand's
    distance; held-out rollouts in the demonstrated phase order 73-93 % instead of 70-80 %
    with the fitted noise, benchmarks/results/phase_sensing.md; per-step accuracy equal).
    """
    maps = {"all": sensed_transition_features, "dynamic": sensed_dynamic_transition_features}
    if transition_features not in maps:
        raise ValueError(f"transition_features must be one of {sorted(maps)}, got "
                         f"{transition_features!r}")
    regressors = tuple(i for i in range(len(SENSED_STATE_NAMES))
                       if i not in SENSED_LEVEL_COLUMNS)
    return dict(init="contacts", contact_columns=SENSED_LEVEL_COLUMNS,
                regressor_columns=regressors, level_columns=SENSED_LEVEL_COLUMNS,
                level_variance=level_variance, transition_actions=True,
                feature_map=maps[transition_features], transition_reg=0.3,
                min_phase_length=min_phase_length)
