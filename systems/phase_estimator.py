"""PhaseEstimator: online STARHMM phase filtering as a Drake LeafSystem.

Ports (docs/ports.md): inputs ``state`` (ds), ``action`` (da) and, only if the model was fit
with separate features, ``features`` (df); outputs ``phase.belief`` (K) and
``phase.most_likely`` (1, the arg-max phase index as a float).

Timing: one forward-filter step per periodic discrete update (period ``period`` s, offset 0).
The update at ``t_k`` reads ``s_k``, ``a_k`` (and ``f_k``); with the values stored at the
previous update it computes

    b_k(j) ~ N(s_k; A_j s_{k-1} + B_j a_{k-1} + c_j, Sigma_j) sum_i b_{k-1}(i) T(i, j | f_{k-1})

exactly as row k of :meth:`models.starhmm.STARHMM.filter` on the sampled sequence. The
first update after context creation or :meth:`PhaseEstimator.reset` only stores the inputs
and keeps the initial belief (``startprob_`` or the one given), i.e. it yields row 0.

All mutable state lives in the Context (one discrete-state vector):
``[log_belief (K), previous state (ds), previous action (da), previous features (df), started]``.
A new episode: call ``estimator.reset(context_of_estimator)`` (optionally with a belief), or
create a fresh context; the next update restarts the filter.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from models import ar_dynamics as ar
from models.starhmm import STARHMM
from models.validation import check_array, check_positive

__all__ = ["PhaseEstimator", "OnlinePhaseFilter"]


class OnlinePhaseFilter:
    """Precomputed single-step forward filter of a fitted STARHMM (pure numpy, read-only).

    Parameters
    ----------
    model : STARHMM
        A fitted model (or :class:`models.starhmm.ARHMM`).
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


class PhaseEstimator(LeafSystem):
    """Causal STARHMM phase filter, one step per periodic discrete update.

    Parameters
    ----------
    model : STARHMM
        Fitted phase model (not modified).
    period : float
        Update period in seconds (the sampling period of the sequences the model was fit on).
    initial_belief : array_like, shape (K,), optional
        Belief at the start of an episode; default ``model.startprob_``.
    name : str
        System name.
    """

    def __init__(
        self,
        model: STARHMM,
        period: float,
        *,
        initial_belief: np.ndarray | None = None,
        name: str = "phase_estimator",
    ) -> None:
        super().__init__()
        self._filter = OnlinePhaseFilter(model)
        f = self._filter
        self._period = float(check_positive(period, "period"))
        k, ds, da, df = f.n_phases, f.n_states, f.n_actions, f.n_features
        self._slices = {
            "log_belief": slice(0, k), "state": slice(k, k + ds),
            "action": slice(k + ds, k + ds + da), "features": slice(k + ds + da, k + ds + da + df),
            "started": k + ds + da + df,
        }
        self._initial_log_belief = self._check_belief(initial_belief)
        self._state_port = self.DeclareVectorInputPort("state", ds)
        self._action_port = self.DeclareVectorInputPort("action", da)
        self._features_port = (
            self.DeclareVectorInputPort("features", df) if f.uses_features else None
        )
        x0 = np.zeros(k + ds + da + df + 1)
        x0[self._slices["log_belief"]] = self._initial_log_belief
        self._xd_index = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort("phase.belief", k, self._calc_belief,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("phase.most_likely", 1, self._calc_most_likely,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.set_name(name)

    @property
    def period(self) -> float:
        """Update period in seconds."""
        return self._period

    @property
    def n_phases(self) -> int:
        return self._filter.n_phases

    def _check_belief(self, belief: np.ndarray | None) -> np.ndarray:
        if belief is None:
            return self._filter.log_startprob.copy()
        b = check_array(belief, "initial_belief", shape=(self._filter.n_phases,))
        if np.any(b < 0) or abs(b.sum() - 1.0) > 1e-9:
            raise ValueError("initial_belief must be a probability vector (>= 0, sums to 1)")
        with np.errstate(divide="ignore"):
            return np.log(b)

    def reset(self, context: Context, belief: np.ndarray | None = None) -> None:
        """Start a new episode in ``context`` (this system's context): the next update keeps
        ``belief`` (default: the constructor's initial belief) and stores the inputs."""
        log_b = self._initial_log_belief if belief is None else self._check_belief(belief)
        x = np.zeros(context.get_discrete_state(self._xd_index).size())
        x[self._slices["log_belief"]] = log_b
        context.SetDiscreteState(self._xd_index, x)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        sl = self._slices
        x = context.get_discrete_state(self._xd_index).value()
        s = self._state_port.Eval(context)
        a = self._action_port.Eval(context)
        f = self._features_port.Eval(context) if self._features_port is not None else None
        new = x.copy()
        if x[sl["started"]] > 0.5:
            prev_f = x[sl["features"]] if f is not None else None
            new[sl["log_belief"]] = self._filter.step(
                x[sl["log_belief"]], x[sl["state"]], x[sl["action"]], prev_f, s
            )
        new[sl["state"]] = s
        new[sl["action"]] = a
        if f is not None:
            new[sl["features"]] = f
        new[sl["started"]] = 1.0
        discrete_state.set_value(self._xd_index, new)

    def _log_belief(self, context: Context) -> np.ndarray:
        return context.get_discrete_state(self._xd_index).value()[self._slices["log_belief"]]

    def _calc_belief(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(np.exp(self._log_belief(context)))

    def _calc_most_likely(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(np.argmax(self._log_belief(context))))
