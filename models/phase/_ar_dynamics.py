"""Per-phase linear-Gaussian autoregressive dynamics: likelihoods and weighted least squares.

Phase ``k`` predicts ``s_{t+1} = Theta_k x_t + noise``, ``noise ~ N(0, Sigma_k)``, with the
regressor ``x_t = [s_t, a_t, 1]`` (or only some state columns of ``s_t``, see
``regressor_columns`` of :class:`models.phase.STARHMM`) and ``Theta_k = [A_k B_k c_k]`` of shape
(ds, D), ``D = ds + da + 1`` with all state columns. Pure numpy.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "regressors", "whitening", "log_likelihoods", "log_likelihoods_whitened", "fit_weighted",
    "level_log_likelihoods",
]

_LOG_2PI = np.log(2.0 * np.pi)


def regressors(states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Autoregression regressors ``[s_t, a_t, 1]`` for t = 0..T-2.

    Parameters
    ----------
    states : ndarray, shape (T, ds)
    actions : ndarray, shape (T, da)
        ``actions[t]`` drives ``states[t] -> states[t+1]``; the last one is unused.

    Returns
    -------
    ndarray, shape (T-1, ds + da + 1)
        One regressor per step.
    """
    m = len(states) - 1
    return np.hstack([states[:-1], actions[:-1], np.ones((m, 1))])


def whitening(covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse Cholesky factors and log-determinants of covariance matrices.

    Parameters
    ----------
    covariances : ndarray, shape (K, ds, ds)
        Symmetric positive definite.

    Returns
    -------
    chol_inv : ndarray, shape (K, ds, ds)
        ``L_k^-1`` with ``Sigma_k = L_k L_k'``, so ``|L_k^-1 r|^2 = r' Sigma_k^-1 r``.
    log_det : ndarray, shape (K,)
        ``log det Sigma_k``.

    Raises
    ------
    numpy.linalg.LinAlgError
        If a covariance is not positive definite.
    """
    chol = np.linalg.cholesky(covariances)
    return np.linalg.inv(chol), 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)


def log_likelihoods_whitened(
    x: np.ndarray, y: np.ndarray, dynamics: np.ndarray, chol_inv: np.ndarray, log_det: np.ndarray
) -> np.ndarray:
    """:func:`log_likelihoods` with a precomputed :func:`whitening` of the covariances.

    Parameters
    ----------
    x : ndarray, shape (..., D)
        Regressors.
    y : ndarray, shape (..., ds)
        Next states.
    dynamics : ndarray, shape (K, ds, D)
        ``Theta_k`` per phase.
    chol_inv, log_det : ndarray, shapes (K, ds, ds) and (K,)
        From :func:`whitening`.

    Returns
    -------
    ndarray, shape (..., K)
        ``log N(y; Theta_k x, Sigma_k)`` in nats.
    """
    n_phases, ds, dim = dynamics.shape
    mean = (x.reshape(-1, dim) @ dynamics.reshape(n_phases * ds, dim).T).reshape(-1, n_phases, ds)
    resid = y.reshape(-1, 1, ds) - mean
    sq = np.empty((resid.shape[0], n_phases))
    for k in range(n_phases):  # BLAS products, one per phase
        white = resid[:, k] @ chol_inv[k].T
        sq[:, k] = np.einsum("md,md->m", white, white)
    out = -0.5 * (sq + log_det + ds * _LOG_2PI)
    return out.reshape(*x.shape[:-1], n_phases)


def log_likelihoods(x: np.ndarray, y: np.ndarray, dynamics: np.ndarray, covariances: np.ndarray):
    """Log-density of every target under every phase.

    Parameters
    ----------
    x : ndarray, shape (..., D)
        Regressors ``[s_t, a_t, 1]``.
    y : ndarray, shape (..., ds)
        Next states ``s_{t+1}``.
    dynamics : ndarray, shape (K, ds, D)
        ``Theta_k`` per phase.
    covariances : ndarray, shape (K, ds, ds)
        ``Sigma_k`` per phase, symmetric positive definite.

    Returns
    -------
    ndarray, shape (..., K)
        ``log N(y; Theta_k x, Sigma_k)`` in nats.
    """
    chol_inv, log_det = whitening(covariances)
    return log_likelihoods_whitened(x, y, dynamics, chol_inv, log_det)


def fit_weighted(
    x: np.ndarray, y: np.ndarray, weights: np.ndarray, reg: float,
    level_rows: np.ndarray | None = None,
    level_variance: float | None = None,
    prior: np.ndarray | None = None,
    prior_reg: float | np.ndarray = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted least squares per phase and the weighted residual covariance.

    Parameters
    ----------
    x : ndarray, shape (M, D)
        Regressors of the M steps.
    y : ndarray, shape (M, ds)
        Next states.
    weights : ndarray, shape (M, K)
        Responsibility of phase k for sample m (``gamma_{t+1}(k)``).
    reg : float
        Ridge added to every covariance (squared state units). A tiny relative ridge
        (1e-9 of the mean Gram diagonal) keeps the normal equations solvable.
    level_rows : ndarray of int, optional
        Outputs predicted by a per-phase level alone: their rows of ``Theta_k`` are zero but
        for the bias (last regressor), which is the weighted mean of those outputs.
    level_variance : float, optional
        A fixed noise variance of the ``level_rows`` outputs, uncorrelated with the others
        (their covariance rows and columns are replaced); None: estimated like the others.
    prior : ndarray, shape (ds, D), optional
        Dynamics the ridge ``prior_reg`` pulls ``Theta_k`` towards (e.g. persistence: each
        regressed state column predicts itself); default zeros.
    prior_reg : float or ndarray, shape (D,)
        Scale-free ridge: regressor d is penalised by ``prior_reg[d]`` times its weighted
        scatter ``[X' W X]_dd`` (a float: the same for every regressor but the bias, the last
        one, which is never penalised). It keeps couplings the data hardly
        determine (a column that barely varies within a phase) at the prior instead of at
        whatever fits the noise, so that rollouts of the model stay near the data.

    Returns
    -------
    dynamics : ndarray, shape (K, ds, D)
        ``Theta_k`` per phase.
    covariances : ndarray, shape (K, ds, ds)
        Weighted residual covariances plus ``reg I``, symmetrised.
    totals : ndarray, shape (K,)
        Total weight per phase (phases with ~0 weight should keep their old parameters).
    """
    ds, dim = y.shape[1], x.shape[1]
    n_phases = weights.shape[1]
    theta = np.empty((n_phases, ds, dim))
    cov = np.empty((n_phases, ds, ds))
    totals = weights.sum(axis=0)
    for k in range(n_phases):  # BLAS products, one per phase
        xw = x * weights[:, k : k + 1]
        gram = xw.T @ x
        rhs = xw.T @ y
        stabiliser = 1e-9 * (np.trace(gram) / dim + 1.0)  # of the data alone, not the penalty
        strength = np.broadcast_to(np.asarray(prior_reg, float), (dim,))
        if np.any(strength > 0.0):
            penalty = strength * np.diag(gram)
            penalty[-1] = 0.0
            gram += np.diag(penalty)
            if prior is not None:
                rhs += penalty[:, None] * prior.T
        gram += stabiliser * np.eye(dim)
        theta[k] = np.linalg.solve(gram, rhs).T
        if level_rows is not None and len(level_rows):
            theta[k, level_rows] = 0.0
            theta[k, level_rows, -1] = (
                weights[:, k] @ y[:, level_rows] / max(totals[k], 1e-12)
            )
        resid = y - x @ theta[k].T
        cov[k] = (resid * weights[:, k : k + 1]).T @ resid / max(totals[k], 1e-12)
    cov += (reg + 1e-12) * np.eye(ds)
    cov = 0.5 * (cov + cov.transpose(0, 2, 1))
    if level_rows is not None and len(level_rows) and level_variance is not None:
        cov[:, level_rows, :] = 0.0
        cov[:, :, level_rows] = 0.0
        cov[:, level_rows, level_rows] = float(level_variance)
    return theta, cov, totals


def level_log_likelihoods(
    states: np.ndarray, dynamics: np.ndarray, covariances: np.ndarray, columns: np.ndarray
) -> np.ndarray:
    """Log-density of states under each phase's level model on ``columns``, shape (N, K).

    Level columns are predicted by the bias alone, ``N(c_k, Sigma_k)`` restricted to them, which
    needs no previous state (so it also scores the first state of a sequence).

    Parameters
    ----------
    states : ndarray, shape (N, ds)
        States to score.
    dynamics : ndarray, shape (K, ds, D)
        ``Theta_k``; the last column is the bias ``c_k``.
    covariances : ndarray, shape (K, ds, ds)
        ``Sigma_k`` per phase.
    columns : ndarray of int, shape (dl,)
        The level columns.

    Returns
    -------
    ndarray, shape (N, K)
        Log-densities in nats; zeros when ``columns`` is empty.
    """
    if not len(columns):
        return np.zeros((len(states), dynamics.shape[0]))
    mean = dynamics[:, columns, -1]  # (K, dl)
    cov = covariances[:, columns][:, :, columns]  # (K, dl, dl)
    chol_inv, log_det = whitening(cov)
    white = np.einsum("kij,nkj->nki", chol_inv, states[:, None, columns] - mean[None])
    return -0.5 * (np.einsum("nki,nki->nk", white, white) + log_det
                   + len(columns) * _LOG_2PI)
