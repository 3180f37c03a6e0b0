"""Scoring sampled rollouts of a phase model against demonstrations (planning value).

A fitted STARHMM (or ARHMM) is a simulator of the state and the phase
(:mod:`models.phase._sampling`). From each demonstration's first state and under its
demonstrated actions, a rollout samples the start phase (``p(z_0 | s_0)``), then every phase
and state. It is scored by whether its phase sequence, named by the learned-to-true
``mapping``, passes through exactly the demonstrated phase sequence (the order of distinct
consecutive phases), and whether it ends in the demonstrated final phase. A rollout that leaves
the order is put into one failure kind (:func:`rollout_failure`). The ground truth only scores
here. Pure numpy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.phase._sampling import rollout, rollout_batch
from models.validation import check_array, check_rng, check_scalar

__all__ = ["FAILURE_KINDS", "phase_runs", "rollout_failure", "rollout_scores"]

#: Failure kinds of a rollout, in the order :func:`rollout_failure` tests them.
FAILURE_KINDS = ("diverged", "start phase", "flicker", "stopped early", "went past the end",
                 "wrong branch", "other")


def _labels(labels: object, name: str) -> np.ndarray:
    arr = check_array(labels, name, ndim=1)
    if not np.all(arr == np.round(arr)):
        raise ValueError(f"{name} must hold integer phase labels")
    return arr.astype(np.int64)


def phase_runs(labels: object) -> tuple[np.ndarray, np.ndarray]:
    """Distinct consecutive labels and their run lengths.

    Parameters
    ----------
    labels : array_like of int, shape (T,)

    Returns
    -------
    values : ndarray of int, shape (R,)
        E.g. ``[0, 1, 3]`` for ``[0, 0, 1, 3, 3]``.
    lengths : ndarray of int, shape (R,)
        Steps of each run (``[2, 1, 2]``); they sum to T.
    """
    z = np.asarray(labels).astype(np.int64).ravel()
    if z.size == 0:
        return z, np.zeros(0, dtype=np.int64)
    starts = np.flatnonzero(np.r_[True, z[1:] != z[:-1]])
    return z[starts], np.diff(np.r_[starts, z.size])


def rollout_failure(sampled: object, demonstrated: object, flicker_steps: int = 2) -> str | None:
    """How a rollout's phase sequence leaves the demonstrated one (None if it does not).

    Parameters
    ----------
    sampled, demonstrated : array_like of int, shape (T,) and (T',)
        True-phase labels of the rollout (learned labels already mapped) and of the
        demonstration.
    flicker_steps : int
        Runs of at most this many steps count as a flicker.

    Returns
    -------
    str or None
        None if the distinct consecutive phases agree. Otherwise the first that applies:
        ``"start phase"`` (the first phase differs), ``"flicker"`` (the orders agree once the
        rollout's runs of at most ``flicker_steps`` steps are dropped), ``"stopped early"``
        (the rollout's order is a strict prefix of the demonstrated one), ``"went past the
        end"`` (the demonstrated order is a strict prefix of the rollout's), ``"wrong branch"``
        (at the first difference the rollout enters a phase the demonstration never visits,
        e.g. the other hand first), else ``"other"`` (e.g. a phase skipped, or a move back).
    """
    mine, lengths = phase_runs(_labels(sampled, "sampled"))
    ref, _ = phase_runs(_labels(demonstrated, "demonstrated"))
    flicker_steps = check_scalar(flicker_steps, "flicker_steps", kind=int, low=0)
    if mine.size == 0 or ref.size == 0:
        raise ValueError("sampled and demonstrated must not be empty")
    if np.array_equal(mine, ref):
        return None
    if mine[0] != ref[0]:
        return "start phase"
    if np.array_equal(phase_runs(mine[lengths > flicker_steps])[0], ref):
        return "flicker"
    n = min(mine.size, ref.size)
    if np.array_equal(mine[:n], ref[:n]):
        return "stopped early" if mine.size < ref.size else "went past the end"
    first = int(np.flatnonzero(mine[:n] != ref[:n])[0])
    return "wrong branch" if mine[first] not in ref else "other"


def _sampled_phases(model, states: np.ndarray, actions: np.ndarray, n_samples: int,
                    gen: np.random.Generator, state_noise_scale: float) -> list:
    """``n_samples`` rollouts' phases (T,) from ``states[0]`` under ``actions[:T - 1]``, drawn
    together (:func:`models.phase.rollout_batch`); if one diverges, drawn one at a time
    (:func:`models.phase.rollout`) with None for each that diverges."""
    T = len(states)
    try:
        with np.errstate(all="ignore"):
            _, sampled = rollout_batch(model, states[0], None, actions[:T - 1], n_samples, gen,
                                       state_noise_scale=state_noise_scale)
        return list(sampled)
    except ValueError:
        pass
    out = []
    for _ in range(n_samples):
        try:
            with np.errstate(all="ignore"):
                out.append(rollout(model, states[0], None, actions, T, gen,
                                   state_noise_scale=state_noise_scale)[1])
        except ValueError:
            out.append(None)
    return out


def rollout_scores(model, sequences: Sequence[tuple[np.ndarray, np.ndarray]],
                   phases: Sequence[np.ndarray], mapping: np.ndarray, n_samples: int,
                   rng: int | np.random.Generator | None = None, *,
                   state_noise_scale: float = 1.0) -> dict:
    """Sampled rollouts from each demonstration's start under its demonstrated actions.

    Parameters
    ----------
    model : STARHMM
        A fitted model (an ARHMM too).
    sequences : list of tuple
        ``(states (T, ds), actions (T, da))`` per demonstration.
    phases : list of ndarray of int, shape (T,)
        The demonstrations' true phases (scoring only).
    mapping : ndarray of int, shape (K,)
        True phase of each learned phase (:func:`models.phase.match_phases`).
    n_samples : int
        Rollouts per demonstration (>= 1).
    rng : int or Generator, optional
        Seed or generator of the rollouts (consumed in order).
    state_noise_scale : float
        As :func:`models.phase.rollout` (1: the fitted model as it is).

    Returns
    -------
    dict
        ``rollout_final_phase`` and ``rollout_order`` (shares of the rollouts ending in the
        demonstrated final phase and passing through exactly its phase order),
        ``n_rollouts``, ``rollout_failures`` (count per :data:`FAILURE_KINDS` entry, zeros
        included) and ``state_noise_scale``.
    """
    n_samples = check_scalar(n_samples, "n_samples", kind=int, low=1)
    mapping = _labels(mapping, "mapping")
    if len(sequences) != len(phases):
        raise ValueError(f"sequences and phases must have the same length, got "
                         f"{len(sequences)} and {len(phases)}")
    gen = check_rng(rng)
    final, order = [], []
    failures = dict.fromkeys(FAILURE_KINDS, 0)
    for (s, a), z in zip(sequences, phases, strict=True):
        z = _labels(z, "phases")
        for sampled in _sampled_phases(model, s, a, n_samples, gen, state_noise_scale):
            if sampled is None:  # the rolled state diverged: a failure
                final.append(False)
                order.append(False)
                failures["diverged"] += 1
                continue
            named = mapping[sampled]
            kind = rollout_failure(named, z)
            final.append(bool(named[-1] == z[-1]))
            order.append(kind is None)
            if kind is not None:
                failures[kind] += 1
    return {"rollout_final_phase": float(np.mean(final)), "rollout_order": float(np.mean(order)),
            "n_rollouts": len(final), "rollout_failures": failures,
            "state_noise_scale": float(state_noise_scale)}
