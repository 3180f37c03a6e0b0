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
:meth:`DMP.rollout_batch` integrates many start states / goals / weight vectors at once. The
pure functions live in :mod:`models.dmp` and are re-exported here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models.dmp._core import (
    AMPLITUDE_RULES,
    ATTRACTORS,
    DmpGains,
    amplitude,
    basis_features,
    check_demonstration,
    dmp_step,
    integrate_batch,
    make_basis,
    reference_profile,
    ridge_weights,
)
from models.persistence import load_model, save_model
from models.validation import check_array, check_positive

__all__ = ["DMP"]

_DEGENERATE_RATIO = 1e-3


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
        return make_basis(self.n_basis, self.width, gains.alpha_x)

    def _check_demo(self, t: object, Y: object, k: int | None) -> tuple[np.ndarray, np.ndarray]:
        suffix = "" if k is None else f"[{k}]"
        return check_demonstration(t, Y, self.n_dims, self.n_basis, f"t{suffix}", f"Y{suffix}")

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
        self.weights_ = ridge_weights(
            np.concatenate(features), np.concatenate(targets), self.regularization
        )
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
        derivatives: bool = True,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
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
        derivatives : bool
            Also compute ``Yd`` and ``Ydd`` (False: positions only, faster; they are None).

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
        return integrate_batch(
            duration, dt, y0, goal, W, self.amplitude(y0, goal), self.centers_, self.widths_,
            self.gains_, tau * self.duration_, self.attractor, derivatives,
        )  # fmt: skip

    # -------------------------------------------------------------- persistence
    def to_arrays(self) -> tuple[dict[str, np.ndarray], dict]:
        """The fitted state as arrays plus JSON-serialisable metadata (for :meth:`save`)."""
        self._check_fitted()
        g = self.gains_
        arrays = {
            "weights": self.weights_, "y0": self.y0_, "goal": self.goal_,
            "amplitude_ref": self.amplitude_ref_, "fixed_amplitude": self.fixed_amplitude_,
        }  # fmt: skip
        meta = {
            "n_dims": self.n_dims, "n_basis": self.n_basis,
            "amplitude_rule": self.amplitude_rule, "eta": self.eta, "width": self.width,
            "attractor": self.attractor, "amplitude_tol": self.amplitude_tol,
            "regularization": self.regularization, "duration": self.duration_,
            "alpha_z": g.alpha_z, "beta_z": g.beta_z, "alpha_x": g.alpha_x,
        }  # fmt: skip
        return arrays, meta

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], meta: dict) -> DMP:
        """Inverse of :meth:`to_arrays`."""
        gains = DmpGains(meta["alpha_z"], meta["beta_z"], meta["alpha_x"])
        dmp = cls(
            meta["n_dims"], meta["n_basis"], amplitude_rule=meta["amplitude_rule"],
            eta=meta["eta"], attractor=meta["attractor"], amplitude_tol=meta["amplitude_tol"],
            width=meta["width"], regularization=meta["regularization"], gains=gains,
        )  # fmt: skip
        dmp.gains_ = dmp._check_params()
        dmp.centers_, dmp.widths_ = dmp._make_basis(gains)
        dmp.weights_ = np.asarray(arrays["weights"], dtype=float)
        dmp.y0_, dmp.goal_ = np.asarray(arrays["y0"]), np.asarray(arrays["goal"])
        dmp.amplitude_ref_ = np.asarray(arrays["amplitude_ref"])
        dmp.fixed_amplitude_ = np.asarray(arrays["fixed_amplitude"]).astype(bool)
        dmp.duration_ = float(meta["duration"])
        return dmp

    def save(self, path: str | Path) -> Path:
        """Write the fitted DMP to ``path`` (npz + JSON, see :mod:`models.persistence`)."""
        arrays, meta = self.to_arrays()
        return save_model(path, "DMP", 1, arrays, meta)

    @classmethod
    def load(cls, path: str | Path) -> DMP:
        """Read a DMP written by :meth:`save`."""
        return cls.from_arrays(*load_model(path, "DMP", 1))
