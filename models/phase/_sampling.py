"""Rolling a fitted phase model forward: the multi-phase model as a simulator.

At every step the phase moves by the model's transition distribution given the current state
(and action), then the state by the new phase's linear-Gaussian dynamics. Two samplers share
one noise model (:func:`noise_factors`, with its ``state_noise_scale``):

- :func:`rollout`, one rollout under a controller (a callable of the state, or fixed actions),
  with every step's inputs checked: :meth:`models.phase.STARHMM.sample` and the rollout scores;
- :func:`rollout_batch`, many rollouts at once under fixed actions, vectorised over the samples:
  the NPDP sequencer's next-state samples (``models.sequencing``).

Pure numpy.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from models.phase._sequence_checks import MAGNITUDE_LIMIT
from models.validation import (
    check_array,
    check_flag,
    check_magnitude,
    check_memory,
    check_rng,
    check_scalar,
)

__all__ = ["noise_factors", "rollout", "rollout_batch", "start_distribution"]


def noise_factors(model, state_noise_scale: float = 1.0) -> np.ndarray:
    """Per-phase factors of the sampled one-step state noise.

    Parameters
    ----------
    model : STARHMM
        A fitted model (``covariances_`` of shape (k, ds, ds)).
    state_noise_scale : float
        Factor (>= 0) on the noise of the auto-regressed columns. The level columns keep
        theirs: their noise is a spread about the phase's level, which does not accumulate
        over a rollout (and they are uncorrelated with the other columns, so scaling rows of
        the factor scales exactly those columns' noise).

    Returns
    -------
    ndarray, shape (k, ds, ds)
        ``L[z]`` with ``L[z] @ L[z].T`` the covariance of a step's noise in phase ``z``:
        ``D @ covariances_[z] @ D`` with ``D = diag(scale, 1 on the level columns)``.

    Raises
    ------
    ValueError
        If ``state_noise_scale`` is negative or not finite.
    """
    scale = check_scalar(state_noise_scale, "state_noise_scale", low=0.0)
    chol = np.linalg.cholesky(model.covariances_)
    if scale == 1.0:
        return chol
    factor = np.full(model.n_states_in_, float(scale))
    factor[np.asarray(getattr(model, "level_columns_", []), dtype=int)] = 1.0
    return chol * factor[None, :, None]


def start_distribution(model, initial_state: np.ndarray) -> np.ndarray:
    """``p(z_0 | s_0)``: the start prior weighed by the first state's level emission.

    Parameters
    ----------
    model : STARHMM
        A fitted model.
    initial_state : ndarray, shape (ds,)

    Returns
    -------
    ndarray, shape (k,)
        Probabilities summing to 1.

    Raises
    ------
    ValueError
        If the state is impossible under every phase.
    """
    s0 = check_array(initial_state, "initial_state", shape=(model.n_states_in_,))
    with np.errstate(divide="ignore"):
        log_start = np.log(model.startprob_) + model.initial_log_likelihood(s0[None, :])[0]
    if not np.isfinite(log_start.max()) or np.any(np.isnan(log_start)):
        raise ValueError("initial_state is impossible under every phase (its level columns"
                         " are too far from every phase's level)")
    start = np.exp(log_start - log_start.max())
    return start / start.sum()


def rollout(
    model,
    initial_state: np.ndarray,
    phase: int | None,
    controller: Callable[[int, np.ndarray], np.ndarray] | np.ndarray,
    n_steps: int,
    rng: int | np.random.Generator | None = None,
    *,
    features_fn: Callable[[np.ndarray], np.ndarray] | None = None,
    deterministic: bool = False,
    state_noise_scale: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample phases and states from a fitted STARHMM.

    Parameters
    ----------
    model : STARHMM
        A fitted model.
    initial_state, phase, controller, n_steps, rng, features_fn, deterministic
        As :meth:`models.phase.STARHMM.sample`.
    state_noise_scale : float
        Factor (>= 0) on the sampled dynamics noise of the auto-regressed columns
        (:func:`noise_factors`). 1 samples the fitted model as it is. Why less: the dynamics
        covariance is the one-step residual of *measured* states, and on sensed data most of it
        is white sensor noise (e.g. the tracker's, in the hands' positions relative to the box:
        their residual std grows 2.9-3.0 times from 1x to 3x sensor noise, so at least about 90 %
        of its variance is sensor noise; and its lag-1 autocorrelation is near -0.3, where
        white measurement noise alone gives -0.5). In the measured system that noise does not
        accumulate, but added at every step of a rollout it does: a random walk (2 mm per
        10 ms step reaches about 27 mm after 190 steps), so the rolled state drifts away from
        where the demonstrated actions put it. A factor below 1 samples only a part of the
        residual as process noise. The phases are always sampled.

    Returns
    -------
    states : ndarray, shape (n_steps, ds)
    phases : ndarray of int, shape (n_steps,)
    actions : ndarray, shape (n_steps - 1, da)
        As :meth:`models.phase.STARHMM.sample`.

    Raises
    ------
    ValueError
        On bad arguments, or if the sampled state diverges (unstable learned dynamics).
    """
    if not hasattr(model, "dynamics_"):
        raise ValueError("this STARHMM is not fitted yet: call fit first")
    ds, da, k = model.n_states_in_, model.n_actions_in_, model.n_phases
    s0 = check_magnitude(check_array(initial_state, "initial_state", shape=(ds,)),
                         "initial_state", limit=MAGNITUDE_LIMIT)
    n_steps = check_scalar(n_steps, "n_steps", kind=int, low=1)
    check_memory(8.0 * n_steps * (ds + da + 1), f"sample with n_steps={n_steps}")
    deterministic = check_flag(deterministic, "deterministic")
    chol = noise_factors(model, state_noise_scale)
    if phase is not None:
        phase = check_scalar(phase, "phase", kind=int)
    if model.uses_features_ and features_fn is None:
        raise ValueError("this model was fit with features: pass features_fn(state)")
    if features_fn is not None and not callable(features_fn):
        raise TypeError(f"features_fn must be callable, got {type(features_fn).__name__}")
    if not callable(controller):
        acts = check_array(controller, "controller", ndim=2, min_rows=int(n_steps) - 1)
        if acts.shape[1] != da:
            raise ValueError(f"controller actions must have shape (n, {da}), got {acts.shape}")
        check_magnitude(acts, "controller", limit=MAGNITUDE_LIMIT)
    gen = check_rng(rng)
    states, phases = np.empty((int(n_steps), ds)), np.empty(int(n_steps), dtype=np.int64)
    actions = np.empty((max(int(n_steps) - 1, 0), da))
    states[0] = s0
    if phase is None:
        start = start_distribution(model, s0)
        phases[0] = np.argmax(start) if deterministic else gen.choice(k, p=start)
    elif not 0 <= int(phase) < k:
        raise ValueError(f"phase must lie in [0, {k}), got {phase}")
    else:
        phases[0] = int(phase)
    for t in range(int(n_steps) - 1):
        s = states[t]
        a = controller(t, s.copy()) if callable(controller) else acts[t]
        actions[t] = check_magnitude(check_array(a, "controller(t, state)", shape=(da,)),
                                     "controller(t, state)", limit=MAGNITUDE_LIMIT)
        f = s if features_fn is None else check_array(
            features_fn(s), "features_fn(state)", shape=(model.n_features_in_,))
        phi = model._phi(model._raw_features((s, actions[t][None, :], f[None, :])))[0]
        probs = np.exp(model.transitions_.log_matrices(phi)[phases[t]])
        if not np.all(np.isfinite(probs)) or not probs.sum() > 0:
            raise ValueError(f"the transition probabilities at step {t} are not finite (state "
                             "too far from the training data)")
        probs /= probs.sum()
        z = int(np.argmax(probs)) if deterministic else int(gen.choice(k, p=probs))
        x = np.concatenate([s[model.regressor_columns_], actions[t], [1.0]])
        mean = model.dynamics_[z] @ x
        noise = 0.0 if deterministic else chol[z] @ gen.standard_normal(ds)
        states[t + 1], phases[t + 1] = mean + noise, z
        if not np.all(np.abs(states[t + 1]) <= MAGNITUDE_LIMIT):  # NaN fails too
            raise ValueError(f"the sampled state diverged at step {t + 1} (unstable dynamics)")
    return states, phases, actions



def _transition_inputs(model, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """The model's standardised transition features of rollout states (``model._phi`` of
    ``model._raw_features``) without their input checks: the rollout made these states and
    checks each step's for finiteness."""
    if not model.state_dependent:
        return np.ones((len(states), 1))
    f = states if model.feature_map is None else model.feature_map(states)
    raw = np.hstack([f, actions]) if model.transition_actions else f
    return np.hstack([(raw - model.feature_mean_) / model.feature_scale_,
                      np.ones((len(states), 1))])


def rollout_batch(model, state: np.ndarray, phase: int | None, actions: np.ndarray,
                  n_samples: int,
                  rng: int | np.random.Generator | None = None, deterministic: bool = False,
                  state_noise_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Roll the phase model forward under fixed actions, ``n_samples`` times at once.

    Parameters
    ----------
    model : STARHMM
        Fitted.
    state : ndarray, shape (ds,)
        Start state.
    phase : int or None
        Start phase; None: each sample's drawn from :func:`start_distribution` (its most
        likely phase when ``deterministic``).
    actions : ndarray, shape (T, da)
        Action of each step.
    n_samples : int
        Rollouts drawn together.
    rng : int or Generator, optional
    deterministic : bool
        Maximum-likelihood rollout (all samples then equal): the phase marginal is propagated
        through the transition model, the state follows the mean dynamics of its most likely
        phase.
    state_noise_scale : float
        Factor (>= 0) on the sampled noise of the auto-regressed columns in a stochastic
        rollout, as in :func:`rollout` (:func:`noise_factors`; 1: the fitted covariance; 0:
        mean dynamics for those columns, the phases still sampled).

    Returns
    -------
    states : ndarray, shape (n_samples, T + 1, ds)
    phases : ndarray of int, shape (n_samples, T + 1)

    Raises
    ------
    ValueError
        On bad arguments or a diverging state (unstable learned dynamics).
    """
    if not hasattr(model, "dynamics_"):
        raise ValueError("this STARHMM is not fitted yet: call fit first")
    ds, da, k = model.n_states_in_, model.n_actions_in_, model.n_phases
    s0 = check_array(state, "state", shape=(ds,))
    acts = check_array(actions, "actions", shape=(None, da))
    m = check_scalar(n_samples, "n_samples", kind=int, low=1)
    deterministic = check_flag(deterministic, "deterministic")
    chol = noise_factors(model, state_noise_scale)
    gen = check_rng(rng)
    if phase is None:
        start = start_distribution(model, s0)
        first = (np.full(m, np.argmax(start)) if deterministic
                 else np.minimum((gen.random((m, 1)) > np.cumsum(start)).sum(axis=1), k - 1))
    else:
        phase = check_scalar(phase, "phase", kind=int)
        if not 0 <= phase < k:
            raise ValueError(f"phase must lie in [0, {k}), got {phase!r}")
        first = np.full(m, phase)
    reg = np.asarray(model.regressor_columns_)
    T = len(acts)
    states = np.empty((m, T + 1, ds))
    phases = np.empty((m, T + 1), dtype=np.int64)
    states[:, 0], phases[:, 0] = s0, first
    rows = np.arange(m)
    ones = np.ones((m, 1))
    belief = np.zeros((m, k))
    belief[rows, first] = 1.0
    noisy = not deterministic and bool(np.any(chol))
    for t in range(T):
        S, Z = states[:, t], phases[:, t]
        A = np.broadcast_to(acts[t], (m, da))
        logT = model.transitions_.log_matrices(_transition_inputs(model, S, A))
        if deterministic:
            belief = np.einsum("mi,mij->mj", belief, np.exp(logT))
            belief /= belief.sum(axis=1, keepdims=True)
            Z = np.argmax(belief, axis=1)
        else:
            P = np.exp(logT[rows, Z])
            P /= P.sum(axis=1, keepdims=True)
            Z = np.minimum((gen.random((m, 1)) > np.cumsum(P, axis=1)).sum(axis=1), k - 1)
        X = np.hstack([S[:, reg], A, ones])
        nxt = np.einsum("mij,mj->mi", model.dynamics_[Z], X)
        if noisy:
            nxt += np.einsum("mij,mj->mi", chol[Z], gen.standard_normal((m, ds)))
        if not np.all(np.isfinite(nxt)):
            raise ValueError(f"the sampled state diverged at step {t + 1} (unstable dynamics)")
        states[:, t + 1], phases[:, t + 1] = nxt, Z
    return states, phases
