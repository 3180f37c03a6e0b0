"""``NpdpSequencer``: picks the next motor primitive with a fitted NPDP policy.

The high-level policy of the thesis ([1]_, section 5.5.2) run in a diagram.

Ports (docs/ports.md):

- inputs ``features`` (d): continuous state features (e.g. box position and hand positions
  relative to the box); ``phase.belief`` (K): the phase estimator's belief;
  ``primitive.done`` (1): 1 when the running primitive has finished.
- outputs ``primitive.index`` (1): the chosen primitive, -1 before the first decision;
  ``primitive.trigger`` (1): a counter incremented at each new decision;
  ``primitive.probabilities`` (A): ``pi(a | s)`` at the last decision (zeros before);
  ``primitive.name`` (abstract ``str``): the chosen primitive's name ("" before);
  ``trial.finished`` (1): 1 once a terminal primitive has finished (0 before), for a simulation
  monitor that stops the trial.

The pair ``primitive.index``, ``primitive.trigger`` records every decision: each decision holds
its index at least until the chosen primitive has run, so a ``LogVectorOutput`` of both (at the
decision period or faster) shows each chosen index, and the trigger's increments tell repeated
choices of the same primitive apart.

NPDP state. The policy's prototype states are ``[features..., phase]``: the features in the
order of the ``features`` port, then the phase index as a discrete (Kronecker-delta) dimension,
the last one. ``phase_mode="most_likely"`` (default, as the thesis' robot did) uses
``argmax(phase.belief)``; if the policy has no prototype in that phase (a phase the task's
demonstrations never reached), it uses the most likely phase that has prototypes, and raises
``ValueError`` only if no phase of the belief has any. ``phase_mode="belief"`` replaces the delta
by the belief, ``pi(a | s) = sum_i k(x, x_i) b[p_i] [pi_i = a] / sum_j k(x, x_j) b[p_j]``.

Timing. A periodic unrestricted update (``period``) decides; the decision state lives in the
Context (abstract state, :class:`SequencerState`). The rules:

- The first decision is taken at the first tick with ``t >= settle_time``.
- Each later decision waits until the running primitive was seen to start (``primitive.done``
  low at a tick after the decision, or ``start_timeout`` seconds after the decision if set, for a
  consumer that can start and finish a primitive within one period) and then until
  ``primitive.done`` has stayed high for ``settle_time`` seconds (checked at the ticks; 0 decides
  at the first tick it is high). So it never re-decides mid-primitive nor on the stale ``done``
  of the previous primitive, and with a ``settle_time`` longer than the phase estimator's lag the
  belief reflects the outcome of the primitive that just ended.
- When a terminal primitive (the policy's ``terminal_actions``, e.g. a task primitive) has
  finished, by the same rule, the trial is over: ``trial.finished`` becomes 1 and the sequencer
  holds its last outputs.
- An unconnected ``primitive.done`` counts as always done (the sequencer then decides at every
  tick, after the settling time).

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Section 5.5.2.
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

_TIME_TOL = 1e-9  # s, tick times are sums of periods


class SequencerState(NamedTuple):
    """The sequencer's abstract state (immutable; replaced at each update).

    Attributes
    ----------
    index : int
        The chosen primitive, -1 before the first decision.
    trigger : int
        Number of decisions so far.
    started : bool
        The chosen primitive was seen to start.
    finished : bool
        A terminal primitive has finished: the trial is over.
    decision_time : float
        Time of the last decision (s).
    probabilities : tuple of float
        ``pi(a | s)`` at the last decision.
    done_since : float
        Tick time from which ``primitive.done`` has been high since the start (s; ``inf`` while
        it is low or the primitive has not started).
    phase : int
        The phase used at the last decision (``"most_likely"`` mode; -1 in ``"belief"`` mode).
    """

    index: int = -1
    trigger: int = 0
    started: bool = False
    finished: bool = False
    decision_time: float = -np.inf
    probabilities: tuple[float, ...] = ()
    done_since: float = np.inf
    phase: int = -1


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
    settle_time : float
        Seconds ``primitive.done`` must stay high before the next decision (and the time of
        the first decision); module docstring.
    name : str
        System name.

    Examples
    --------
    A two-action policy ("right" moves x by one, "stop" ends the trial) and one decision:

    >>> import numpy as np
    >>> from pydrake.systems.analysis import Simulator
    >>> from models.npdp import NPDPPolicyIteration
    >>> def sampler(state, action, rng):
    ...     return np.array([[min(state[0] + (action == 0), 2.0), 0.0]])
    >>> def reward(state, action):
    ...     return 10.0 if (action == 1 and state[0] == 2) else -1.0
    >>> prototypes = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    >>> policy = NPDPPolicyIteration(0.3, 0.9, discrete_dims=[1], n_samples=1).fit(
    ...     prototypes, ["right", "stop"], sampler, reward, terminal_actions=["stop"])
    >>> sequencer = NpdpSequencer(policy, n_features=1, n_phases=1, settle_time=0.05)
    >>> simulator = Simulator(sequencer)
    >>> context = simulator.get_mutable_context()
    >>> _ = sequencer.GetInputPort("features").FixValue(context, [0.0])
    >>> _ = sequencer.GetInputPort("phase.belief").FixValue(context, [1.0])
    >>> _ = sequencer.GetInputPort("primitive.done").FixValue(context, [1.0])
    >>> _ = simulator.AdvanceTo(0.045)
    >>> sequencer.GetOutputPort("primitive.name").Eval(context)
    ''
    >>> _ = simulator.AdvanceTo(0.055)  # the first decision, at t = settle_time
    >>> sequencer.GetOutputPort("primitive.name").Eval(context)
    'right'
    >>> sequencer.GetOutputPort("primitive.trigger").Eval(context)
    array([1.])
    """

    def __init__(self, policy: NPDPPolicyIteration | str | Path, *, n_features: int,
                 n_phases: int, period: float = 0.01, phase_mode: str = "most_likely",
                 start_timeout: float | None = None, settle_time: float = 0.0,
                 name: str = "npdp_sequencer") -> None:  # fmt: skip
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
        if not (np.isfinite(settle_time) and settle_time >= 0):
            raise ValueError(f"settle_time must be a finite number >= 0 (s), got {settle_time}")
        self._policy = policy
        self._n_features = int(n_features)
        self._n_phases = int(n_phases)
        self._phase_mode = phase_mode
        self._start_timeout = np.inf if start_timeout is None else float(start_timeout)
        self._settle = float(settle_time)
        self._n_actions = len(policy.action_names_)
        self._terminal = {int(a) for a in policy.terminal_actions_}
        # soft-phase kernel over the continuous dimensions only
        self._cont_space = KernelSpace.build(policy.bandwidth_, [], d - 1, "bandwidth")
        self._proto_phase = policy.prototypes_[:, -1].astype(int)
        self._has_prototypes = np.isin(np.arange(self._n_phases), self._proto_phase)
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
        self.DeclareVectorOutputPort("trial.finished", 1, self._calc_finished,
                                     prerequisites_of_calc=ticket)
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

    @property
    def settle_time(self) -> float:
        """Seconds ``primitive.done`` must stay high before a decision."""
        return self._settle

    def get_sequencer_state(self, context: Context) -> SequencerState:
        """The decision state held in ``context``."""
        return context.get_abstract_state(self._state_index).get_value()

    # ------------------------------------------------------------------ decisions
    def decision_phase(self, belief: np.ndarray) -> int:
        """The phase used in ``"most_likely"`` mode: the most likely one with prototypes.

        Raises
        ------
        ValueError
            If ``phase.belief`` has the wrong size or NaN/inf, or no phase has prototypes.
        """
        belief = check_array(belief, "phase.belief", shape=(self._n_phases,))
        for phase in np.argsort(-belief, kind="stable"):  # ties: the lowest index, as argmax
            if self._has_prototypes[phase]:
                return int(phase)
        raise ValueError(f"the policy has no prototype in any of the {self._n_phases} phases of "
                         f"phase.belief (its prototypes' phases are "
                         f"{sorted(set(self._proto_phase.tolist()))})")  # fmt: skip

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
            x = np.append(features, float(self.decision_phase(belief)))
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

    def _ready(self, st: SequencerState, t: float, done: bool) -> tuple[SequencerState, bool]:
        """Track the start and the settling of the running primitive; True: decide now."""
        if st.index < 0:
            return st, t >= self._settle - _TIME_TOL
        if not st.started and ((not done) or t - st.decision_time >= self._start_timeout):
            st = st._replace(started=True)
        if not (st.started and done):
            return (st._replace(done_since=np.inf) if st.done_since != np.inf else st), False
        if st.done_since == np.inf:
            st = st._replace(done_since=t)
        return st, t - st.done_since >= self._settle - _TIME_TOL

    def _update(self, context: Context, state: State) -> None:
        old = self.get_sequencer_state(context)
        if old.finished:
            return
        t = context.get_time()
        done = self._done.Eval(context)[0] >= 0.5 if self._done.HasValue(context) else True
        st, decide = self._ready(old, t, done)
        if decide and st.index in self._terminal:
            st = st._replace(finished=True)
        elif decide:
            features, belief = self._features.Eval(context), self._belief.Eval(context)
            probs = self.action_probabilities(features, belief)
            phase = self.decision_phase(belief) if self._phase_mode == "most_likely" else -1
            st = SequencerState(index=int(np.argmax(probs)), trigger=st.trigger + 1,
                                decision_time=t, probabilities=tuple(float(p) for p in probs),
                                phase=phase)  # fmt: skip
        if st != old:
            state.get_mutable_abstract_state(self._state_index).set_value(st)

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

    def _calc_finished(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, 1.0 if self.get_sequencer_state(context).finished else 0.0)
