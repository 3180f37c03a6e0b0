"""STARHMM: the state-based-transition autoregressive hidden Markov model (the phase model).

The multi-phase model of [1]_ (thesis chapter 4, [3]_) with the exit/entry transitions of [2]_.
A task is divided into hidden phases ``z_t in {0..K-1}``; within phase ``k`` the observed state
evolves by linear-Gaussian autoregressive dynamics driven by the action,

    p(s_{t+1} | s_t, a_t, z_{t+1}=k) = N(A_k s_t + B_k a_t + c_k, Sigma_k),

and the phase changes by the exit/entry transitions of :mod:`models.phase._transitions`,
conditioned on the transition features of the current step ``phi(f_t)`` (time index ``t``:
the transition into ``z_{t+1}`` depends on the state *before* the step; the new phase then
explains ``s_{t+1}`` through its dynamics). The first state of a sequence is conditioned on
(not modelled, except through the level columns); ``z_0`` follows ``startprob_``.

Data layout: a sequence is ``(states (T, ds), actions (T, da))`` or ``(states, actions,
features (T, df))``; ``actions[t]`` drives ``states[t] -> states[t+1]`` (the last action is
unused); features default to the states. ``feature_map`` (a callable ``(T, df) -> (T, dphi)``)
turns the features into transition features, which are standardised with the training mean
and scale and get a bias column appended.

Fitting is EM in log space: forward-backward batched over sequences
(:mod:`models.phase._inference`), weighted least squares for ``[A B c]`` and the residual
covariance plus ``reg * I`` (:mod:`models.phase._ar_dynamics`), and weighted L2-regularised
logistic and softmax regressions for the transitions (a generalised M-step, warm-started
L-BFGS). :class:`ARHMM` is the same model with state-independent transitions (bias-only
features), the baseline. The derivations are in docs/methods.md, section "Multi-phase model
(STARHMM)".

References
----------
.. [1] O. Kroemer, H. van Hoof, G. Neumann, J. Peters, "Learning to Predict Phases of
   Manipulation Tasks as Hidden States", ICRA 2014.
.. [2] O. Kroemer, C. Daniel, G. Neumann, H. van Hoof, J. Peters, "Towards Learning
   Hierarchical Skills for Multi-Phase Manipulation Tasks", ICRA 2015.
.. [3] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, chapter 4.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from models.phase import _ar_dynamics as ar
from models.phase import _inference as inf
from models.phase import _initialisation as pinit
from models.phase._persistence import load_phase_model, save_phase_model
from models.phase._sampling import rollout
from models.phase._sequence_checks import check_sequences, check_state_columns
from models.phase._transitions import EntryExitTransitions, check_transition_mask
from models.validation import check_array, check_rng

__all__ = ["STARHMM", "ARHMM"]

_INITS = pinit.INIT_METHODS


class STARHMM:
    """State-based-transition autoregressive HMM [1]_, fitted by EM.

    Parameters
    ----------
    n_phases : int
        Number of phases K (>= 1).
    feature_map : callable, optional
        ``feature_map(features (T, df)) -> (T, dphi)`` transition features; identity if None.
        A module-level function is recorded by name on save and re-imported on load.
    transition_mask : array_like of bool, shape (K, K), optional
        Allowed transitions ``i -> j``; diagonal True; None allows all.
    n_restarts : int
        EM runs from perturbed initialisations; the best log-likelihood is kept.
    max_iter : int
        EM iterations per run (>= 1).
    tol : float
        Stop when the log-likelihood gain per transition falls below ``tol`` (nats).
    reg : float
        Ridge added to every dynamics covariance, in squared state units.
    dynamics_reg : float
        Scale-free ridge of the autoregression towards persistence (each regressed column
        predicts itself, nothing else; :func:`models.phase.fit_weighted`); 0 is plain least
        squares. Keeps rollouts (:meth:`sample`) near the data where a phase's data leave a
        coupling undetermined.
    transition_reg : float
        L2 penalty of the exit/entry regressions (on standardised features).
    state_dependent : bool
        False gives bias-only (state-independent) transitions: the plain ARHMM.
    transition_actions : bool
        Also condition the transition t -> t+1 on the action ``a_t`` (appended to the
        transition features; an input-output HMM extension: a commanded lift is visible in
        ``a_t`` one step before it shows in the state). False is the thesis' form [2]_.
    min_transition_count : float
        If > 0, after EM converges the moves i -> j made fewer times than this by the
        training data's Viterbi paths are removed from the mask and EM continues (``max_iter``
        more iterations at most): the learned transition graph, like the thesis' phase graph of
        the transitions observed in demonstrations [2]_. ``transition_mask_`` holds the result.
    min_phase_length : int
        With ``min_transition_count``: the Viterbi paths are counted after runs shorter than
        this many steps are merged into the run before them
        (:func:`models.phase.merge_short_runs`), so a brief flicker of the path at a contact
        event (e.g. through "both hands" on the way to "one hand") is not counted as two moves.
    init : {"kmeans", "contacts", "kernel", "segments", "random"} or list of ndarray
        Initial phase labels: k-means on ``[s_t, s_{t+1} - s_t]``; distinct contact patterns
        (``features[:, contact_columns] > 0.5``, most frequent first); kernel k-medoids of the
        steps' contact distributions with the contact-distribution kernel
        (:mod:`models.contact_kernel`); K equal consecutive segments; random blocks; or one
        (T,) int label array per sequence. Restarts perturb the deterministic ones.
    contact_columns : sequence of int, optional
        ``init="contacts"``: feature columns holding contact-active flags;
        ``init="kernel"``: first columns of the 15-number contact distributions in the
        features (the layout of docs/ports.md).
    regressor_columns : sequence of int, optional
        State columns fed to the autoregression (default all). Leaving out step-like
        signals such as contact flags makes the phase predict them by its offset ``c_k``
        (a per-phase level) instead of by persistence ``s_{t+1} = s_t``, which fits every
        phase equally and so carries no phase information.
    level_columns : sequence of int, optional
        State columns predicted by the phase's level ``c_k`` alone (their rows of ``A_k`` and
        ``B_k`` are zero): discrete indicators such as contact flags. Otherwise other
        regressors that co-vary with them (a contact force predicts its contact flag) explain
        them in every phase alike, and EM is free to spend phases on dynamics regimes
        instead of contact states. Default: none.
    level_variance : float, optional
        A fixed (not learned) noise variance of the level columns, uncorrelated with the other
        columns. An indicator that differs from a phase's level by one unit then costs
        ``1 / (2 level_variance)`` nats per step in every phase alike, so EM cannot merge two
        contact patterns into one phase by widening its variance (and a chattering flag does
        not rule a phase out either). Default None: learned like the other columns.
    random_state : int or numpy.random.Generator, optional
        Seed or generator of the initialisations.
    callback : callable, optional
        ``callback(restart, iteration, log_likelihood)`` after every E-step.

    Attributes
    ----------
    dynamics_ : ndarray, shape (K, ds, dr + da + 1)
        ``[A_k B_k c_k]`` per phase (dr = number of ``regressor_columns``, ds by default).
    regressor_columns_ : ndarray of int, shape (dr,)
        State columns fed to the autoregression.
    level_columns_ : ndarray of int, shape (dl,)
        State columns predicted by the level alone.
    covariances_ : ndarray, shape (K, ds, ds)
        Noise covariance per phase, squared state units.
    startprob_ : ndarray, shape (K,)
        Initial phase distribution ``p(z_0)``.
    transitions_ : EntryExitTransitions
        Exit and entry regression weights and the allowed-transition mask.
    transition_mask_ : ndarray of bool, shape (K, K)
        Allowed transitions after fitting (and pruning).
    feature_mean_, feature_scale_ : ndarray, shape (dphi,)
        Standardisation of the raw transition features.
    n_states_in_, n_actions_in_, n_features_in_ : int
        Sizes ``ds``, ``da`` and ``df`` of the training sequences (``df = ds`` without
        features).
    uses_features_ : bool
        Whether the training sequences had separate features.
    log_likelihood_ : float
        Training log-likelihood of the kept run, nats.
    n_iter_ : int
        EM iterations of the kept run.
    converged_ : bool
        Whether the kept run stopped on ``tol``.
    history_ : list of float
        Log-likelihood per iteration of the kept run.

    See Also
    --------
    ARHMM : the baseline with state-independent transitions.
    models.phase.OnlinePhaseFilter : the forward filter one step at a time.

    References
    ----------
    .. [1] O. Kroemer, H. van Hoof, G. Neumann, J. Peters, "Learning to Predict Phases of
       Manipulation Tasks as Hidden States", ICRA 2014.
    .. [2] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact
       Distributions", PhD thesis, TU Darmstadt, 2015, chapter 4.

    Examples
    --------
    Two phases, free motion and blocked by a wall, learned from five short pushes:

    >>> import numpy as np
    >>> from models.phase import STARHMM
    >>> rng = np.random.default_rng(0)
    >>> def push(n_steps=30):
    ...     # 1-D push: the state follows the action until a wall at s = 1 blocks it
    ...     actions = rng.uniform(0.02, 0.08, (n_steps, 1))
    ...     s = [rng.uniform(0.0, 0.2)]
    ...     for a in actions[:-1, 0]:
    ...         s.append((s[-1] + a if s[-1] < 1.0 else s[-1]) + rng.normal(0.0, 0.005))
    ...     return np.array(s)[:, None], actions
    >>> sequences = [push() for _ in range(5)]
    >>> model = STARHMM(2, n_restarts=1, random_state=0).fit(sequences)
    >>> np.round(model.B_[:, 0, 0], 2) + 0.0  # gain of the action per phase: free, blocked
    array([1., 0.])
    >>> states, actions = sequences[0]
    >>> print("".join(str(z) for z in model.predict(states, actions)))
    000000000000000000111111111111
    >>> np.round(model.filter(states, actions)[-1], 3) + 0.0  # causal belief at the last step
    array([0., 1.])
    """

    def __init__(
        self,
        n_phases: int,
        *,
        feature_map: Callable[[np.ndarray], np.ndarray] | None = None,
        transition_mask: object = None,
        n_restarts: int = 3,
        max_iter: int = 100,
        tol: float = 1e-6,
        reg: float = 1e-6,
        dynamics_reg: float = 0.0,
        transition_reg: float = 1e-2,
        state_dependent: bool = True,
        transition_actions: bool = False,
        min_transition_count: float = 0.0,
        min_phase_length: int = 1,
        regressor_columns: Sequence[int] | None = None,
        level_columns: Sequence[int] | None = None,
        level_variance: float | None = None,
        init: str | Sequence[np.ndarray] = "kmeans",
        contact_columns: Sequence[int] | None = None,
        random_state: int | np.random.Generator | None = None,
        callback: Callable[[int, int, float], None] | None = None,
    ) -> None:
        self.n_phases = n_phases
        self.feature_map = feature_map
        self.transition_mask = transition_mask
        self.n_restarts = n_restarts
        self.max_iter = max_iter
        self.tol = tol
        self.reg = reg
        self.dynamics_reg = dynamics_reg
        self.transition_reg = transition_reg
        self.state_dependent = state_dependent
        self.transition_actions = transition_actions
        self.min_transition_count = min_transition_count
        self.min_phase_length = min_phase_length
        self.regressor_columns = regressor_columns
        self.level_columns = level_columns
        self.level_variance = level_variance
        self.init = init
        self.contact_columns = contact_columns
        self.random_state = random_state
        self.callback = callback

    # ------------------------------------------------------------------ input handling
    def _check_params(self) -> None:
        if not isinstance(self.n_phases, (int, np.integer)) or self.n_phases < 1:
            raise ValueError(f"n_phases must be an integer >= 1, got {self.n_phases!r}")
        for name in ("n_restarts", "max_iter", "min_phase_length"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.level_variance is not None and not float(self.level_variance) > 0:
            raise ValueError(f"level_variance must be > 0 or None, got {self.level_variance!r}")
        for name in ("tol", "reg", "transition_reg", "dynamics_reg"):
            if not float(getattr(self, name)) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if isinstance(self.init, str) and self.init not in _INITS:
            raise ValueError(f"init must be one of {_INITS} or a list of label arrays")
        if self.init in ("contacts", "kernel") and not self.contact_columns:
            raise ValueError(f"init={self.init!r} needs contact_columns (feature columns)")

    def _check_sequences(self, sequences: object, fitting: bool) -> list[tuple[np.ndarray, ...]]:
        if fitting:
            return check_sequences(sequences)
        expected = (self.n_states_in_, self.n_actions_in_) + (
            (self.n_features_in_,) if self.uses_features_ else ()
        )
        return check_sequences(sequences, expected)

    def _raw_features(self, seq: tuple[np.ndarray, ...]) -> np.ndarray:
        """Unstandardised transition inputs of every step: ``feature_map(features)`` (features
        default to the states), followed by the actions if ``transition_actions``."""
        f = seq[2] if len(seq) == 3 else seq[0]
        if self.feature_map is not None:
            out = check_array(self.feature_map(f), "feature_map(features)", ndim=2)
            if len(out) != len(f):
                raise ValueError(
                    f"feature_map(features) must return ({len(f)}, dphi), got {out.shape}"
                )
            f = out
        return np.hstack([f, seq[1]]) if self.transition_actions else f

    def _phi(self, raw: np.ndarray) -> np.ndarray:
        """Standardised transition features with a bias column, shape (T, P)."""
        ones = np.ones((len(raw), 1))
        if not self.state_dependent:
            return ones
        return np.hstack([(raw - self.feature_mean_) / self.feature_scale_, ones])

    def _batch(self, seqs: list[tuple[np.ndarray, ...]]) -> dict[str, np.ndarray]:
        """Pad sequences to one length: regressors, targets, transition features, validity."""
        lengths = np.array([len(q[0]) for q in seqs])
        n_seq, t_max = len(seqs), int(lengths.max())
        ds, da = seqs[0][0].shape[1], seqs[0][1].shape[1]
        phis = [self._phi(self._raw_features(q))[:-1] for q in seqs]
        cols = self.regressor_columns_
        x = np.zeros((n_seq, t_max - 1, len(cols) + da + 1))
        y = np.zeros((n_seq, t_max - 1, ds))
        phi = np.zeros((n_seq, t_max - 1, phis[0].shape[1]))
        valid = np.arange(t_max - 1)[None, :] < (lengths - 1)[:, None]
        for n, q in enumerate(seqs):
            m = lengths[n] - 1
            x[n, :m] = np.hstack([q[0][:-1, cols], q[1][:-1], np.ones((m, 1))])
            y[n, :m] = q[0][1:]
            phi[n, :m] = phis[n]
        s0 = np.stack([q[0][0] for q in seqs])
        return {"x": x, "y": y, "phi": phi, "valid": valid, "lengths": lengths, "s0": s0}

    # ------------------------------------------------------------------ model terms
    def _log_emit(self, batch: dict[str, np.ndarray]) -> np.ndarray:
        """log N(s_{t+1}; [A B c]_k x_t, Sigma_k), shape (N, T-1, K); 0 on padding."""
        out = ar.log_likelihoods(batch["x"], batch["y"], self.dynamics_, self.covariances_)
        return np.where(batch["valid"][..., None], out, 0.0)

    def _log_trans(self, batch: dict[str, np.ndarray]) -> np.ndarray:
        out = self.transitions_.log_matrices(batch["phi"])
        out[~batch["valid"]] = inf.pad_identity(self.n_phases)
        return out

    def _log_pi(self, batch: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """log p(z_0) (K,), or with a batch log p(z_0) + log p(s_0 | z_0) (N, K)."""
        with np.errstate(divide="ignore"):
            log_pi = np.log(self.startprob_)
        if batch is None or not len(self.level_columns_):
            return log_pi
        return log_pi + self.initial_log_likelihood(batch["s0"])

    def initial_log_likelihood(self, initial_states: np.ndarray) -> np.ndarray:
        """Log-density of first states under each phase's level model, shape (N, K).

        The ``level_columns`` are predicted by the phase's level alone, ``N(c_k, Sigma_k)``
        restricted to those columns, which needs no previous state: so the first state of a
        sequence, otherwise only conditioned on, tells its phase through them. Zeros when
        there are no level columns.

        Parameters
        ----------
        initial_states : ndarray, shape (N, ds)
            First states of N sequences.

        Returns
        -------
        ndarray, shape (N, K)
            ``log p(s_0 | z_0 = k)`` on the level columns, nats.

        Raises
        ------
        ValueError
            If ``initial_states`` does not have ``n_states_in_`` columns.
        """
        s0 = check_array(initial_states, "initial_states", ndim=2)
        if s0.shape[1] != self.n_states_in_:
            raise ValueError(f"initial_states must have shape (N, {self.n_states_in_}), "
                             f"got {s0.shape}")
        return ar.level_log_likelihoods(s0, self.dynamics_, self.covariances_,
                                        self.level_columns_)

    # ------------------------------------------------------------------ EM
    def _persistence_prior(self, batch: dict) -> tuple[np.ndarray, np.ndarray]:
        """The ridge prior of the autoregression: dynamics in which every regressed state column
        predicts itself (ds, D), and the ridge per regressor (D,): ``dynamics_reg`` on the
        state regressors, none on the actions (their effect is what the data measure) and the
        bias."""
        ds, dim = batch["y"].shape[2], batch["x"].shape[2]
        n_reg = len(self.regressor_columns_)
        prior = np.zeros((ds, dim))
        prior[self.regressor_columns_, np.arange(n_reg)] = 1.0
        strength = np.zeros(dim)
        strength[:n_reg] = float(self.dynamics_reg)
        return prior, strength

    def _m_step(self, batch: dict, gamma: np.ndarray, xi: np.ndarray) -> None:
        valid = batch["valid"]
        w = gamma[:, 1:][valid]  # (M, K): weight of z_{t+1} = k for the step t -> t+1
        theta, cov, totals = ar.fit_weighted(batch["x"][valid], batch["y"][valid], w, self.reg,
                                             self.level_columns_, self.level_variance,
                                             *self._persistence_prior(batch))
        alive = totals > 1e-6
        self.dynamics_[alive], self.covariances_[alive] = theta[alive], cov[alive]
        start = gamma[:, 0].mean(axis=0) + 1e-10
        self.startprob_ = start / start.sum()
        xi_valid = xi[valid] * self.transitions_.mask
        self.transitions_.fit(batch["phi"][valid], xi_valid, float(self.transition_reg))

    def _initial_labels(self, seqs: list, rng: np.random.Generator, restart: int) -> list:
        return pinit.initial_labels(self.init, seqs, int(self.n_phases), rng, restart,
                                    self.contact_columns)

    def _init_params(self, seqs: list, batch: dict, rng: np.random.Generator, restart: int):
        k, ds = self.n_phases, seqs[0][0].shape[1]
        labels = self._initial_labels(seqs, rng, restart)
        t_max = batch["x"].shape[1] + 1
        gamma = np.full((len(seqs), t_max, k), 0.02 / max(k - 1, 1))
        for n, lab in enumerate(labels):
            gamma[n, np.arange(len(lab)), lab] = 0.98 if k > 1 else 1.0
        gamma /= gamma.sum(axis=2, keepdims=True)
        hard = np.zeros_like(gamma)
        for n, lab in enumerate(labels):
            hard[n, np.arange(len(lab)), lab] = 1.0
        xi = hard[:, :-1, :, None] * hard[:, 1:, None, :]
        self.dynamics_ = np.zeros((k, ds, batch["x"].shape[2]))
        self.covariances_ = np.tile(np.eye(ds), (k, 1, 1))
        self.transitions_ = EntryExitTransitions.initial(
            self.transition_mask_, batch["phi"].shape[2]
        )
        self._m_step(batch, gamma, xi)

    def fit(self, sequences: Sequence[tuple[np.ndarray, ...]]) -> STARHMM:
        """Fit by EM (``n_restarts`` runs; the one with the best log-likelihood is kept).

        Parameters
        ----------
        sequences : list of tuple
            ``(states (T, ds), actions (T, da))`` or ``(states, actions, features (T, df))``,
            T >= 2, the same sizes in every sequence.

        Returns
        -------
        STARHMM
            ``self``.

        Raises
        ------
        ValueError
            On bad hyper-parameters, a bad transition mask or column list, or sequences of a
            wrong layout or shape (naming the sequence).
        """
        self._check_params()
        seqs = self._check_sequences(sequences, fitting=True)
        self.transition_mask_ = check_transition_mask(self.transition_mask, int(self.n_phases))
        self.n_states_in_, self.n_actions_in_ = seqs[0][0].shape[1], seqs[0][1].shape[1]
        self.regressor_columns_ = check_state_columns(self.regressor_columns, self.n_states_in_,
                                                      "regressor_columns")
        self.level_columns_ = check_state_columns(self.level_columns, self.n_states_in_,
                                                  "level_columns", default_all=False)
        self.uses_features_ = len(seqs[0]) == 3
        self.n_features_in_ = seqs[0][2].shape[1] if self.uses_features_ else self.n_states_in_
        raw = np.vstack([self._raw_features(q) for q in seqs])
        self.feature_mean_ = raw.mean(axis=0)
        scale = raw.std(axis=0)
        self.feature_scale_ = np.where(scale > 1e-12, scale, 1.0)
        batch = self._batch(seqs)
        n_trans = int(batch["valid"].sum())
        rng = check_rng(self.random_state)
        best = None
        for restart in range(int(self.n_restarts)):
            self._init_params(seqs, batch, rng, restart)
            history, converged, xi = self._run_em(batch, restart, n_trans, [])
            if self.min_transition_count > 0:
                self._prune_transitions(batch)
                history, converged, _ = self._run_em(batch, restart, n_trans, history)
            if best is None or history[-1] > best[0]:
                best = (history[-1], self._params_copy(), history, converged)
        self.log_likelihood_, params, self.history_, self.converged_ = best
        self._set_params(params)
        self.n_iter_ = len(self.history_)
        return self

    def _run_em(self, batch: dict, restart: int, n_trans: int, history: list):
        """EM iterations until the gain per transition < tol; returns the last E-step's xi."""
        history, converged = list(history), False
        start = len(history)
        for it in range(start, start + int(self.max_iter)):
            gamma, xi, ll = inf.posteriors(self._log_pi(batch), self._log_trans(batch),
                                           self._log_emit(batch))
            history.append(float(ll.sum()))
            if self.callback is not None:
                self.callback(restart, it, history[-1])
            if it > start and (history[-1] - history[-2]) < self.tol * n_trans:
                converged = True
                break
            self._m_step(batch, gamma, xi)
        return history, converged, xi

    def _prune_transitions(self, batch: dict) -> None:
        """Disallow the moves i -> j (i != j) seen fewer than ``min_transition_count`` times in
        the training Viterbi paths (the transition graph observed in the demonstrations)."""
        paths, _ = inf.viterbi(self._log_pi(batch), self._log_trans(batch),
                               self._log_emit(batch))
        valid = batch["valid"]
        counts = np.zeros((self.n_phases, self.n_phases))
        for n, length in enumerate(batch["lengths"]):
            paths[n, :length] = inf.merge_short_runs(paths[n, :length],
                                                     int(self.min_phase_length))
        np.add.at(counts, (paths[:, :-1][valid], paths[:, 1:][valid]), 1.0)
        keep = (counts >= float(self.min_transition_count)) | np.eye(self.n_phases, dtype=bool)
        mask = self.transitions_.mask & keep
        self.transitions_.mask = mask
        self.transitions_.entry_weights[~mask] = 0.0
        self.transitions_.exit_weights[~(mask & ~np.eye(self.n_phases, dtype=bool)).any(1)] = 0.0

    def _params_copy(self) -> dict:
        t = self.transitions_
        return {"dynamics": self.dynamics_.copy(), "cov": self.covariances_.copy(),
                "start": self.startprob_.copy(), "exit": t.exit_weights.copy(),
                "entry": t.entry_weights.copy(), "mask": t.mask.copy()}

    def _set_params(self, p: dict) -> None:
        self.dynamics_, self.covariances_, self.startprob_ = p["dynamics"], p["cov"], p["start"]
        mask = p.get("mask", self.transition_mask_)
        self.transition_mask_ = mask
        self.transitions_ = EntryExitTransitions(mask, p["exit"], p["entry"])

    # ------------------------------------------------------------------ inference
    def _single(self, states, actions, features) -> dict:
        if not hasattr(self, "dynamics_"):
            raise ValueError("this STARHMM is not fitted yet: call fit first")
        seq = (states, actions) if features is None else (states, actions, features)
        if self.uses_features_ and features is None:
            raise ValueError("this model was fit with features: pass features (T, df)")
        return self._batch(self._check_sequences([seq], fitting=False))

    def filter(self, states, actions, features=None) -> np.ndarray:
        """Causal phase beliefs ``p(z_t | s_0..t, a_0..t-1)`` (the forward filter).

        One step at a time: :class:`models.phase.OnlinePhaseFilter`.

        Parameters
        ----------
        states : ndarray, shape (T, ds)
        actions : ndarray, shape (T, da)
        features : ndarray, shape (T, df), optional
            Required if the model was fit with features.

        Returns
        -------
        ndarray, shape (T, K)
            Beliefs; rows sum to 1.

        Raises
        ------
        ValueError
            If the model is not fitted or the shapes do not match the training data.
        """
        b = self._single(states, actions, features)
        log_alpha, _ = inf.forward(self._log_pi(b), self._log_trans(b), self._log_emit(b))
        return np.exp(log_alpha[0])

    def predict_proba(self, states, actions, features=None) -> np.ndarray:
        """Smoothed phase posteriors ``p(z_t | whole sequence)`` (forward-backward).

        Parameters
        ----------
        states, actions, features
            As :meth:`filter`.

        Returns
        -------
        ndarray, shape (T, K)
            Posteriors; rows sum to 1.
        """
        b = self._single(states, actions, features)
        gamma, _, _ = inf.posteriors(self._log_pi(b), self._log_trans(b), self._log_emit(b))
        return gamma[0]

    def predict(self, states, actions, features=None) -> np.ndarray:
        """Most likely phase sequence (Viterbi).

        Parameters
        ----------
        states, actions, features
            As :meth:`filter`.

        Returns
        -------
        ndarray of int, shape (T,)
            Phase indices.
        """
        b = self._single(states, actions, features)
        paths, _ = inf.viterbi(self._log_pi(b), self._log_trans(b), self._log_emit(b))
        return paths[0]

    def score(self, states, actions, features=None) -> float:
        """Log-likelihood of a sequence.

        Parameters
        ----------
        states, actions, features
            As :meth:`filter`.

        Returns
        -------
        float
            ``log p(s_1..T-1 | s_0, actions[, features])`` in nats (plus ``log p(s_0)`` on
            the level columns, if any).
        """
        b = self._single(states, actions, features)
        _, ll = inf.forward(self._log_pi(b), self._log_trans(b), self._log_emit(b))
        return float(ll[0])

    # ------------------------------------------------------------------ generation
    def sample(
        self,
        initial_state: np.ndarray,
        phase: int | None,
        controller: Callable[[int, np.ndarray], np.ndarray] | np.ndarray,
        n_steps: int,
        rng: int | np.random.Generator | None = None,
        *,
        features_fn: Callable[[np.ndarray], np.ndarray] | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Roll the multi-phase model forward.

        Parameters
        ----------
        initial_state : ndarray, shape (ds,)
            First state.
        phase : int or None
            Initial phase; None samples it from ``startprob_``.
        controller : callable or ndarray
            ``controller(t, state) -> action (da,)``, or an action array (>= n_steps - 1, da).
        n_steps : int
            Number of states returned (>= 1).
        rng : int or Generator, optional
            Seed or generator of the sampled phases and noise.
        features_fn : callable, optional
            ``features_fn(state) -> (df,)`` features; required if the model was fit with
            separate features.
        deterministic : bool
            Take the most likely phase and the mean next state at every step.

        Returns
        -------
        states : ndarray, shape (n_steps, ds)
            Sampled states, starting with ``initial_state``.
        phases : ndarray of int, shape (n_steps,)
            Sampled phases.
        actions : ndarray, shape (n_steps - 1, da)
            The actions applied.

        Raises
        ------
        ValueError
            Bad arguments, or the rolled state overflows (unstable learned dynamics).
        """
        if not hasattr(self, "dynamics_"):
            raise ValueError("this STARHMM is not fitted yet: call fit first")
        return rollout(self, initial_state, phase, controller, n_steps, rng,
                       features_fn=features_fn, deterministic=deterministic)

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        """Write the fitted model to ``path`` (npz + JSON; the feature map by name).

        Parameters
        ----------
        path : str or Path
            Target file.

        Returns
        -------
        Path
            The file written.
        """
        return save_phase_model(self, path)

    @classmethod
    def load(cls, path: str | Path, feature_map: Callable | None = None) -> STARHMM:
        """Read a model written by :meth:`save`.

        Parameters
        ----------
        path : str or Path
            File written by :meth:`save`.
        feature_map : callable, optional
            Overrides the recorded feature map (needed when it cannot be re-imported).

        Returns
        -------
        STARHMM
            A fitted instance of the class ``load`` is called on. ``STARHMM.load`` also reads
            an ARHMM file (as a STARHMM with ``state_dependent=False``); ``ARHMM.load`` reads
            ARHMM files only.
        """
        return load_phase_model(cls, path, feature_map)

    # convenience views
    @property
    def A_(self) -> np.ndarray:
        """Dynamics matrices A_k, shape (K, ds, dr) (columns: ``regressor_columns_``)."""
        return self.dynamics_[:, :, : len(self.regressor_columns_)]

    @property
    def B_(self) -> np.ndarray:
        """Action matrices B_k, shape (K, ds, da)."""
        dr = len(self.regressor_columns_)
        return self.dynamics_[:, :, dr : dr + self.n_actions_in_]

    @property
    def c_(self) -> np.ndarray:
        """Offsets c_k, shape (K, ds)."""
        return self.dynamics_[:, :, -1]


class ARHMM(STARHMM):
    """The plain autoregressive HMM: a STARHMM with state-independent transitions.

    The baseline of [1]_: the transition features are the bias alone, so the exit and entry
    probabilities are constants per phase.

    Parameters
    ----------
    n_phases : int
        Number of phases K (>= 1).
    **kwargs
        The other parameters of :class:`STARHMM`, except ``state_dependent``.

    Raises
    ------
    ValueError
        If ``state_dependent`` is passed.

    References
    ----------
    .. [1] O. Kroemer, H. van Hoof, G. Neumann, J. Peters, "Learning to Predict Phases of
       Manipulation Tasks as Hidden States", ICRA 2014.

    Examples
    --------
    The pushes of the :class:`STARHMM` example; the exit probabilities do not depend on the
    state:

    >>> import numpy as np
    >>> from models.phase import ARHMM
    >>> rng = np.random.default_rng(0)
    >>> def push(n_steps=30):
    ...     # 1-D push: the state follows the action until a wall at s = 1 blocks it
    ...     actions = rng.uniform(0.02, 0.08, (n_steps, 1))
    ...     s = [rng.uniform(0.0, 0.2)]
    ...     for a in actions[:-1, 0]:
    ...         s.append((s[-1] + a if s[-1] < 1.0 else s[-1]) + rng.normal(0.0, 0.005))
    ...     return np.array(s)[:, None], actions
    >>> sequences = [push() for _ in range(5)]
    >>> model = ARHMM(2, n_restarts=1, random_state=0).fit(sequences)
    >>> states, actions = sequences[0]
    >>> print("".join(str(z) for z in model.predict(states, actions)))
    000000000000000000111111111111
    >>> np.round(model.transitions_.exit_probability(np.ones(1)), 3)  # per phase, any state
    array([0.062, 0.02 ])
    """

    def __init__(self, n_phases: int, **kwargs) -> None:
        if "state_dependent" in kwargs:
            raise ValueError("ARHMM has state-independent transitions; use STARHMM instead")
        super().__init__(n_phases, state_dependent=False, **kwargs)
