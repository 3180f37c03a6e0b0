"""Log-space inference for input-output HMMs with time-varying transition matrices.

Pure numpy core of :class:`models.phase.STARHMM` (fitting, filtering, smoothing, Viterbi and
the transition pruning); :class:`models.phase.OnlinePhaseFilter` runs a precomputed version of
:func:`filter_step` one step at a time. Several sequences are processed at once: they are padded
to a common length and stacked along a leading batch axis, so the (unavoidable) Python loop runs
over time steps only, not over sequences.

Conventions (every function here)
---------------------------------
For a batch of ``N`` sequences of (padded) length ``T`` with ``K`` hidden phases:

- ``log_pi`` (K,) or (N, K): log initial phase distribution p(z_0), or per sequence the
  unnormalised log p(z_0) + log p(s_0 | z_0) when the first state has an emission too.
- ``log_trans`` (N, T-1, K, K): ``log_trans[n, t, i, j] = log p(z_{t+1}=j | z_t=i, ...)``.
- ``log_emit`` (N, T-1, K): ``log_emit[n, t, j] = log p(s_{t+1} | s_t, a_t, z_{t+1}=j)``; the
  first state has no emission (the model conditions on it).
- Padding: for the steps ``t >= T_n - 1`` of a sequence of length ``T_n`` the caller sets
  ``log_trans`` to the log identity (0 on the diagonal, -inf elsewhere) and ``log_emit`` to 0;
  then the messages are carried unchanged and contribute nothing to the likelihood.

All messages are kept as log-probabilities normalised at every step (log-sum-exp), so very
long sequences neither underflow nor drift (docs/methods.md, section "Inference").
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "logsumexp",
    "forward",
    "backward",
    "posteriors",
    "viterbi",
    "filter_step",
    "pad_identity",
    "merge_short_runs",
]


def logsumexp(x: np.ndarray, axis: int) -> np.ndarray:
    """Numerically stable ``log(sum(exp(x), axis))``.

    Parameters
    ----------
    x : ndarray
        Log-values; ``-inf`` entries are allowed.
    axis : int
        Axis to reduce.

    Returns
    -------
    ndarray
        ``x`` reduced over ``axis``; ``-inf`` where every entry along ``axis`` is ``-inf``.
    """
    m = np.max(x, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(np.exp(x - m), axis=axis, keepdims=True)) + m
    return np.squeeze(out, axis=axis)


def pad_identity(n_phases: int) -> np.ndarray:
    """Log identity transition matrix, used on padded steps.

    Parameters
    ----------
    n_phases : int
        K.

    Returns
    -------
    ndarray, shape (K, K)
        0 on the diagonal, ``-inf`` elsewhere.
    """
    eye = np.full((n_phases, n_phases), -np.inf)
    np.fill_diagonal(eye, 0.0)
    return eye


def filter_step(
    log_belief: np.ndarray, log_trans: np.ndarray, log_emit: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One forward-filter step, batched over leading axes.

    Parameters
    ----------
    log_belief : ndarray, shape (..., K)
        Normalised log p(z_t | data up to t).
    log_trans : ndarray, shape (..., K, K)
        Log transition matrix for the step t -> t+1.
    log_emit : ndarray, shape (..., K)
        Log likelihood of s_{t+1} under each phase's dynamics.

    Returns
    -------
    log_belief_next : ndarray, shape (..., K)
        Normalised log p(z_{t+1} | data up to t+1).
    log_norm : ndarray, shape (...)
        log p(s_{t+1} | data up to t), the step's contribution to the log-likelihood.
    """
    pred = logsumexp(log_belief[..., :, None] + log_trans, axis=-2)
    joint = pred + log_emit
    log_norm = logsumexp(joint, axis=-1)
    return joint - log_norm[..., None], log_norm


def forward(
    log_pi: np.ndarray, log_trans: np.ndarray, log_emit: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Causal forward filter over a batch of sequences.

    Parameters
    ----------
    log_pi : ndarray, shape (K,) or (N, K)
        Log initial phase distribution (module docstring).
    log_trans : ndarray, shape (N, T-1, K, K)
        Log transition matrices per step.
    log_emit : ndarray, shape (N, T-1, K)
        Log emission of ``s_{t+1}`` per step and phase.

    Returns
    -------
    log_alpha : ndarray, shape (N, T, K)
        Normalised filtered log beliefs log p(z_t | s_0..t, a_0..t-1).
    log_lik : ndarray, shape (N,)
        Log-likelihood of each sequence, log p(s_1..T-1 | s_0, actions) (plus the first
        state's emission, ``logsumexp(log_pi)``, if ``log_pi`` carries one).
    """
    n_seq, n_trans, n_phases = log_emit.shape
    log_alpha = np.empty((n_seq, n_trans + 1, n_phases))
    norm0 = logsumexp(log_pi, axis=-1)
    log_alpha[:, 0] = log_pi - np.asarray(norm0)[..., None]
    log_lik = np.broadcast_to(norm0, (n_seq,)).astype(float)
    for t in range(n_trans):
        log_alpha[:, t + 1], norm = filter_step(log_alpha[:, t], log_trans[:, t], log_emit[:, t])
        log_lik += norm
    return log_alpha, log_lik


def backward(log_trans: np.ndarray, log_emit: np.ndarray) -> np.ndarray:
    """Backward messages, normalised at every step (only ratios over phases matter).

    Parameters
    ----------
    log_trans : ndarray, shape (N, T-1, K, K)
        Log transition matrices per step.
    log_emit : ndarray, shape (N, T-1, K)
        Log emission of ``s_{t+1}`` per step and phase.

    Returns
    -------
    log_beta : ndarray, shape (N, T, K)
        log p(s_t+1..T-1 | z_t, s_t) up to a per-step constant.
    """
    n_seq, n_trans, n_phases = log_emit.shape
    log_beta = np.zeros((n_seq, n_trans + 1, n_phases))
    for t in range(n_trans - 1, -1, -1):
        msg = logsumexp(log_trans[:, t] + (log_emit[:, t] + log_beta[:, t + 1])[:, None, :], axis=2)
        log_beta[:, t] = msg - logsumexp(msg, axis=1)[:, None]
    return log_beta


def posteriors(
    log_pi: np.ndarray, log_trans: np.ndarray, log_emit: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward-backward smoothing.

    Parameters
    ----------
    log_pi, log_trans, log_emit
        As :func:`forward`.

    Returns
    -------
    gamma : ndarray, shape (N, T, K)
        Smoothed p(z_t | whole sequence); each row sums to 1.
    xi : ndarray, shape (N, T-1, K, K)
        p(z_t = i, z_{t+1} = j | whole sequence); each (i, j) block sums to 1 (padded steps
        hold the carried-over diagonal; mask them with the sequence lengths).
    log_lik : ndarray, shape (N,)
        Log-likelihood of each sequence, nats (as :func:`forward`).
    """
    log_alpha, log_lik = forward(log_pi, log_trans, log_emit)
    log_beta = backward(log_trans, log_emit)
    log_gamma = log_alpha + log_beta
    log_gamma -= logsumexp(log_gamma, axis=2)[..., None]
    log_xi = (
        log_alpha[:, :-1, :, None]
        + log_trans
        + (log_emit + log_beta[:, 1:])[:, :, None, :]
    )
    log_xi -= logsumexp(log_xi.reshape(*log_xi.shape[:2], -1), axis=2)[..., None, None]
    return np.exp(log_gamma), np.exp(log_xi), log_lik


def viterbi(
    log_pi: np.ndarray, log_trans: np.ndarray, log_emit: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Most likely phase sequences (max-product in log space).

    Parameters
    ----------
    log_pi, log_trans, log_emit
        As :func:`forward`.

    Returns
    -------
    paths : ndarray of int, shape (N, T)
        Best phase sequence per sequence (padded steps repeat the last phase).
    log_prob : ndarray, shape (N,)
        Log joint probability of each best path with the observations.
    """
    n_seq, n_trans, n_phases = log_emit.shape
    delta = np.broadcast_to(log_pi, (n_seq, n_phases)).copy()
    back = np.empty((n_seq, n_trans, n_phases), dtype=np.int64)
    rows = np.arange(n_seq)
    for t in range(n_trans):
        scores = delta[:, :, None] + log_trans[:, t]
        back[:, t] = np.argmax(scores, axis=1)
        delta = np.take_along_axis(scores, back[:, t][:, None, :], axis=1)[:, 0] + log_emit[:, t]
    paths = np.empty((n_seq, n_trans + 1), dtype=np.int64)
    paths[:, -1] = np.argmax(delta, axis=1)
    log_prob = delta[rows, paths[:, -1]]
    for t in range(n_trans - 1, -1, -1):
        paths[:, t] = back[rows, t, paths[:, t + 1]]
    return paths, log_prob


def merge_short_runs(path: np.ndarray, min_length: int) -> np.ndarray:
    """A phase path with every run shorter than ``min_length`` steps merged into the run before.

    A run that starts the path is kept whatever its length. Merging repeats until no short run
    is left between longer ones, so a flicker between two phases at a contact event does not
    count as two transitions.

    Parameters
    ----------
    path : ndarray of int, shape (T,)
    min_length : int
        Shortest run kept (1 keeps the path as it is).

    Returns
    -------
    ndarray of int, shape (T,)

    Examples
    --------
    >>> merge_short_runs(np.array([0, 0, 0, 2, 1, 1, 1, 1]), 2)
    array([0, 0, 0, 0, 1, 1, 1, 1])
    """
    z = np.asarray(path).astype(np.int64, copy=True)
    if int(min_length) < 1:
        raise ValueError(f"min_length must be >= 1, got {min_length!r}")
    if len(z) == 0:
        return z
    edges = np.flatnonzero(np.diff(z)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [len(z)]])
    for a, b in zip(starts[1:], stops[1:], strict=True):
        if b - a < int(min_length):
            z[a:b] = z[a - 1]
    return z
