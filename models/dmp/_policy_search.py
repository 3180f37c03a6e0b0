"""Episodic Relative Entropy Policy Search (REPS, [1]_) with a Gaussian search distribution.

A Gaussian search distribution ``N(mu, Sigma)`` over parameter vectors (e.g. flat DMP weights) is
improved from batches of episodes. Each iteration samples ``n_samples`` parameter vectors, scores
them with the user's ``rollout(W (B, n_w)) -> returns (B,)`` and solves

    max_p E_p[R]   subject to   KL(p || q) <= epsilon,

over distributions ``p`` on the samples (``q`` uniform). The solution weights sample i by
``exp(R_i / eta)``, where the temperature ``eta`` minimises the dual

    g(eta) = eta epsilon + eta log( mean_i exp((R_i - max R) / eta) ) + max R,

and the new Gaussian is the weighted maximum-likelihood fit of the samples (a ridge ``min_std^2``
keeps the covariance positive definite). Returns are standardised before the dual is solved, so
``epsilon`` alone sets the step size (docs/methods.md, section "Episodic REPS").

References
----------
.. [1] J. Peters, K. Muelling, Y. Altun, "Relative Entropy Policy Search", AAAI 2010.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize_scalar
from tqdm.auto import tqdm

from models.validation import check_array, check_positive, check_rng

__all__ = ["EpisodicREPS", "reps_weights"]


def reps_weights(returns: object, epsilon: float) -> tuple[np.ndarray, float]:
    """Sample weights of one REPS update.

    Parameters
    ----------
    returns : ndarray, shape (N,)
        Returns of the episodes (higher is better), N >= 2.
    epsilon : float
        KL bound (> 0), in nats.

    Returns
    -------
    weights : ndarray, shape (N,)
        Non-negative, summing to one (uniform if all returns are equal).
    eta : float
        The temperature, in units of the returns (``inf`` if all returns are equal).

    Raises
    ------
    ValueError
        If ``returns`` is not a finite vector of at least two entries or ``epsilon <= 0``.

    Examples
    --------
    >>> import numpy as np
    >>> from models.dmp import reps_weights
    >>> w, eta = reps_weights(np.array([0.0, 1.0, 2.0, 3.0]), epsilon=0.5)
    >>> print(f"{w.sum():.3f}", bool(np.all(np.diff(w) > 0)))
    1.000 True
    """
    R = check_array(returns, "returns", shape=(None,), min_rows=2)
    epsilon = float(check_positive(epsilon, "epsilon"))
    scale = float(np.std(R))
    if scale < 1e-300:
        return np.full(len(R), 1.0 / len(R)), np.inf
    Rn = (R - R.max()) / scale

    def dual(log_eta: float) -> float:
        eta = np.exp(log_eta)
        return eta * epsilon + eta * np.log(np.mean(np.exp(Rn / eta)))

    res = minimize_scalar(dual, bounds=(-12.0, 12.0), method="bounded",
                          options={"xatol": 1e-6})  # fmt: skip
    eta = float(np.exp(res.x))
    w = np.exp(Rn / eta)
    return w / w.sum(), eta * scale


class EpisodicREPS:
    """Episodic REPS [1]_ with a Gaussian search distribution.

    Parameters
    ----------
    epsilon : float
        KL bound per iteration, nats.
    n_samples : int
        Episodes per iteration (>= 2).
    n_iterations : int
        Iterations of :meth:`fit` (>= 1).
    init_std : float or ndarray, shape (n_w,)
        Initial standard deviation of the search distribution, in parameter units.
    min_std : float
        Ridge on the covariance, in parameter (standard deviation) units.
    random_state : int or numpy.random.Generator, optional
        Seed or generator of the parameter samples.
    progress : bool
        Show a tqdm progress bar.

    Attributes
    ----------
    mean_ : ndarray, shape (n_w,)
        Mean of the final search distribution.
    cov_ : ndarray, shape (n_w, n_w)
        Covariance of the final search distribution.
    returns_ : ndarray, shape (n_iterations,)
        Mean sampled return per iteration.
    mean_returns_ : ndarray, shape (n_iterations + 1,)
        Return of the distribution mean before the first and after every update.
    eta_ : ndarray, shape (n_iterations,)
        Temperatures, in units of the returns.
    best_weights_ : ndarray, shape (n_w,)
        The parameter vector with ``best_return_``.
    best_return_ : float
        Best return of any evaluated parameter vector (samples and means).

    References
    ----------
    .. [1] J. Peters, K. Muelling, Y. Altun, "Relative Entropy Policy Search", AAAI 2010.

    Examples
    --------
    Maximise a concave quadratic return of three parameters:

    >>> import numpy as np
    >>> from models.dmp import EpisodicREPS
    >>> target = np.array([1.0, -2.0, 0.5])
    >>> def rollout(W):
    ...     return -np.sum((W - target) ** 2, axis=1)
    >>> reps = EpisodicREPS(n_samples=40, n_iterations=40, random_state=0)
    >>> reps = reps.fit(rollout, mean_init=np.zeros(3))
    >>> reps.mean_.shape, reps.mean_returns_.shape
    ((3,), (41,))
    >>> print(f"{reps.mean_returns_[0]:.2f} -> {reps.mean_returns_[-1]:.2f}")
    -5.25 -> -0.00
    >>> np.round(reps.mean_, 1) + 0.0
    array([ 1. , -2. ,  0.5])
    """

    def __init__(
        self,
        epsilon: float = 1.0,
        n_samples: int = 40,
        n_iterations: int = 50,
        init_std: float | np.ndarray = 1.0,
        min_std: float = 1e-6,
        random_state: int | np.random.Generator | None = None,
        progress: bool = False,
    ) -> None:
        self.epsilon = epsilon
        self.n_samples = n_samples
        self.n_iterations = n_iterations
        self.init_std = init_std
        self.min_std = min_std
        self.random_state = random_state
        self.progress = progress

    def _evaluate(self, rollout: Callable[[np.ndarray], np.ndarray], W: np.ndarray) -> np.ndarray:
        R = np.asarray(rollout(W), dtype=float)
        if R.shape != (len(W),):
            raise ValueError(f"rollout must return shape ({len(W)},) for a batch of {len(W)} "
                             f"parameter vectors, got {R.shape}")  # fmt: skip
        if not np.all(np.isfinite(R)):
            raise ValueError("rollout returned NaN or infinite returns")
        k = int(np.argmax(R))
        if R[k] > self.best_return_:
            self.best_return_, self.best_weights_ = float(R[k]), W[k].copy()
        return R

    def fit(self, rollout: Callable[[np.ndarray], np.ndarray], mean_init: object) -> EpisodicREPS:
        """Run ``n_iterations`` REPS updates from ``N(mean_init, init_std^2 I)``.

        Parameters
        ----------
        rollout : callable
            ``rollout(W)`` with ``W`` of shape (B, n_w) returns the returns, shape (B,)
            (higher is better).
        mean_init : ndarray, shape (n_w,)
            Initial mean of the search distribution.

        Returns
        -------
        EpisodicREPS
            ``self``.

        Raises
        ------
        ValueError
            On bad hyper-parameters, or if ``rollout`` returns a wrong shape or NaN/inf.
        """
        mu = check_array(mean_init, "mean_init", shape=(None,)).copy()
        n_w = len(mu)
        if int(self.n_samples) != self.n_samples or self.n_samples < 2:
            raise ValueError(f"n_samples must be an integer >= 2, got {self.n_samples!r}")
        if int(self.n_iterations) != self.n_iterations or self.n_iterations < 1:
            raise ValueError(f"n_iterations must be a positive integer, got {self.n_iterations!r}")
        std = check_positive(self.init_std, "init_std")
        std = np.broadcast_to(std, (n_w,)) if std.ndim == 0 else std
        if std.shape != (n_w,):
            raise ValueError(f"init_std must be a scalar or have shape ({n_w},), got {std.shape}")
        check_positive(self.min_std, "min_std", allow_zero=True)
        rng = check_rng(self.random_state)
        cov = np.diag(std**2)
        self.best_return_, self.best_weights_ = -np.inf, mu.copy()
        mean_returns = [self._evaluate(rollout, mu[None])[0]]
        sample_returns, etas = [], []
        for _ in tqdm(range(self.n_iterations), disable=not self.progress, desc="REPS"):
            W = rng.multivariate_normal(mu, cov, size=self.n_samples, method="cholesky")
            R = self._evaluate(rollout, W)
            d, eta = reps_weights(R, self.epsilon)
            mu = d @ W
            diff = W - mu
            cov = (diff * d[:, None]).T @ diff + self.min_std**2 * np.eye(n_w)
            cov = 0.5 * (cov + cov.T)
            sample_returns.append(R.mean())
            etas.append(eta)
            mean_returns.append(self._evaluate(rollout, mu[None])[0])
        self.mean_, self.cov_ = mu, cov
        self.returns_ = np.array(sample_returns)
        self.mean_returns_ = np.array(mean_returns)
        self.eta_ = np.array(etas)
        return self

    def sample(self, n: int, random_state: int | np.random.Generator | None = None) -> np.ndarray:
        """Draw parameter vectors from the fitted search distribution.

        Parameters
        ----------
        n : int
            Number of vectors.
        random_state : int or numpy.random.Generator, optional
            Seed or generator.

        Returns
        -------
        ndarray, shape (n, n_w)
            Samples of ``N(mean_, cov_)``.

        Raises
        ------
        ValueError
            If the search has not been fitted.
        """
        if not hasattr(self, "mean_"):
            raise ValueError("EpisodicREPS is not fitted yet: call fit(rollout, mean_init)")
        return check_rng(random_state).multivariate_normal(self.mean_, self.cov_, size=n)
