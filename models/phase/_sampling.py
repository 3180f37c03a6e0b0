"""Rolling a fitted phase model forward: the multi-phase model as a simulator.

Used by :meth:`models.phase.STARHMM.sample` (and so by the NPDP sequencer, which draws
next-state samples from the multi-phase model). At every step the phase moves by the model's
transition distribution given the current state (and action), then the state by the new
phase's linear-Gaussian dynamics. Pure numpy.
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

__all__ = ["rollout"]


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
        Factor (>= 0) on the sampled dynamics noise of the auto-regressed columns (the level
        columns keep theirs: their noise is a spread about the phase's level and does not
        accumulate). 1 samples the fitted model as it is. Why less: the dynamics covariance is
        the one-step residual of *measured* states, and on sensed data most of it is white
        sensor noise (e.g. the tracker's, in the hands' positions relative to the box: their
        residual std grows 2.9-3.0 times from 1x to 3x sensor noise, so at least about 90 %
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
    state_noise_scale = check_scalar(state_noise_scale, "state_noise_scale", low=0.0)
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
    chol = np.linalg.cholesky(model.covariances_)
    if state_noise_scale != 1.0:  # level columns are uncorrelated with the rest: rows scale
        factor = np.full(ds, float(state_noise_scale))
        factor[np.asarray(getattr(model, "level_columns_", []), dtype=int)] = 1.0
        chol = chol * factor[None, :, None]
    states, phases = np.empty((int(n_steps), ds)), np.empty(int(n_steps), dtype=np.int64)
    actions = np.empty((max(int(n_steps) - 1, 0), da))
    states[0] = s0
    if phase is None:  # p(z_0 | s_0): the prior weighed by the first state's level emission
        with np.errstate(divide="ignore"):
            log_start = np.log(model.startprob_) + model.initial_log_likelihood(s0[None, :])[0]
        if not np.isfinite(log_start.max()) or np.any(np.isnan(log_start)):
            raise ValueError("initial_state is impossible under every phase (its level columns"
                             " are too far from every phase's level)")
        start = np.exp(log_start - log_start.max())
        start /= start.sum()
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

