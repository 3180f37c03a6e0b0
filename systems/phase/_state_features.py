"""PhaseStateFeatures: the phase model's state vector computed online from the station's outputs.

The same 16 numbers as :func:`models.phase.demonstration_sequence` computes from a
logged demonstration (names in ``models.phase.STATE_NAMES``): palm positions in the box
frame, the three pairs' contact flags (force hysteresis, kept in the Context) and forces, the box
height above its first sample, the low-passed vibration energy and the box's world x, y.

Ports (docs/ports.md): inputs ``left_hand.pose``, ``right_hand.pose``, ``box.pose`` (7 each),
``contact.left_hand.box``, ``contact.right_hand.box``, ``contact.box.table`` (15 each) and
``vibration.window`` (N, oldest first); outputs ``phase.state`` (16) and
``phase.state_sampled`` (16, the ``phase.state`` of the latest update, from the Context).

Timing: an initialisation event latches the box height (``Simulator.Initialize``; without one,
the first periodic update does); a periodic discrete update (``period``, offset 0) keeps, in the
Context, the energy filter's value and the contact flags. The output is a direct function of the
inputs and that state, so a system updating at the same instants (the ``PhaseEstimator``) reads
the state of the current sample: at ``t_k`` the energy is ``0.75 e_{k-1} + 0.25 rms_k^2``, with
``rms_k`` over the ``rms_samples`` samples of the window *before* its newest one (the newest
sample is the one the sensor writes at ``t_k``: the demonstration log's RMS over a control
period ends just before it).

The update evaluates ``phase.state`` itself and keeps it: the estimator updating at the same
instant reads the same cached value, so the features are computed once per sample, and
``phase.state_sampled`` gives a logger what the estimator read without computing them again.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from models.dmp import quat_to_matrix_unchecked
from models.phase import (
    ENERGY_POLE,
    FORCE_SCALE,
    PAIRS,
    STATE_NAMES,
    hysteresis_step,
)
from models.validation import check_positive

__all__ = ["PhaseStateFeatures"]

_POSES = ("left_hand.pose", "right_hand.pose", "box.pose")


def _in_box_frame(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """``models.phase.relative_positions`` of world points (n, 3) for one box pose (7,),
    without its input checks (the station's poses are unit-quaternion poses): (n, 3) m."""
    return (points - box[:3]) @ quat_to_matrix_unchecked(box[3:])


class PhaseStateFeatures(LeafSystem):
    """Online phase-model state from the station (see the module docstring).

    Parameters
    ----------
    period : float
        Update period in seconds (the control period the demonstrations were logged at).
    window_size : int
        Samples N of the ``vibration.window`` input.
    rms_samples : int
        Samples per control period at the vibration sensor's rate (``period * rate``);
        ``1 <= rms_samples < window_size``.
    name : str
    """

    def __init__(self, period: float, window_size: int, rms_samples: int,
                 name: str = "phase_state") -> None:
        super().__init__()
        self._period = float(check_positive(period, "period"))
        if int(window_size) < 2 or not 1 <= int(rms_samples) < int(window_size):
            raise ValueError(f"need 1 <= rms_samples < window_size and window_size >= 2, got "
                             f"rms_samples={rms_samples}, window_size={window_size}")
        self._rms = slice(-int(rms_samples) - 1, -1)
        self._poses = [self.DeclareVectorInputPort(n, 7) for n in _POSES]
        self._contacts = [self.DeclareVectorInputPort(p, 15) for p in PAIRS]
        self._window = self.DeclareVectorInputPort("vibration.window", int(window_size))
        # [box height at the first update, energy filter value, started, 3 contact flags]
        self._xd = self.DeclareDiscreteState(np.zeros(6))
        self._sampled = self.DeclareDiscreteState(np.zeros(len(STATE_NAMES)))
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        # its inputs and state, not the time: a cached value stays valid across events at the
        # same instant that the simulator handles in separate steps
        self._output = self.DeclareVectorOutputPort(
            "phase.state", len(STATE_NAMES), self._calc_state,
            prerequisites_of_calc={self.all_input_ports_ticket(),
                                   self.discrete_state_ticket(self._xd)})
        self.DeclareStateOutputPort("phase.state_sampled", self._sampled)
        self.set_name(name)

    def _energy(self, context: Context, previous: float) -> float:
        w = self._window.Eval(context)[self._rms]
        return ENERGY_POLE * previous + (1.0 - ENERGY_POLE) * float(np.mean(w * w))

    def _flags(self, context: Context, previous: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Contact flags after this sample's forces (``contact_flag``'s hysteresis) and the
        normal forces (N) of the three pairs."""
        forces = np.array([c[1] if c[0] > 0 else 0.0
                           for c in (p.Eval(context) for p in self._contacts)])
        return hysteresis_step(previous > 0.5, forces).astype(float), forces

    def _initialize(self, context: Context, discrete_state: DiscreteValues) -> None:
        """Simulator initialisation: latch the box height; the filters start from zero."""
        discrete_state.set_value(self._xd, [self._poses[2].Eval(context)[2], 0, 1, 0, 0, 0])

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        """Keep this sample's filter values and flags, read from ``phase.state`` itself."""
        x = context.get_discrete_state(self._xd).value()
        out = self._output.Eval(context)
        z0 = x[0] if x[2] > 0.5 else self._poses[2].Eval(context)[2]
        discrete_state.set_value(self._xd, [z0, out[13], 1.0, *out[6:12:2]])
        discrete_state.set_value(self._sampled, out)

    def _calc_state(self, context: Context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._xd).value()
        z0, energy, started = x[:3]
        left, right, box = (p.Eval(context) for p in self._poses)
        out = np.empty(len(STATE_NAMES))
        out[:6] = _in_box_frame(np.stack([left[:3], right[:3]]), box).ravel()
        flags, forces = self._flags(context, x[3:6])
        out[6:12:2], out[7:12:2] = flags, forces / FORCE_SCALE
        out[12] = box[2] - (z0 if started > 0.5 else box[2])
        out[13] = self._energy(context, energy)
        out[14:16] = box[:2]
        output.SetFromVector(out)
