"""A fitted STARHMM's forward filter, one step at a time (the PhaseEstimator's numerical core).

Everything that does not change between steps is precomputed: the block-diagonal whitening of
all phases' residuals is folded into two matrices, so one step is two small matrix-vector
products, one transition matrix and a log-sum-exp (~40 us in Python). The result equals a row
of :meth:`models.phase.STARHMM.filter` to rounding. Pure numpy; read-only after construction.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from models.phase import _ar_dynamics as ar

if TYPE_CHECKING:
    from models.phase._starhmm import STARHMM

__all__ = ["OnlinePhaseFilter"]


class OnlinePhaseFilter:
    """Precomputed single-step forward filter of a fitted STARHMM (pure numpy, read-only).

    Parameters
    ----------
    model : STARHMM
        A fitted model (or :class:`models.phase.ARHMM`).
    """

    def __init__(self, model: STARHMM) -> None:
        if not hasattr(model, "dynamics_"):
            raise ValueError("model must be a fitted STARHMM")
        self.n_phases = int(model.n_phases)
        self.n_states = int(model.n_states_in_)
        self.n_actions = int(model.n_actions_in_)
        self.uses_features = bool(model.uses_features_)
        self.n_features = int(model.n_features_in_) if self.uses_features else 0
        k, ds = model.dynamics_.shape[:2]
        self.regressor_columns = np.asarray(model.regressor_columns_)
        chol_inv, log_det = ar.whitening(model.covariances_)
        # whitened residuals of all phases at once: white = M_s s_{t+1} - M_x x_t, with the
        # block-diagonal inverse Cholesky factor folded into both matrices
        blocks = np.zeros((k * ds, k * ds))
        for j in range(k):
            blocks[j * ds : (j + 1) * ds, j * ds : (j + 1) * ds] = chol_inv[j]
        self._m_state = blocks @ np.tile(np.eye(ds), (k, 1))
        self._m_x = blocks @ model.dynamics_.reshape(k * ds, -1)
        self._emit_const = -0.5 * (log_det + ds * np.log(2.0 * np.pi))
        trans = model.transitions_
        self._off = trans.off_mask
        self._can_exit = self._off.any(axis=1)
        self._exit_w = trans.exit_weights.copy()
        self._entry_w = trans.entry_weights.reshape(k * k, -1).copy()
        self._diag = np.arange(k)
        self.feature_map = model.feature_map
        self.state_dependent = bool(model.state_dependent)
        self.transition_actions = bool(model.transition_actions)
        self.feature_mean, self.feature_scale = model.feature_mean_, model.feature_scale_
        with np.errstate(divide="ignore"):
            self.log_startprob = np.log(model.startprob_)
        self._one = np.ones(1)
        self._initial_log_likelihood = model.initial_log_likelihood

    def first(self, log_prior: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Normalised log belief at t = 0 from the prior (K,) and the first state (ds,): the
        prior times the first state's emission through the model's level columns (row 0 of
        :meth:`STARHMM.filter`)."""
        post = log_prior + self._initial_log_likelihood(np.asarray(state, float)[None, :])[0]
        top = post.max()
        if not np.isfinite(top):
            raise ValueError("the first state is impossible under every phase")
        return post - (np.log(np.exp(post - top).sum()) + top)

    def log_transitions(self, phi: np.ndarray) -> np.ndarray:
        """Log transition matrix (K, K) for transition features ``phi`` (P,) (bias last)."""
        k = self.n_phases
        act = self._exit_w @ phi
        log_exit = np.where(self._can_exit, -np.logaddexp(0.0, -act), -np.inf)
        log_stay = np.where(self._can_exit, -np.logaddexp(0.0, act), 0.0)
        logits = np.where(self._off, (self._entry_w @ phi).reshape(k, k), -np.inf)
        top = logits.max(axis=1, keepdims=True)
        top = np.where(np.isfinite(top), top, 0.0)
        with np.errstate(divide="ignore"):
            lse = np.log(np.exp(logits - top).sum(axis=1, keepdims=True)) + top
        out = log_exit[:, None] + logits - np.where(np.isfinite(lse), lse, 0.0)
        out[self._diag, self._diag] = log_stay
        return out

    def step(
        self,
        log_belief: np.ndarray,
        prev_state: np.ndarray,
        prev_action: np.ndarray,
        prev_features: np.ndarray | None,
        state: np.ndarray,
    ) -> np.ndarray:
        """Normalised log belief at t+1 from the one at t, shape (K,)."""
        x = np.concatenate((prev_state[self.regressor_columns], prev_action, self._one))
        white = (self._m_state @ state - self._m_x @ x).reshape(self.n_phases, -1)
        log_emit = self._emit_const - 0.5 * np.einsum("kd,kd->k", white, white)
        if self.state_dependent:
            raw = prev_state if prev_features is None else prev_features
            if self.feature_map is not None:
                raw = np.asarray(self.feature_map(raw[None, :]), dtype=float)[0]
            if self.transition_actions:
                raw = np.concatenate((raw, prev_action))
            phi = np.concatenate(((raw - self.feature_mean) / self.feature_scale, self._one))
        else:
            phi = self._one
        joint = log_belief[:, None] + self.log_transitions(phi)
        top = joint.max(axis=0)
        top = np.where(np.isfinite(top), top, 0.0)  # a phase no one can reach stays at -inf
        with np.errstate(divide="ignore"):
            pred = np.log(np.exp(joint - top).sum(axis=0)) + top
        post = pred + log_emit
        top = post.max()
        return post - (np.log(np.exp(post - top).sum()) + top)
