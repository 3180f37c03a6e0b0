"""Planning primitive sequences with NPDP policy iteration on the learned multi-phase model.

:class:`TaskPlanner` learns a high-level policy ``pi(M | s, p)`` over a primitive library [1]_:

1. prototypes: from each start state, every applicable primitive sequence is executed on the
   phase model with maximum-likelihood transitions (most likely phase, mean state), depth first,
   until a task primitive (which ends the trial) or ``max_depth`` primitives; every visited
   extended state (planning features, phase) is a prototype;
2. transitions: from every prototype, every applicable primitive is executed ``n_samples``
   times on the *stochastic* model, so the transition matrix includes how often the primitive
   fails to reach its phase; rewards come from the sampled state paths;
3. :class:`models.npdp.NPDPPolicyIteration` with a squared-exponential kernel on the planning
   features and a Kronecker delta on the phase, to convergence.

A transition primitive applies in its source phase only; a task primitive in every phase.
Instead of the model, a ``sampler`` can supply the transitions (e.g. a simulator run from the
prototypes), to compare the policies the two give.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 5.5.1.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from models.dmp import Primitive
from models.npdp import NPDPPolicyIteration
from models.sequencing._library_learning import LibraryEntry
from models.sequencing._model_execution import initial_phase, phase_actions, rollout_batch
from models.validation import check_array, check_rng

__all__ = ["Prototype", "TaskPlanner", "applicable_primitives", "expand_prototypes"]

#: ``sampler(prototype_index, primitive_index, n_samples, rng) -> (paths, phases)``: state
#: paths (m, T + 1, ds) and the phase after the primitive (m,)
TransitionSampler = Callable[[int, int, int, np.random.Generator], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Prototype:
    """A prototype state and how it is reached.

    Attributes
    ----------
    state : ndarray, shape (ds,)
        Phase-model state.
    phase : int
    start : int
        Index of the start state it was expanded from.
    prefix : tuple of int
        The primitives executed from that start state to reach it.
    """

    state: np.ndarray
    phase: int
    start: int
    prefix: tuple[int, ...]


def applicable_primitives(entries: Sequence[LibraryEntry], phase: int) -> list[int]:
    """Indices of the primitives executable in ``phase`` (its transitions and the tasks)."""
    return [a for a, e in enumerate(entries) if e.is_task or e.source == int(phase)]


def expand_prototypes(model, primitives: Sequence[Primitive], entries: Sequence[LibraryEntry],
                      start_states: np.ndarray, dt: float, settle_steps: int,
                      max_depth: int = 5,
                      planning_columns: Sequence[int] | None = None) -> list[Prototype]:
    """Every state the maximum-likelihood model visits under every applicable primitive sequence.

    Parameters
    ----------
    model : STARHMM
    primitives, entries : sequences of the same length
        The library and where each primitive applies.
    start_states : ndarray, shape (n_starts, ds)
    dt : float
        Control period (s).
    settle_steps : int
        Hold steps after each primitive.
    max_depth : int
        Longest primitive sequence expanded.
    planning_columns : sequence of int, optional
        With them, a prototype whose planning features and phase repeat an earlier one's is
        dropped (the two would be one NPDP state).

    Returns
    -------
    list of Prototype
        Start states first; a sequence stops at a task primitive, at ``max_depth``, or when a
        primitive leads back into a phase the sequence has already visited (a primitive that
        leaves the phase unchanged included): the sequences follow the phase graph without
        its cycles.
    """
    starts = check_array(start_states, "start_states", shape=(None, model.n_states_in_),
                         min_rows=1)
    out: list[Prototype] = []
    for n, s0 in enumerate(starts):
        stack = [Prototype(s0.copy(), initial_phase(model, s0), n, ())]
        visited = {(): {stack[0].phase}}
        while stack:
            node = stack.pop()
            out.append(node)
            if len(node.prefix) >= int(max_depth):
                continue
            for a in applicable_primitives(entries, node.phase):
                if entries[a].is_task:
                    continue
                acts = phase_actions(primitives[a], node.state, dt, settle_steps)
                S, Z = rollout_batch(model, node.state, node.phase, acts, 1, deterministic=True)
                if int(Z[0, -1]) in visited[node.prefix]:
                    continue
                child = Prototype(S[0, -1], int(Z[0, -1]), n, node.prefix + (a,))
                visited[child.prefix] = visited[node.prefix] | {child.phase}
                stack.append(child)
    if planning_columns is None:
        return out
    seen, unique = set(), []
    for p in out:
        key = (np.asarray(p.state, float)[list(planning_columns)].tobytes(), p.phase)
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


class TaskPlanner:
    """High-level policy for one task by NPDP policy iteration on the multi-phase model.

    Parameters
    ----------
    task : LiftTask or PushLeftTask
        Reward and discount (:func:`models.sequencing.make_task`).
    planning_columns : sequence of int
        Columns of the phase-model state that the kernel compares (e.g. box position and the
        hands relative to the box).
    bandwidth : float or sequence of float
        Kernel standard deviations of the planning features (m).
    n_samples : int
        Stochastic model executions per prototype and primitive.
    dt : float
        Control period of the model and the primitives (s).
    settle_time : float
        Hold time after each primitive (s), as the sequencer waits for the phase to settle.
    max_depth : int
        Longest primitive sequence sampled for prototypes.
    max_iter : int
        Policy-iteration steps.
    state_noise_scale : float
        Factor (>= 0) on the phase model's sampled state noise in the stochastic executions
        (:func:`models.phase.rollout_batch`; the level columns keep theirs). 1 samples the
        fitted model as it is; on sensed states most of the fitted noise is sensor noise,
        which a rollout integrates into a drift (:func:`models.phase.rollout`).
    random_state : int or numpy.random.Generator, optional

    Attributes
    ----------
    prototypes_ : list of Prototype
    policy_ : NPDPPolicyIteration
        Fitted; its states are the planning features followed by the phase.
    action_names_ : list of str
    """

    def __init__(self, task, planning_columns: Sequence[int], *,
                 bandwidth: float | Sequence[float] = 0.03, n_samples: int = 8,
                 dt: float = 0.01, settle_time: float = 0.3, max_depth: int = 5,
                 max_iter: int = 50, state_noise_scale: float = 1.0,
                 random_state: int | np.random.Generator | None = None) -> None:
        self.task = task
        self.planning_columns = planning_columns
        self.bandwidth = bandwidth
        self.n_samples = n_samples
        self.dt = dt
        self.settle_time = settle_time
        self.max_depth = max_depth
        self.max_iter = max_iter
        self.state_noise_scale = state_noise_scale
        self.random_state = random_state

    def extended(self, states: np.ndarray, phases: np.ndarray) -> np.ndarray:
        """Planning features and phase, shape (n, len(planning_columns) + 1)."""
        S = np.atleast_2d(np.asarray(states, float))
        return np.column_stack([S[:, list(self.planning_columns)],
                                np.asarray(phases, float).reshape(-1)])

    def settle_steps(self) -> int:
        """Hold steps after each primitive."""
        return int(round(float(self.settle_time) / float(self.dt)))

    def model_sampler(self, model, primitives: Sequence[Primitive]) -> TransitionSampler:
        """Transitions from the phase model: stochastic rollouts of each primitive."""
        def sample(i: int, a: int, m: int, rng: np.random.Generator):
            proto = self.prototypes_[i]
            acts = phase_actions(primitives[a], proto.state, self.dt, self.settle_steps())
            S, Z = rollout_batch(model, proto.state, proto.phase, acts, m, rng,
                                 state_noise_scale=self.state_noise_scale)
            return S, Z[:, -1]

        return sample

    def expand(self, model, primitives: Sequence[Primitive], entries: Sequence[LibraryEntry],
               start_states: np.ndarray) -> list[Prototype]:
        """:func:`expand_prototypes` with this planner's settings (independent of the task)."""
        return expand_prototypes(model, primitives, entries, start_states, self.dt,
                                 self.settle_steps(), self.max_depth,
                                 planning_columns=self.planning_columns)

    def fit(self, model, primitives: Sequence[Primitive], entries: Sequence[LibraryEntry],
            start_states: np.ndarray, sampler: TransitionSampler | None = None,
            prototypes: Sequence[Prototype] | None = None) -> TaskPlanner:
        """Sample prototypes, draw transitions and run policy iteration.

        Parameters
        ----------
        model : STARHMM
            The fitted phase model.
        primitives : sequence of Primitive
        entries : sequence of LibraryEntry
            Where each primitive applies (same order).
        start_states : ndarray, shape (n_starts, ds)
            Phase-model states the trials start from.
        sampler : callable, optional
            ``sampler(prototype_index, primitive_index, n_samples, rng) -> (paths (m, T+1, ds),
            phases (m,))``; default :meth:`model_sampler`.
        prototypes : sequence of Prototype, optional
            The result of :func:`expand_prototypes` for this model, library, start states and
            this planner's ``dt``, settle steps, ``max_depth`` and ``planning_columns`` (it does
            not depend on the task, so planners of several tasks can share one expansion);
            default: expanded here.

        Returns
        -------
        self
        """
        if len(primitives) != len(entries):
            raise ValueError(f"primitives and entries must have the same length, got "
                             f"{len(primitives)} and {len(entries)}")
        if int(self.n_samples) < 1:
            raise ValueError(f"n_samples must be >= 1, got {self.n_samples!r}")
        rng = check_rng(self.random_state)
        if prototypes is None:
            prototypes = self.expand(model, primitives, entries, start_states)
        self.prototypes_ = list(prototypes)
        states = np.array([p.state for p in self.prototypes_])
        phases = np.array([p.phase for p in self.prototypes_])
        ext = self.extended(states, phases)
        # prototypes with the same extended state are one NPDP state: keep the first (a
        # sampler indexes the prototypes of expand_prototypes, so they must all be distinct)
        if len(np.unique(ext, axis=0)) != len(ext):
            raise ValueError("two prototypes share their planning features and phase; "
                             "expand_prototypes(..., planning_columns=...) drops such repeats")
        draw = sampler if sampler is not None else self.model_sampler(model, primitives)
        index = {row.tobytes(): i for i, row in enumerate(ext)}
        terminal = [a for a, e in enumerate(entries) if e.is_task]
        mask = np.zeros((len(ext), len(entries)), dtype=bool)
        for i, p in enumerate(phases):
            mask[i, applicable_primitives(entries, p)] = True
        m = int(self.n_samples)

        def npdp_sampler(x: np.ndarray, a: int, gen: np.random.Generator):
            paths, end_phase = draw(index[x.tobytes()], a, m, gen)
            nxt = self.extended(paths[:, -1], end_phase)
            return nxt, np.zeros(m, dtype=bool), self.task.reward(paths, a in terminal)

        d = len(self.planning_columns)
        bw = np.broadcast_to(np.asarray(self.bandwidth, float), (d,))
        self.policy_ = NPDPPolicyIteration(
            bw, self.task.gamma, discrete_dims=[d], n_samples=m, max_iter=self.max_iter,
            unmatched="terminal", random_state=rng,
        ).fit(ext, [p.name for p in primitives], npdp_sampler, terminal_actions=terminal,
              action_mask=mask)
        self.action_names_ = list(self.policy_.action_names_)
        return self

    def sequences(self) -> dict[tuple[str, ...], int]:
        """How often each greedy primitive sequence from the start prototypes occurs.

        Follows the prototypes' own policy along their expansion tree (the primitives chosen at
        each prototype) from every start state, until a task primitive or an unexpanded state.
        """
        if not hasattr(self, "policy_"):
            raise ValueError("TaskPlanner is not fitted: call fit first")
        by_path = {(p.start, p.prefix): i for i, p in enumerate(self.prototypes_)}
        counts: dict[tuple[str, ...], int] = {}
        for (start, prefix), i in by_path.items():
            if prefix:
                continue
            seq, path = [], ()
            while i is not None:
                a = int(self.policy_.policy_[i])
                seq.append(self.action_names_[a])
                path = path + (a,)
                i = by_path.get((start, path))
            counts[tuple(seq)] = counts.get(tuple(seq), 0) + 1
        return counts
