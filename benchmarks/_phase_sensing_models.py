"""The HMMs of ``benchmarks/phase_sensing.py`` and how their rollout settings are chosen.

Shared with ``benchmarks/phase_sensing_errors.py``, which rebuilds the same cells: the model
factories (:func:`make_models`), the candidate persistence ridges and rollout noise scales, and
their choice on the training demonstrations only (:func:`select_rollout_settings`).
"""

from __future__ import annotations

import numpy as np

from models.phase import ARHMM, STARHMM, match_phases
from models.phase._rollout_scores import rollout_scores
from models.phase._sensed_model import sensed_model_params

N_PHASES = 5
N_TEST = 6
#: the STARHMM rows' transition features (``sensed_model_params(transition_features=...)``)
STAR_TRANSITION_FEATURES = "dynamic"
#: the rollout sampler's ``state_noise_scale`` values tried on the training demonstrations
#: (0, the mean state under sampled phases, is not a sample of the model's state: not tried)
STATE_NOISE_CANDIDATES = (1.0, 0.5, 0.35, 0.25, 0.15, 0.1)
#: the autoregression's persistence ridge (``STARHMM(dynamics_reg=...)``) values tried with them:
#: sensor noise on a regressor attenuates a hand position's fitted self-coefficient below 1 (a
#: sampled hand then drifts towards its phase's mean position), the ridge pulls it back to 1
DYNAMICS_REG_CANDIDATES = (0.0, 0.1, 1.0, 10.0)


def make_models(quick: bool, seed: int, n_train: int, dynamics_reg: float = 0.0) -> dict:
    """STARHMM and ARHMM, each from the sensed contact patterns (tactile areas and lift > 0.5
    units, ``sensed_model_params``) and from ``init="auto"`` (the best training likelihood
    over k-means, segments, random blocks, the ARHMM's labels and the contact patterns).
    Neither reads the ground truth. The STARHMM rows use the proposed transition features
    (``transition_features="dynamic"``); "(default features)" is ``sensed_model_params()``
    as it is. The ARHMM has no transition features, so both give it the same model. Every
    model gets the same autoregression (``dynamics_reg``: its persistence ridge)."""
    run = dict(n_restarts=1, max_iter=30 if quick else 60, tol=1e-6,
               reg=1e-6, random_state=seed, min_transition_count=max(2, n_train // 5),
               dynamics_reg=float(dynamics_reg))
    star = sensed_model_params(transition_features=STAR_TRANSITION_FEATURES)
    default = sensed_model_params()
    plain = {k: v for k, v in default.items() if k not in ("transition_actions", "feature_map")}
    auto = {"init": "auto"}
    return {"STARHMM": lambda: STARHMM(N_PHASES, **star, **run),
            "STARHMM (default features)": lambda: STARHMM(N_PHASES, **default, **run),
            "STARHMM (auto init)": lambda: STARHMM(N_PHASES, **{**star, **auto}, **run),
            "ARHMM": lambda: ARHMM(N_PHASES, **plain, **run),
            "ARHMM (auto init)": lambda: ARHMM(N_PHASES, **{**plain, **auto}, **run)}


def select_rollout_settings(make, train: list, z_train: list, n_samples: int, seed: int
                            ) -> tuple[float, float, dict]:
    """The persistence ridge and the rollout sampler's ``state_noise_scale``, chosen on the
    TRAINING demonstrations only: for every :data:`DYNAMICS_REG_CANDIDATES` entry fit
    ``make(dynamics_reg)`` on all but the last ``N_TEST`` of them, match on those ``N_TEST``
    and score their rollouts at every :data:`STATE_NOISE_CANDIDATES` entry; the best
    phase-order share wins (ties: the larger scale, nearer the fitted noise, then the smaller
    ridge, nearer least squares). Returns ``(dynamics_reg, scale, {"reg/scale": share})``."""
    fit, val, z_val = train[:-N_TEST], train[-N_TEST:], z_train[-N_TEST:]
    true = np.concatenate(z_val)
    shares = {}
    for dreg in DYNAMICS_REG_CANDIDATES:
        model = make(dreg).fit(fit)
        mapping = match_phases(true, np.concatenate([model.predict(s, a) for s, a in val]),
                               N_PHASES, N_PHASES)
        for scale in STATE_NOISE_CANDIDATES:
            gen = np.random.default_rng([seed, int(round(100 * scale))])
            shares[dreg, scale] = rollout_scores(model, val, z_val, mapping, n_samples, gen,
                                                 state_noise_scale=scale)["rollout_order"]
    best = max(shares, key=lambda k: (shares[k], k[1], -k[0]))
    return float(best[0]), float(best[1]), {f"{r:g}/{c:g}": v for (r, c), v in shares.items()}
