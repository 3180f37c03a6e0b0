"""``NpdpSequencer``: picks the next motor primitive with a fitted NPDP policy (seed 5.5.2).

Ports (docs/ports.md):

- inputs ``features`` (d): continuous state features (e.g. box position and hand positions
  relative to the box); ``phase.belief`` (K): the phase estimator's belief;
  ``primitive.done`` (1): 1 when the running primitive has finished.
- outputs ``primitive.index`` (1): the chosen primitive, -1 before the first decision;
  ``primitive.trigger`` (1): a counter incremented at each new decision;
  ``primitive.probabilities`` (A): ``pi(a | s)`` at the last decision (zeros before);
  ``primitive.name`` (abstract ``str``): the chosen primitive's name ("" before).

NPDP state. The policy's prototype states are ``[features..., phase]``: the features in the
order of the ``features`` port, then the phase index as a discrete (Kronecker-delta) dimension,
the last one. ``phase_mode="most_likely"`` (default, as the seed's robot did) uses
``argmax(phase.belief)``; ``phase_mode="belief"`` replaces the delta by the belief,
``pi(a | s) = sum_i k(x, x_i) b[p_i] [pi_i = a] / sum_j k(x, x_j) b[p_j]``.

Timing. A periodic unrestricted update (``period``) decides: once at the first tick, and then
only when ``primitive.done`` is set *after* the running primitive was seen to start (``done``
low at a tick after the decision), so it never re-decides mid-primitive nor twice on the stale
``done`` of the previous primitive. If a consumer can start and finish a primitive within one
period, set ``start_timeout`` (s): the primitive then counts as started that long after the
decision. After a terminal primitive (the policy's ``terminal_actions``, e.g. a task primitive)
has finished, the trial is over and the sequencer holds its last output. An unconnected
``primitive.done`` counts as always done (the sequencer then decides at every tick). The
decision state lives in the Context (abstract state).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem, State

from models.npdp import KernelSpace, NPDPPolicyIteration
from models.validation import check_array

__all__ = ["NpdpSequencer", "SequencerState"]


class SequencerState(NamedTuple):
    """The sequencer's abstract state (immutable; replaced at each update)."""

    index: int = -1
    trigger: int = 0
    started: bool = False
    finished: bool = False
    decision_time: float = -np.inf
    probabilities: tuple[float, ...] = ()


class NpdpSequencer(LeafSystem):
    """Chooses motor primitives with an :class:`~models.npdp.NPDPPolicyIteration` policy.

    Parameters
    ----------
    policy : NPDPPolicyIteration or path
        A fitted policy, or the path of its ``save`` file (npz + JSON).
    n_features : int
        Size of the ``features`` input; the policy's states must have ``n_features + 1``
        columns (features, then the phase).
    n_phases : int
        Size of the ``phase.belief`` input.
    period : float
        Decision tick (s).
    phase_mode : {"most_likely", "belief"}
        How the phase enters the NPDP state (module docstring).
    start_timeout : float, optional
        Count a primitive as started this long after its decision even if ``done`` never
        dropped (default: wait for ``done`` low).
    name : str
        System name.
    """

    def __init__(self, policy: NPDPPolicyIteration | str | Path, *, n_features: int,
                 n_phases: int, period: float = 0.01, phase_mode: str = "most_likely",
                 start_timeout: float | None = None, name: str = "npdp_sequencer") -> None:
        super().__init__()
        if not isinstance(policy, NPDPPolicyIteration):
            policy = NPDPPolicyIteration.load(policy)
        if not hasattr(policy, "policy_"):
            raise ValueError("policy must be fitted (call fit() or pass a saved file)")
        d = policy.prototypes_.shape[1]
        if int(n_features) != d - 1:
            raise ValueError(f"n_features must be {d - 1} for this policy (its states have {d} "
                             f"columns: features then phase), got {n_features}")
        disc = [int(i) for i in policy.discrete_dims]
        if d - 1 not in disc:
            raise ValueError(f"the policy's last state dimension ({d - 1}) must be a discrete "
                             f"dimension (the phase), its discrete_dims are {disc}")
        if int(n_phases) < 1:
            raise ValueError(f"n_phases must be >= 1, got {n_phases}")
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period}")
        if phase_mode not in ("most_likely", "belief"):
            raise ValueError(f"phase_mode must be 'most_likely' or 'belief', got {phase_mode!r}")
        if phase_mode == "belief" and disc != [d - 1]:
            raise ValueError("phase_mode='belief' needs the phase to be the only discrete dim")
        self._policy = policy
        self._n_features = int(n_features)
        self._n_phases = int(n_phases)
        self._phase_mode = phase_mode
        self._start_timeout = np.inf if start_timeout is None else float(start_timeout)
        self._n_actions = len(policy.action_names_)
        self._terminal = {int(a) for a in policy.terminal_actions_}
        # soft-phase kernel over the continuous dimensions only
        self._cont_space = KernelSpace.build(policy.bandwidth_, [], d - 1, "bandwidth")
        self._proto_phase = policy.prototypes_[:, -1].astype(int)
        onehot = np.zeros((len(policy.policy_), self._n_actions))
        onehot[np.arange(len(policy.policy_)), policy.policy_] = 1.0
        self._onehot = onehot

        self._features = self.DeclareVectorInputPort("features", self._n_features)
        self._belief = self.DeclareVectorInputPort("phase.belief", self._n_phases)
        self._done = self.DeclareVectorInputPort("primitive.done", 1)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(SequencerState()))
        ticket = {self.abstract_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort("primitive.index", 1, self._calc_index,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("primitive.trigger", 1, self._calc_trigger,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("primitive.probabilities", self._n_actions,
                                     self._calc_probabilities, prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort("primitive.name", lambda: AbstractValue.Make(""),
                                       self._calc_name, prerequisites_of_calc=ticket)
        self.DeclarePeriodicUnrestrictedUpdateEvent(float(period), 0.0, self._update)
        self.set_name(name)

    # ------------------------------------------------------------------ properties
    @property
    def primitive_names(self) -> list[str]:
        """Names of the primitives, indexed like ``primitive.index``."""
        return list(self._policy.action_names_)

    @property
    def policy(self) -> NPDPPolicyIteration:
        """The fitted policy."""
        return self._policy

    def get_sequencer_state(self, context: Context) -> SequencerState:
        """The decision state held in ``context``."""
        return context.get_abstract_state(self._state_index).get_value()

    # ------------------------------------------------------------------ decisions
    def action_probabilities(self, features: np.ndarray, belief: np.ndarray) -> np.ndarray:
        """``pi(a | s)`` for one feature vector (d,) and phase belief (K,) -> (A,).

        Raises
        ------
        ValueError
            Naming ``features`` or ``phase.belief`` when it has the wrong size or holds NaN/inf
            (a NaN belief would otherwise silently pick phase 0 or give NaN probabilities).
        """
        features = check_array(features, "features", shape=(self._n_features,))
        belief = check_array(belief, "phase.belief", shape=(self._n_phases,))
        if self._phase_mode == "most_likely":
            x = np.append(features, float(np.argmax(belief)))
            return self._policy.action_probabilities(x[None, :])[0]
        b = np.clip(belief, 0.0, None)
        pb = np.where(self._proto_phase < len(b), b[np.minimum(self._proto_phase, len(b) - 1)],
                      0.0)
        z = self._cont_space.scaled(features[None, :]) - self._cont_space.scaled(
            self._policy.prototypes_[:, :-1])
        logk = -0.5 * np.sum(z**2, axis=1)
        w = np.exp(logk - logk.max()) * pb
        if w.sum() <= 0.0:
            raise ValueError("phase.belief puts no mass on any phase of the policy's prototypes")
        return (w / w.sum()) @ self._onehot

    def _update(self, context: Context, state: State) -> None:
        st = self.get_sequencer_state(context)
        if st.finished:
            return
        t = context.get_time()
        done = self._done.Eval(context)[0] >= 0.5 if self._done.HasValue(context) else True
        if st.index < 0:
            decide = True
        elif not st.started:
            started = (not done) or (t - st.decision_time >= self._start_timeout)
            if started:
                st = st._replace(started=True)
                state.get_mutable_abstract_state(self._state_index).set_value(st)
            decide = started and done
        else:
            decide = done
        if not decide:
            return
        if st.index >= 0 and st.index in self._terminal:
            state.get_mutable_abstract_state(self._state_index).set_value(
                st._replace(finished=True))
            return
        probs = self.action_probabilities(self._features.Eval(context),
                                          self._belief.Eval(context))
        new = SequencerState(index=int(np.argmax(probs)), trigger=st.trigger + 1, started=False,
                             finished=False, decision_time=t,
                             probabilities=tuple(float(p) for p in probs))
        state.get_mutable_abstract_state(self._state_index).set_value(new)

    # ------------------------------------------------------------------ outputs
    def _calc_index(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(self.get_sequencer_state(context).index))

    def _calc_trigger(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(self.get_sequencer_state(context).trigger))

    def _calc_probabilities(self, context: Context, output: BasicVector) -> None:
        p = self.get_sequencer_state(context).probabilities
        output.SetFromVector(np.asarray(p) if p else np.zeros(self._n_actions))

    def _calc_name(self, context: Context, output: AbstractValue) -> None:
        idx = self.get_sequencer_state(context).index
        output.set_value(self._policy.action_names_[idx] if idx >= 0 else "")
