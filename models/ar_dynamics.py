"""Per-phase linear-Gaussian autoregressive dynamics: likelihoods and weighted least squares.

Phase ``k`` predicts ``s_{t+1} = Theta_k x_t + noise``, ``noise ~ N(0, Sigma_k)``, with the
regressor ``x_t = [s_t, a_t, 1]`` and ``Theta_k = [A_k B_k c_k]`` of shape (ds, ds + da + 1).
Pure numpy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["regressors", "whitening", "log_likelihoods", "log_likelihoods_whitened", "fit_weighted"]

_LOG_2PI = np.log(2.0 * np.pi)


def regressors(states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``[s_t, a_t, 1]`` for t = 0..T-2, shape (T-1, ds + da + 1)."""
    m = len(states) - 1
    return np.hstack([states[:-1], actions[:-1], np.ones((m, 1))])


def whitening(covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse Cholesky factors (K, ds, ds) and log-determinants (K,) of the covariances."""
    chol = np.linalg.cholesky(covariances)
    return np.linalg.inv(chol), 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)


def log_likelihoods_whitened(
    x: np.ndarray, y: np.ndarray, dynamics: np.ndarray, chol_inv: np.ndarray, log_det: np.ndarray
) -> np.ndarray:
    """:func:`log_likelihoods` with precomputed :func:`whitening` (the online filter's path)."""
    resid = y[..., None, :] - np.einsum("...d,ked->...ke", x, dynamics)
    white = np.einsum("kij,...kj->...ki", chol_inv, resid)
    return -0.5 * (np.sum(white * white, axis=-1) + log_det + y.shape[-1] * _LOG_2PI)


def log_likelihoods(x: np.ndarray, y: np.ndarray, dynamics: np.ndarray, covariances: np.ndarray):
    """Log-density of every target under every phase.

    Parameters
    ----------
    x : ndarray, shape (..., D)
        Regressors ``[s_t, a_t, 1]``.
    y : ndarray, shape (..., ds)
        Next states ``s_{t+1}``.
    dynamics : ndarray, shape (K, ds, D)
    covariances : ndarray, shape (K, ds, ds), symmetric positive definite.

    Returns
    -------
    ndarray, shape (..., K)
        ``log N(y; Theta_k x, Sigma_k)`` in nats.
    """
    chol_inv, log_det = whitening(covariances)
    return log_likelihoods_whitened(x, y, dynamics, chol_inv, log_det)


def fit_weighted(
    x: np.ndarray, y: np.ndarray, weights: np.ndarray, reg: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted least squares per phase and the weighted residual covariance.

    Parameters
    ----------
    x : ndarray, shape (M, D)
    y : ndarray, shape (M, ds)
    weights : ndarray, shape (M, K)
        Responsibility of phase k for sample m (``gamma_{t+1}(k)``).
    reg : float
        Ridge added to every covariance (squared state units). A tiny relative ridge
        (1e-9 of the mean Gram diagonal) keeps the normal equations solvable.

    Returns
    -------
    dynamics : ndarray, shape (K, ds, D)
    covariances : ndarray, shape (K, ds, ds)
    totals : ndarray, shape (K,)
        Total weight per phase (phases with ~0 weight should keep their old parameters).
    """
    ds, dim = y.shape[1], x.shape[1]
    gram = np.einsum("mk,md,me->kde", weights, x, x)
    ridge = 1e-9 * (np.trace(gram, axis1=1, axis2=2) / dim + 1.0)
    gram += ridge[:, None, None] * np.eye(dim)
    rhs = np.einsum("mk,md,me->kde", weights, x, y)
    theta = np.linalg.solve(gram, rhs).transpose(0, 2, 1)
    resid = y[:, None, :] - np.einsum("md,ked->mke", x, theta)
    totals = weights.sum(axis=0)
    cov = np.einsum("mk,mki,mkj->kij", weights, resid, resid)
    cov /= np.maximum(totals, 1e-12)[:, None, None]
    cov += (reg + 1e-12) * np.eye(ds)
    return theta, 0.5 * (cov + cov.transpose(0, 2, 1)), totals
