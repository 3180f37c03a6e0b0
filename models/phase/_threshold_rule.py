"""The threshold-and-hysteresis phase rule on the sensed state: the rule-based baseline.

Per hand, a causal hysteresis on the sensed palm-normal force (touching from above ``on_force_``
until below ``off_force_``, newtons, the same pair for both hands); the box counts as lifted
while both hands touch and a second hysteresis on a lift cue holds: the sensed box height (m)
or the sensed carried load (N, :mod:`models.phase._sensing`). Phases as the ground truth's
{0 no contact, 1 left hand, 2 right hand, 3 both hands, 4 lifted}.

:meth:`ThresholdPhaseRule.fit` grid-searches the thresholds (and the lift cue) for the highest
per-step accuracy against the ground-truth phases of the TRAINING demonstrations: the strongest
rule of this form, a baseline that may read the labels because it is scored only on held-out
demonstrations. The hand thresholds are chosen first (accuracy with "lifted" counted as "both
hands"), then the lift cue and its thresholds. Causal: the prediction at step t uses steps <= t.

Pure numpy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.persistence import load_model, meta_choice, meta_scalar, save_model
from models.phase._features import FORCE_SCALE
from models.phase._sensing import SENSED_FORCE_COLUMNS, SENSED_STATE_NAMES
from models.validation import check_array

__all__ = ["ThresholdPhaseRule", "hysteresis_grid"]

_HEIGHT = SENSED_STATE_NAMES.index("box_height")
_LOAD = SENSED_STATE_NAMES.index("carried_load")
CUES = ("height", "load")


def hysteresis_grid(signal: np.ndarray, on: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Causal hysteresis of one signal for many threshold pairs at once.

    Parameters
    ----------
    signal : ndarray, shape (T,)
    on, off : ndarray, shape (G,)
        Switch-on and switch-off thresholds (``off <= on`` for a hysteresis).

    Returns
    -------
    ndarray of bool, shape (T, G)
        Whether the signal is "on" after each step, per threshold pair (off at the start).
    """
    x = check_array(signal, "signal", ndim=1)
    on, off = np.atleast_1d(np.asarray(on, float)), np.atleast_1d(np.asarray(off, float))
    if on.shape != off.shape:
        raise ValueError(f"on and off must have the same shape, got {on.shape}, {off.shape}")
    out = np.zeros((len(x), len(on)), dtype=bool)
    state = np.zeros(len(on), dtype=bool)
    for t, v in enumerate(x):
        state = np.where(state, v > off, v > on)
        out[t] = state
    return out


def _phases(left: np.ndarray, right: np.ndarray, lifted: np.ndarray) -> np.ndarray:
    """Phase labels from hand flags (..., ) and a lift flag (broadcast)."""
    both = left & right
    return np.where(both & lifted, 4, np.where(both, 3, np.where(left, 1, np.where(right, 2, 0))))


def _pairs(on: np.ndarray, fractions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All (on, off) pairs with off = fraction * on (on >= 0) or on - |on| (1 - f) (on < 0)."""
    o, f = np.meshgrid(on, fractions, indexing="ij")
    off = np.where(o >= 0, o * f, o - np.abs(o) * (1.0 - f))
    return o.ravel(), off.ravel()


class ThresholdPhaseRule:
    """Threshold-and-hysteresis phases from sensed forces and a lift cue, grid-searched.

    Parameters
    ----------
    force_grid : sequence of float, optional
        Candidate switch-on forces (N); default 30 values from 0.02 to 5 N (log-spaced).
    height_grid : sequence of float, optional
        Candidate switch-on box heights (m); default 0.5 to 30 mm.
    load_grid : sequence of float, optional
        Candidate switch-on carried loads (N); default -2 to 20 N.
    off_fractions : sequence of float, optional
        Switch-off threshold as a fraction of the switch-on one (``<= 1``); default
        (0.1, 0.25, 0.5, 0.75, 1.0).
    cues : sequence of {"height", "load"}
        Lift cues tried; the best on the training data is kept.

    Attributes
    ----------
    on_force_, off_force_ : float
        Hand-contact hysteresis (N).
    lift_cue_ : str
        ``"height"`` or ``"load"``.
    lift_on_, lift_off_ : float
        Lift hysteresis (m for height, N for load).
    train_accuracy_ : float
        Per-step training accuracy of the kept thresholds.

    Examples
    --------
    >>> import numpy as np
    >>> from models.phase import ThresholdPhaseRule
    >>> states = np.zeros((6, 22))
    >>> states[2:, 6] = 0.1  # the left wrist senses 1 N from step 2 on (units of 10 N)
    >>> rule = ThresholdPhaseRule(cues=("load",)).fit([states], [np.array([0, 0, 1, 1, 1, 1])])
    >>> rule.predict(states)
    array([0, 0, 1, 1, 1, 1])
    """

    _KIND = "ThresholdPhaseRule"
    _SCHEMA = 1

    def __init__(self, force_grid: Sequence[float] | None = None,
                 height_grid: Sequence[float] | None = None,
                 load_grid: Sequence[float] | None = None,
                 off_fractions: Sequence[float] = (0.1, 0.25, 0.5, 0.75, 1.0),
                 cues: Sequence[str] = CUES) -> None:
        self.force_grid = force_grid
        self.height_grid = height_grid
        self.load_grid = load_grid
        self.off_fractions = off_fractions
        self.cues = cues

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _check(states: np.ndarray, name: str) -> np.ndarray:
        s = check_array(states, name, ndim=2)
        if s.shape[1] != len(SENSED_STATE_NAMES):
            raise ValueError(f"{name} must have shape (T, {len(SENSED_STATE_NAMES)}) "
                             f"(SENSED_STATE_NAMES), got {s.shape}")
        return s

    @staticmethod
    def _cue(states: np.ndarray, cue: str) -> np.ndarray:
        return states[:, _HEIGHT] if cue == "height" else states[:, _LOAD] * FORCE_SCALE

    def _grid(self, cue: str) -> np.ndarray:
        if cue == "height":
            g = self.height_grid if self.height_grid is not None else np.geomspace(5e-4, 0.03, 30)
        else:
            g = self.load_grid if self.load_grid is not None else np.linspace(-2.0, 20.0, 45)
        return np.asarray(g, float)

    # ------------------------------------------------------------------ API
    def fit(self, states: Sequence[np.ndarray], phases: Sequence[np.ndarray]
            ) -> ThresholdPhaseRule:
        """Choose the thresholds with the best training accuracy.

        Parameters
        ----------
        states : list of ndarray, shape (T_i, 22)
            Sensed states (``SENSED_STATE_NAMES``).
        phases : list of ndarray of int, shape (T_i,)
            Ground-truth phases in {0..4}.

        Returns
        -------
        ThresholdPhaseRule
            ``self``.

        Raises
        ------
        ValueError
            Empty or mismatched lists, wrong shapes, labels outside 0..4, a bad grid or cue.
        """
        if len(states) == 0 or len(states) != len(phases):
            raise ValueError(f"states and phases must be non-empty lists of the same length, "
                             f"got {len(states)} and {len(phases)}")
        cues = tuple(self.cues)
        if not cues or any(c not in CUES for c in cues):
            raise ValueError(f"cues must be a non-empty subset of {CUES}, got {self.cues!r}")
        fractions = np.asarray(self.off_fractions, float)
        if fractions.ndim != 1 or not fractions.size or np.any(fractions < 0) or np.any(
                fractions > 1):
            raise ValueError(f"off_fractions must be values in [0, 1], got {self.off_fractions!r}")
        S = [self._check(s, f"states[{i}]") for i, s in enumerate(states)]
        Z = []
        for i, (s, z) in enumerate(zip(S, phases, strict=True)):
            z = check_array(z, f"phases[{i}]", ndim=1, dtype=int)
            if len(z) != len(s) or np.any((z < 0) | (z > 4)):
                raise ValueError(f"phases[{i}] must be {len(s)} labels in 0..4")
            Z.append(z)
        force_grid = np.asarray(self.force_grid if self.force_grid is not None
                                else np.geomspace(0.02, 5.0, 30), float)
        on, off = _pairs(force_grid, fractions)
        on, off = on[off <= on], off[off <= on]
        # hands: lifted counts as both hands
        hits, flags = np.zeros(len(on)), []
        for s, z in zip(S, Z, strict=True):
            lt = hysteresis_grid(s[:, SENSED_FORCE_COLUMNS[0]] * FORCE_SCALE, on, off)
            rt = hysteresis_grid(s[:, SENSED_FORCE_COLUMNS[1]] * FORCE_SCALE, on, off)
            hits += np.sum(_phases(lt, rt, False) == np.minimum(z, 3)[:, None], axis=0)
            flags.append((lt, rt))
        g = int(np.argmax(hits))
        self.on_force_, self.off_force_ = float(on[g]), float(off[g])
        hands = [(lt[:, g], rt[:, g]) for lt, rt in flags]
        best = (-1.0, None)
        for cue in cues:
            l_on, l_off = _pairs(self._grid(cue), fractions)
            hits = np.zeros(len(l_on))
            for s, z, (lt, rt) in zip(S, Z, hands, strict=True):
                lifted = hysteresis_grid(self._cue(s, cue), l_on, l_off)
                hits += np.sum(_phases(lt[:, None], rt[:, None], lifted) == z[:, None], axis=0)
            k = int(np.argmax(hits))
            if hits[k] > best[0]:
                best = (float(hits[k]), (cue, float(l_on[k]), float(l_off[k])))
        self.lift_cue_, self.lift_on_, self.lift_off_ = best[1]
        self.train_accuracy_ = best[0] / sum(len(z) for z in Z)
        return self

    def save(self, path: str) -> None:
        """Write the kept thresholds to one npz (JSON metadata; the grids are not kept)."""
        if not hasattr(self, "on_force_"):
            raise ValueError("this ThresholdPhaseRule is not fitted yet: call fit first")
        save_model(path, self._KIND, self._SCHEMA, {}, {
            "on_force": self.on_force_, "off_force": self.off_force_, "lift_cue": self.lift_cue_,
            "lift_on": self.lift_on_, "lift_off": self.lift_off_,
            "train_accuracy": self.train_accuracy_})

    @classmethod
    def load(cls, path: str) -> ThresholdPhaseRule:
        """Read a rule written by :meth:`save`; it can ``predict`` at once (refitting uses the
        default grids).

        Raises
        ------
        ValueError
            Naming the file: another kind of file or invalid metadata.
        """
        _, meta = load_model(path, cls._KIND, cls._SCHEMA)
        rule = cls()
        rule.on_force_ = float(meta_scalar(meta, "on_force", path))
        rule.off_force_ = float(meta_scalar(meta, "off_force", path))
        rule.lift_cue_ = str(meta_choice(meta, "lift_cue", path, CUES))
        rule.lift_on_ = float(meta_scalar(meta, "lift_on", path))
        rule.lift_off_ = float(meta_scalar(meta, "lift_off", path))
        rule.train_accuracy_ = float(meta_scalar(meta, "train_accuracy", path, low=0.0,
                                                 high=1.0))
        return rule

    def predict(self, states: np.ndarray) -> np.ndarray:
        """Phases (T,) of one sensed sequence (T, 22), causal.

        Raises
        ------
        ValueError
            Not fitted, or ``states`` of a wrong shape.
        """
        if not hasattr(self, "on_force_"):
            raise ValueError("this ThresholdPhaseRule is not fitted yet: call fit first")
        s = self._check(states, "states")
        on, off = np.array([self.on_force_]), np.array([self.off_force_])
        lt = hysteresis_grid(s[:, SENSED_FORCE_COLUMNS[0]] * FORCE_SCALE, on, off)[:, 0]
        rt = hysteresis_grid(s[:, SENSED_FORCE_COLUMNS[1]] * FORCE_SCALE, on, off)[:, 0]
        lifted = hysteresis_grid(self._cue(s, self.lift_cue_), np.array([self.lift_on_]),
                                 np.array([self.lift_off_]))[:, 0]
        return _phases(lt, rt, lifted).astype(np.int64)
