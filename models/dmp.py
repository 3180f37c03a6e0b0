"""Discrete dynamic movement primitives (DMPs) with Kroemer's amplitude modification.

Variant (Ijspeert, Nakanishi, Hoffmann, Pastor and Schaal, Neural Computation 2013, eqs. 2.1-2.3),
with a time constant ``T = tau * duration_`` in seconds (``duration_`` is the demonstration's
length, so ``tau = 1`` replays at the demonstrated speed and ``tau = 2`` takes twice as long)::

    T dz/dt = alpha_z (beta_z (g - y) - z) + a f(x)      (transformation system)
    T dy/dt = z
    T dx/dt = -alpha_x x                                 (canonical system, x(0) = 1)
    f(x)    = sum_i w_i psi_i(x) x / sum_i psi_i(x),     psi_i(x) = exp(-h_i (x - c_i)^2)

The centres ``c_i = exp(-alpha_x i / (n_basis - 1))`` are equally spaced in time over the
demonstration and ``h_i = 1 / (width * (c_{i+1} - c_i))^2``. Per dimension, ``a`` is the forcing
amplitude, computed from the start ``y0`` and goal ``g`` by the amplitude rule:

- ``"standard"`` (Ijspeert 2013): ``a = g - y0``. The trajectory is scaled by the goal distance,
  mirrored when ``g - y0`` changes sign and collapsed when ``g`` is near ``y0``.
- ``"kroemer"`` (Kroemer et al. 2010, thesis ch. 2, eta = 0.25). The exact formula was not
  available; this module's design decouples the amplitude from ``g - y0``::

      a = sign(a_ref) ((1 - eta) |a_ref| + eta |g - y0|)

  with ``a_ref`` the (mean) demonstrated ``g - y0``. It equals the demonstrated amplitude on the
  demonstration, grows only by ``eta`` per unit of extra goal distance (a larger goal stays
  inside a workspace bound the standard rule would cross), never changes sign (a goal on the
  other side of the start keeps the demonstrated approach side) and never collapses to zero.
- Dimensions whose demonstrated ``|g - y0|`` is below ``1e-3`` of their own range (a lateral
  excursion that returns) or below ``amplitude_tol`` (default 1%) of the largest demonstrated
  ``|g - y0|`` (a dimension that barely moved, e.g. a hand kept in a plane) use the fixed
  amplitude ``a = 1`` under both rules: scaling them by ``(g - y0) / a_ref`` would blow a
  sub-millimetre demonstration up into a violent movement from a new start.

Attractor (``attractor`` parameter). ``"goal"`` is Ijspeert's fixed attractor ``g``. With
``"minimum_jerk"`` the spring tracks the moving reference ``r(t) = y0 + (g - y0) p(s)``,
``p(s) = 10 s^3 - 15 s^4 + 6 s^5``, ``s = min(1, -ln(x) / alpha_x)`` (the demonstration's time
fraction), with its velocity and acceleration fed forward (in the spirit of the moving target of
Hoffmann et al. 2009)::

    T dz/dt = alpha_z (beta_z (r - y) - (z - T dr/dt)) + T^2 d2r/dt2 + a f(x)

so ``y = r + d`` where the deviation ``d`` is a DMP with goal 0 driven by ``a f``. The forcing
then carries only the demonstration's deviation from a minimum-jerk reach; with the fixed goal
it also has to cancel the fast spring, a part that changes sign with ``g - y0`` although the
shape part should not. Kroemer's amplitude rule is meant for this attractor. Both end at ``g``.

Integration is exact for the linear spring-damper with the forcing term held over a step at its
mid-step phase value (zero-order hold, second-order accurate in ``dt``), so the same result is
obtained at 1 ms or 10 ms steps. :func:`dmp_step` is the pure step function the Drake system uses;
:meth:`DMP.rollout_batch` integrates many start states / goals / weight vectors at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.linalg import expm

from models.persistence import load_model, save_model
from models.validation import check_array, check_positive

__all__ = [
    "DMP",
    "DmpGains",
    "amplitude",
    "reference_profile",
    "basis_features",
    "dmp_step",
    "minimum_jerk",
    "transition_matrices",
]

AMPLITUDE_RULES = ("standard", "kroemer")
ATTRACTORS = ("goal", "minimum_jerk")
_DEGENERATE_RATIO = 1e-3


@dataclass(frozen=True)
class DmpGains:
    """Constant gains shared by the transformation and canonical systems (dimensionless)."""

    alpha_z: float = 25.0
    beta_z: float = 6.25
    alpha_x: float = float(np.log(100.0))  # x(T) = 0.01 at the end of the demonstration


def minimum_jerk(t: np.ndarray, y0: np.ndarray, g: np.ndarray, duration: float) -> np.ndarray:
    """Minimum-jerk interpolation ``y0 + (g - y0)(10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / duration``.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Times in seconds (clipped to ``[0, duration]``).
    y0, g : ndarray, shape (n_dims,)
        Start and goal.
    duration : float
        Movement time in seconds.

    Returns
    -------
    ndarray, shape (T, n_dims)
    """
    s = np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)[:, None]
    y0 = np.atleast_1d(np.asarray(y0, dtype=float))
    g = np.atleast_1d(np.asarray(g, dtype=float))
    return y0 + (g - y0) * (10 * s**3 - 15 * s**4 + 6 * s**5)


def basis_features(x: np.ndarray, centers: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Normalised, phase-gated basis ``psi_i(x) x / sum_j psi_j(x)``.

    Parameters
    ----------
    x : ndarray, shape (...)
        Phase values in (0, 1].
    centers, widths : ndarray, shape (n_basis,)

    Returns
    -------
    ndarray, shape (..., n_basis)
    """
    x = np.asarray(x, dtype=float)
    psi = np.exp(-widths * (x[..., None] - centers) ** 2)
    return psi * (x[..., None] / np.maximum(psi.sum(axis=-1, keepdims=True), 1e-300))


def reference_profile(
    x: np.ndarray, alpha_x: float, attractor: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Attractor profile ``p`` and its derivatives in ``s`` at phases ``x``.

    The attractor is ``r = y0 + (g - y0) p``, its velocity ``(g - y0) p' / T`` and its
    acceleration ``(g - y0) p'' / T^2``.

    Parameters
    ----------
    x : ndarray, shape (...)
        Phase values.
    alpha_x : float
    attractor : {"goal", "minimum_jerk"}

    Returns
    -------
    p, dp, ddp : ndarray, shape (...)
        ``p = 1`` and zero derivatives for the fixed goal attractor.
    """
    x = np.asarray(x, dtype=float)
    if attractor == "goal":
        return np.ones_like(x), np.zeros_like(x), np.zeros_like(x)
    if attractor != "minimum_jerk":
        raise ValueError(f"attractor must be one of {ATTRACTORS}, got {attractor!r}")
    s = -np.log(np.maximum(x, 1e-300)) / alpha_x
    inside = s < 1.0
    s = np.minimum(s, 1.0)
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    dp = np.where(inside, 30 * s**2 - 60 * s**3 + 30 * s**4, 0.0)
    ddp = np.where(inside, 60 * s - 180 * s**2 + 120 * s**3, 0.0)
    return p, dp, ddp


def amplitude(
    y0: np.ndarray, goal: np.ndarray, a_ref: np.ndarray, fixed: np.ndarray, rule: str, eta: float
) -> np.ndarray:
    """Forcing amplitude per dimension (see the module docstring for the two rules).

    Parameters
    ----------
    y0, goal : ndarray, shape (..., n_dims)
        Start and goal.
    a_ref : ndarray, shape (n_dims,)
        Demonstrated amplitude ``g - y0`` (mean over demonstrations).
    fixed : ndarray of bool, shape (n_dims,)
        Dimensions that use the fixed amplitude 1.
    rule : {"standard", "kroemer"}
    eta : float
        Kroemer's coupling to the goal distance.

    Returns
    -------
    ndarray, shape (..., n_dims)
    """
    diff = np.asarray(goal, dtype=float) - np.asarray(y0, dtype=float)
    if rule == "standard":
        a = diff
    elif rule == "kroemer":
        a = np.sign(a_ref) * ((1.0 - eta) * np.abs(a_ref) + eta * np.abs(diff))
    else:
        raise ValueError(f"amplitude_rule must be one of {AMPLITUDE_RULES}, got {rule!r}")
    return np.where(fixed, 1.0, a)


@lru_cache(maxsize=64)
def transition_matrices(
    alpha_z: float, beta_z: float, time_constant: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of the spring-damper over one step ``dt``.

    With ``e = y - g``, ``[e, z]_{k+1} = A [e, z]_k + b (a f)_k``.

    Returns
    -------
    A : ndarray, shape (2, 2)
    b : ndarray, shape (2,)
    """
    cont = np.zeros((3, 3))
    cont[0, 1] = 1.0 / time_constant
    cont[1, 0] = -alpha_z * beta_z / time_constant
    cont[1, 1] = -alpha_z / time_constant
    cont[1, 2] = 1.0 / time_constant
    disc = expm(cont * dt)
    return disc[:2, :2].copy(), disc[:2, 2].copy()


def dmp_step(
    y: np.ndarray,
    z: np.ndarray,
    x: float | np.ndarray,
    goal: np.ndarray,
    amp: np.ndarray,
    weights: np.ndarray,
    centers: np.ndarray,
    widths: np.ndarray,
    gains: DmpGains,
    time_constant: float,
    dt: float,
    y0: np.ndarray | None = None,
    attractor: str = "goal",
) -> tuple[np.ndarray, np.ndarray, float | np.ndarray, np.ndarray, np.ndarray]:
    """Advance a DMP by one step ``dt`` (pure function; broadcasts over leading batch axes).

    Parameters
    ----------
    y, z : ndarray, shape (..., n_dims)
        Position and scaled velocity ``z = T dy/dt``.
    x : float or ndarray, shape (...)
        Phase.
    goal, amp : ndarray, shape (..., n_dims)
        Goal (may change between steps) and forcing amplitude.
    weights : ndarray, shape (..., n_dims, n_basis)
    centers, widths : ndarray, shape (n_basis,)
    gains : DmpGains
    time_constant : float
        ``T = tau * duration`` in seconds.
    dt : float
        Step in seconds.
    y0 : ndarray, shape (..., n_dims), optional
        Start of the movement (needed by the ``"minimum_jerk"`` attractor).
    attractor : {"goal", "minimum_jerk"}

    Returns
    -------
    y, z, x : the new state.
    yd, ydd : ndarray, shape (..., n_dims)
        Velocity and acceleration at the new state (units of y per s and per s^2).
    """
    A, b = transition_matrices(gains.alpha_z, gains.beta_z, time_constant, dt)
    decay = np.exp(-gains.alpha_x * dt / time_constant)
    x_mid = x * np.sqrt(decay)
    x_new = x * decay
    single = weights.ndim == 2 and np.ndim(x) == 0  # the Drake system's case: plain dot products

    def force(phase: float | np.ndarray) -> np.ndarray:
        phi = basis_features(phase, centers, widths)
        return amp * (weights @ phi if single else np.einsum("...db,...b->...d", weights, phi))

    forcing = force(x_mid)
    moving = attractor == "minimum_jerk"
    if moving:
        if y0 is None:
            raise ValueError("y0 is needed with the minimum_jerk attractor")
        span = goal - y0
        p, dp, _ = reference_profile(x, gains.alpha_x, attractor)
        e = y - goal + span * (1.0 - p)[..., None]  # deviation from the attractor
        zd = z - span * dp[..., None]
    elif attractor != "goal":
        raise ValueError(f"attractor must be one of {ATTRACTORS}, got {attractor!r}")
    else:
        e, zd = y - goal, z
    e_new = A[0, 0] * e + A[0, 1] * zd + b[0] * forcing
    zd_new = A[1, 0] * e + A[1, 1] * zd + b[1] * forcing
    f_new = force(x_new)
    acc = gains.alpha_z * (-gains.beta_z * e_new - zd_new) + f_new
    if moving:
        p, dp, ddp = reference_profile(x_new, gains.alpha_x, attractor)
        y_new = goal - span * (1.0 - p)[..., None] + e_new
        z_new = zd_new + span * dp[..., None]
        acc = acc + span * ddp[..., None]
    else:
        y_new, z_new = goal + e_new, zd_new
    yd = z_new / time_constant
    ydd = acc / time_constant**2
    return y_new, z_new, x_new, yd, ydd


class DMP:
    """A discrete DMP over ``n_dims`` dimensions, learned from one or several demonstrations.

    Parameters
    ----------
    n_dims : int
        Number of trajectory dimensions.
    n_basis : int
        Gaussian basis functions per dimension.
    amplitude_rule : {"standard", "kroemer"}
        How the forcing amplitude follows a new start/goal (module docstring).
    eta : float
        Kroemer's coupling of the amplitude to the goal distance (0.25 in the thesis).
    attractor : {"goal", "minimum_jerk"}
        Fixed goal (Ijspeert 2013) or moving minimum-jerk attractor (module docstring).
    amplitude_tol : float
        Dimensions with a demonstrated ``|g - y0|`` below this fraction of the largest one use a
        fixed amplitude (module docstring).
    width : float
        Basis width relative to the spacing of neighbouring centres.
    regularization : float
        Ridge coefficient, relative to the mean diagonal of the regression's Gram matrix.
    gains : DmpGains, optional
        ``alpha_z``, ``beta_z``, ``alpha_x``.

    Attributes
    ----------
    weights_ : ndarray, shape (n_dims, n_basis)
        Forcing weights (per unit amplitude).
    y0_, goal_ : ndarray, shape (n_dims,)
        Demonstrated start and goal (mean over demonstrations).
    amplitude_ref_ : ndarray, shape (n_dims,)
        Mean demonstrated ``g - y0``.
    fixed_amplitude_ : ndarray of bool, shape (n_dims,)
        Dimensions with a (near) zero demonstrated amplitude, which use ``a = 1``.
    duration_ : float
        Mean demonstration duration in seconds.
    centers_, widths_ : ndarray, shape (n_basis,)
    """

    def __init__(
        self,
        n_dims: int,
        n_basis: int = 30,
        *,
        amplitude_rule: str = "standard",
        eta: float = 0.25,
        attractor: str = "goal",
        amplitude_tol: float = 0.01,
        width: float = 0.75,
        regularization: float = 1e-8,
        gains: DmpGains | None = None,
    ) -> None:
        self.n_dims = n_dims
        self.n_basis = n_basis
        self.amplitude_rule = amplitude_rule
        self.eta = eta
        self.attractor = attractor
        self.amplitude_tol = amplitude_tol
        self.width = width
        self.regularization = regularization
        self.gains = gains

    # ------------------------------------------------------------------ fitting
    def _check_params(self) -> DmpGains:
        if int(self.n_dims) != self.n_dims or self.n_dims < 1:
            raise ValueError(f"n_dims must be a positive integer, got {self.n_dims!r}")
        if int(self.n_basis) != self.n_basis or self.n_basis < 2:
            raise ValueError(f"n_basis must be an integer >= 2, got {self.n_basis!r}")
        if self.amplitude_rule not in AMPLITUDE_RULES:
            raise ValueError(
                f"amplitude_rule must be one of {AMPLITUDE_RULES}, got {self.amplitude_rule!r}"
            )
        if self.attractor not in ATTRACTORS:
            raise ValueError(f"attractor must be one of {ATTRACTORS}, got {self.attractor!r}")
        if not 0.0 <= self.eta <= 1.0:
            raise ValueError(f"eta must be in [0, 1], got {self.eta!r}")
        check_positive(self.width, "width")
        check_positive(self.amplitude_tol, "amplitude_tol", allow_zero=True)
        check_positive(self.regularization, "regularization", allow_zero=True)
        return self.gains if self.gains is not None else DmpGains()

    def _make_basis(self, gains: DmpGains) -> tuple[np.ndarray, np.ndarray]:
        centers = np.exp(-gains.alpha_x * np.linspace(0.0, 1.0, self.n_basis))
        spacing = np.abs(np.diff(centers))
        spacing = np.append(spacing, spacing[-1])
        return centers, 1.0 / (self.width * spacing) ** 2

    def _check_demo(self, t: object, Y: object, k: int | None) -> tuple[np.ndarray, np.ndarray]:
        suffix = "" if k is None else f"[{k}]"
        t = check_array(t, f"t{suffix}", shape=(None,))
        Y = check_array(Y, f"Y{suffix}", shape=(len(t), self.n_dims))
        if len(t) < self.n_basis:
            raise ValueError(
                f"Y{suffix} needs at least n_basis = {self.n_basis} samples, got {len(t)}"
            )
        if np.any(np.diff(t) <= 0):
            raise ValueError(f"t{suffix} must be strictly increasing")
        return t, Y

    def fit(self, t: object, Y: object) -> DMP:
        """Learn the forcing weights from demonstrations by ridge regression.

        Parameters
        ----------
        t : ndarray, shape (T,), or a list of such arrays
            Sample times in seconds (strictly increasing), one array per demonstration.
        Y : ndarray, shape (T, n_dims), or a list of such arrays
            Demonstrated positions. Velocities and accelerations are taken by second-order
            finite differences, so sample finely (>= 100 samples per demonstration).

        Returns
        -------
        DMP
            ``self``.
        """
        gains = self._check_params()
        if isinstance(t, list | tuple):
            if not isinstance(Y, list | tuple) or len(Y) != len(t):
                raise ValueError("Y must be a list with one (T, n_dims) array per entry of t")
            pairs = enumerate(zip(t, Y, strict=True))
            demos = [self._check_demo(ti, Yi, k) for k, (ti, Yi) in pairs]
            if not demos:
                raise ValueError("t must hold at least one demonstration")
        else:
            demos = [self._check_demo(t, Y, None)]

        centers, widths = self._make_basis(gains)
        y0s = np.array([Yi[0] for _, Yi in demos])
        goals = np.array([Yi[-1] for _, Yi in demos])
        a_ref = np.mean(goals - y0s, axis=0)
        spans = np.max([np.ptp(Yi, axis=0) for _, Yi in demos], axis=0)
        fixed = (np.abs(a_ref) <= _DEGENERATE_RATIO * np.maximum(spans, 1e-12)) | (
            np.abs(a_ref) < self.amplitude_tol * np.max(np.abs(a_ref))
        )

        features, targets = [], []
        for (ti, Yi), y0, g in zip(demos, y0s, goals, strict=True):
            T = ti[-1] - ti[0]
            Yd = np.gradient(Yi, ti, axis=0, edge_order=2)
            Ydd = np.gradient(Yd, ti, axis=0, edge_order=2)
            x = np.exp(-gains.alpha_x * (ti - ti[0]) / T)
            p, dp, ddp = reference_profile(x, gains.alpha_x, self.attractor)
            ref = y0 + (g - y0) * p[:, None]
            ref_d = (g - y0) * dp[:, None] / T
            ref_dd = (g - y0) * ddp[:, None] / T**2
            force = T**2 * (Ydd - ref_dd) - gains.alpha_z * (
                gains.beta_z * (ref - Yi) - T * (Yd - ref_d)
            )
            amp = amplitude(y0, g, a_ref, fixed, self.amplitude_rule, self.eta)
            if np.any(np.abs(amp) < 1e-12):
                raise ValueError("a demonstration has a zero forcing amplitude; check Y")
            features.append(basis_features(x, centers, widths))
            targets.append(force / amp)
        Phi = np.concatenate(features)
        F = np.concatenate(targets)
        gram = Phi.T @ Phi
        ridge = self.regularization * np.trace(gram) / self.n_basis
        self.weights_ = np.linalg.solve(gram + ridge * np.eye(self.n_basis), Phi.T @ F).T
        self.centers_, self.widths_ = centers, widths
        self.gains_ = gains
        self.y0_ = y0s.mean(axis=0)
        self.goal_ = goals.mean(axis=0)
        self.amplitude_ref_ = a_ref
        self.fixed_amplitude_ = fixed
        self.duration_ = float(np.mean([ti[-1] - ti[0] for ti, _ in demos]))
        return self

    # ------------------------------------------------------------------ weights
    def _check_fitted(self) -> None:
        if not hasattr(self, "weights_"):
            raise ValueError("this DMP is not fitted yet: call fit(t, Y) first")

    def get_weights(self) -> np.ndarray:
        """Forcing weights as a flat vector of shape (n_dims * n_basis,) (dimension-major)."""
        self._check_fitted()
        return self.weights_.ravel().copy()

    def set_weights(self, w: object) -> DMP:
        """Set the forcing weights from a flat vector of shape (n_dims * n_basis,)."""
        self._check_fitted()
        w = check_array(w, "w", shape=(self.n_dims * self.n_basis,))
        self.weights_ = w.reshape(self.n_dims, self.n_basis).copy()
        return self

    # ----------------------------------------------------------------- rollouts
    def amplitude(self, y0: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Forcing amplitude for start ``y0`` and ``goal`` (each shape (..., n_dims))."""
        self._check_fitted()
        return amplitude(
            y0, goal, self.amplitude_ref_, self.fixed_amplitude_, self.amplitude_rule, self.eta
        )

    def _point(self, value: object, name: str, default: np.ndarray, batch: bool) -> np.ndarray:
        if value is None:
            return default
        shapes = ((self.n_dims,), (None, self.n_dims)) if batch else ((self.n_dims,),)
        arr = check_array(value, name, ndim=(1, 2) if batch else 1)
        if arr.shape[-1] != self.n_dims or (arr.ndim == 2 and not batch):
            expected = " or ".join(str(s).replace("None", "B") for s in shapes)
            raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")
        return arr

    def step(
        self,
        y: np.ndarray,
        z: np.ndarray,
        x: float,
        goal: np.ndarray,
        amp: np.ndarray,
        dt: float,
        tau: float = 1.0,
        y0: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray]:
        """One integration step with this DMP's weights (see :func:`dmp_step`)."""
        return dmp_step(
            y, z, x, goal, amp, self.weights_, self.centers_, self.widths_,
            self.gains_, tau * self.duration_, dt, y0, self.attractor,
        )  # fmt: skip

    def rollout(
        self,
        duration: float | None = None,
        dt: float = 0.01,
        y0: object = None,
        goal: object = None,
        tau: float = 1.0,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Integrate one trajectory from rest at ``y0`` towards ``goal``.

        Parameters
        ----------
        duration : float, optional
            Integration time in seconds (default ``tau * duration_``).
        dt : float
            Step in seconds.
        y0, goal : ndarray, shape (n_dims,), optional
            Start and goal (default: the demonstrated ones).
        tau : float
            Temporal scaling (2 = twice as slow).

        Returns
        -------
        t : ndarray, shape (T,)
        Y, Yd, Ydd : ndarray, shape (T, n_dims)
        """
        t, Y, Yd, Ydd = self.rollout_batch(duration, dt, y0=y0, goal=goal, tau=tau)
        return t, Y[0], Yd[0], Ydd[0]

    def rollout_batch(
        self,
        duration: float | None = None,
        dt: float = 0.01,
        y0: object = None,
        goal: object = None,
        weights: object = None,
        tau: float = 1.0,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Integrate B trajectories at once (vectorised over starts, goals and weight vectors).

        Parameters
        ----------
        duration : float, optional
            Integration time in seconds (default ``tau * duration_``).
        dt : float
            Step in seconds.
        y0, goal : ndarray, shape (n_dims,) or (B, n_dims), optional
        weights : ndarray, shape (n_dims * n_basis,) or (B, n_dims * n_basis), optional
            Flat weight vectors (default: the fitted weights).
        tau : float
            Temporal scaling.

        Returns
        -------
        t : ndarray, shape (T,)
            ``T = round(duration / dt) + 1`` sample times from 0.
        Y, Yd, Ydd : ndarray, shape (B, T, n_dims)
        """
        self._check_fitted()
        tau = float(check_positive(tau, "tau"))
        dt = float(check_positive(dt, "dt"))
        duration = tau * self.duration_ if duration is None else float(
            check_positive(duration, "duration", allow_zero=True)
        )
        y0 = np.atleast_2d(self._point(y0, "y0", self.y0_, True))
        goal = np.atleast_2d(self._point(goal, "goal", self.goal_, True))
        n_w = self.n_dims * self.n_basis
        if weights is None:
            W = self.weights_[None]
        else:
            W = check_array(weights, "weights", ndim=(1, 2))
            if W.shape[-1] != n_w:
                raise ValueError(f"weights must have shape ({n_w},) or (B, {n_w}), got {W.shape}")
            W = W.reshape(-1, self.n_dims, self.n_basis)
        sizes = {len(a) for a in (y0, goal, W)} - {1}
        if len(sizes) > 1:
            raise ValueError(f"y0, goal and weights have different batch sizes {sorted(sizes)}")
        B = sizes.pop() if sizes else 1
        y0 = np.broadcast_to(y0, (B, self.n_dims))
        goal = np.broadcast_to(goal, (B, self.n_dims))
        return _integrate(self, duration, dt, y0, goal, W, tau * self.duration_)

    # -------------------------------------------------------------- persistence
    def save(self, path: str | Path) -> Path:
        """Write the fitted DMP to ``path`` (npz + JSON, see :mod:`models.persistence`)."""
        self._check_fitted()
        g = self.gains_
        return save_model(
            path, "DMP", 1,
            {
                "weights": self.weights_, "y0": self.y0_, "goal": self.goal_,
                "amplitude_ref": self.amplitude_ref_, "fixed_amplitude": self.fixed_amplitude_,
            },
            {
                "n_dims": self.n_dims, "n_basis": self.n_basis,
                "amplitude_rule": self.amplitude_rule, "eta": self.eta, "width": self.width,
                "attractor": self.attractor, "amplitude_tol": self.amplitude_tol,
                "regularization": self.regularization, "duration": self.duration_,
                "alpha_z": g.alpha_z, "beta_z": g.beta_z, "alpha_x": g.alpha_x,
            },
        )  # fmt: skip

    @classmethod
    def load(cls, path: str | Path) -> DMP:
        """Read a DMP written by :meth:`save`."""
        arrays, meta = load_model(path, "DMP", 1)
        gains = DmpGains(meta["alpha_z"], meta["beta_z"], meta["alpha_x"])
        dmp = cls(
            meta["n_dims"], meta["n_basis"], amplitude_rule=meta["amplitude_rule"],
            eta=meta["eta"], attractor=meta["attractor"], amplitude_tol=meta["amplitude_tol"],
            width=meta["width"],
            regularization=meta["regularization"], gains=gains,
        )  # fmt: skip
        dmp.gains_ = dmp._check_params()
        dmp.centers_, dmp.widths_ = dmp._make_basis(gains)
        dmp.weights_ = arrays["weights"]
        dmp.y0_, dmp.goal_ = arrays["y0"], arrays["goal"]
        dmp.amplitude_ref_ = arrays["amplitude_ref"]
        dmp.fixed_amplitude_ = arrays["fixed_amplitude"].astype(bool)
        dmp.duration_ = float(meta["duration"])
        return dmp


def _integrate(
    dmp: DMP,
    duration: float,
    dt: float,
    y0: np.ndarray,
    goal: np.ndarray,
    W: np.ndarray,
    time_constant: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Batch integration; the phase-dependent forcing is precomputed by one matrix product.

    Arrays are filled time-major, (T, B, n_dims), so that each step writes contiguous memory;
    the returned arrays are (B, T, n_dims) views of them.
    """
    gains = dmp.gains_
    n_steps = int(round(duration / dt))
    B, d = y0.shape
    A, b = transition_matrices(gains.alpha_z, gains.beta_z, time_constant, dt)
    decay = np.exp(-gains.alpha_x * dt / time_constant)
    x = decay ** np.arange(n_steps + 1)
    phi_mid = basis_features(x[:-1] * np.sqrt(decay), dmp.centers_, dmp.widths_)
    phi_now = basis_features(x, dmp.centers_, dmp.widths_)
    amp = dmp.amplitude(y0, goal)  # (B, d)
    shared = len(W) == 1
    if shared:  # forcing per unit amplitude, (T, d): scaled by amp inside the loop
        f_mid = phi_mid @ W[0].T
        f_now = phi_now @ W[0].T
    else:  # (T, B, d) by one batched product
        f_mid = np.einsum("kb,ndb->knd", phi_mid, W, optimize=True) * amp
        f_now = np.einsum("kb,ndb->knd", phi_now, W, optimize=True) * amp
    inv_t = 1.0 / time_constant
    c_e = -gains.alpha_z * gains.beta_z * inv_t**2
    c_z = -gains.alpha_z * inv_t**2
    c_f = inv_t**2
    # deviation d = y - r from the attractor r (r = g for the fixed goal), d(0) = y0 - r(0)
    p, dp, ddp = reference_profile(x, gains.alpha_x, dmp.attractor)
    moving = dmp.attractor != "goal"
    E = np.empty((n_steps + 1, B, d))
    Zd = np.empty((n_steps + 1, B, d))
    Ydd = np.empty((n_steps + 1, B, d))
    e = (y0 - goal) * p[0]
    z = np.zeros((B, d)) - (goal - y0) * dp[0]
    a00, a01, a10, a11, b0, b1 = A[0, 0], A[0, 1], A[1, 0], A[1, 1], b[0], b[1]
    E[0] = e
    Zd[0] = z
    Ydd[0] = c_e * e + c_z * z + c_f * (amp * f_now[0] if shared else f_now[0])
    for k in range(n_steps):
        fk = amp * f_mid[k] if shared else f_mid[k]
        e, z = a00 * e + a01 * z + b0 * fk, a10 * e + a11 * z + b1 * fk
        E[k + 1] = e
        Zd[k + 1] = z
        fn = amp * f_now[k + 1] if shared else f_now[k + 1]
        Ydd[k + 1] = c_e * e + c_z * z + c_f * fn
    span = goal - y0
    E += goal
    Zd *= inv_t
    if moving:
        E -= span * (1.0 - p)[:, None, None]
        Zd += span * (dp * inv_t)[:, None, None]
        Ydd += span * (ddp * inv_t**2)[:, None, None]
    t = np.arange(n_steps + 1) * dt
    return t, E.transpose(1, 0, 2), Zd.transpose(1, 0, 2), Ydd.transpose(1, 0, 2)
