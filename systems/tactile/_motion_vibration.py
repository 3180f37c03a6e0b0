"""The robot's own vibration at the tactile sensor, tied to the arm's motion, in the loop.

A real arm's motors and gears vibrate at frequencies set by its joint speeds: per joint a
torque-ripple hum whose instantaneous frequency is ``hz_per_rad_s * |qdot_j|`` (with harmonics),
plus broadband joint noise whose level grows with the joint speeds. :class:`MotionVibration`
computes that vibration from the arm's measured joint velocities at every sensor sample and passes
it through the same linear sensor chain as the pin force (:func:`discrete_sensor_matrix`), so its
``robot.signal`` / ``robot.window`` outputs can be *added* to the sensor's ``vibration.signal`` /
``vibration.window``: the sensor is linear, so the sum is what the sensor would give with the
vibration at its input. It is the in-loop twin of the offline model the tactile data set adds to
its strokes (``diagrams.tactile.robot_vibration``):

``u_i = hum_amplitude * sum_k a_k sum_j fade_j sin((k+1) phi_ij + psi_kj)
+ noise_amplitude * (sum_j |qdot_ij|) w_i``,

``phi_ij = phi_0j + 2 pi sum_{l <= i} hz_per_rad_s |qdot_lj| T``, ``fade_j = min(|qdot_j| /
fade_speed, 1)``, ``w_i`` white (unit variance, seeded). The logged output lags the input by one
sample, as the sensor's does.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from models.validation import check_array, check_positive
from systems.tactile._vibration_sensor import (
    SensorParameters,
    discrete_sensor_matrix,
    push_window_sample,
    sensor_step,
    unrolled_window,
)

__all__ = ["MotionVibration"]


class MotionVibration(LeafSystem):
    """Motion-tied robot hum + joint noise through the tactile sensor chain (module docstring).

    Parameters
    ----------
    n_joints : int
        Size of the ``arm.velocity`` input (rad/s).
    rate_hz : float
        Sensor rate (Hz); one update per sample at offset 0 (as the sensor's).
    window_seconds : float
        Length of ``robot.window`` (s), the sensor's window length.
    hz_per_rad_s : float
        Hum cycles per radian of joint travel.
    harmonics : sequence of float
        Relative amplitudes ``a_k`` of the fundamental and its harmonics.
    start_phases : array_like, shape (n_joints,)
        ``phi_0j`` (rad).
    harmonic_phases : array_like, shape (n_harmonics, n_joints)
        ``psi_kj`` (rad).
    hum_amplitude, noise_amplitude : float
        Force-equivalent scales (N) of the hum and of the joint noise (>= 0).
    seed : int
        Seed of the white sequence ``w``.
    fade_speed : float
        Joint speed (rad/s) above which a joint's hum has its full amplitude.
    params : SensorParameters, optional
        The sensor chain (default: the sensor's defaults).
    oversample : int
        Filter sub-steps per sample (as the sensor's).
    max_samples : int
        Length of the white sequence (samples; longer runs raise).

    Ports
    -----
    Input ``arm.velocity`` (n_joints). Outputs ``robot.signal`` (1) and ``robot.window``
    (``window_size`` samples, oldest first), read from the discrete state.

    Examples
    --------
    >>> import numpy as np
    >>> from pydrake.systems.analysis import Simulator
    >>> from pydrake.systems.framework import DiagramBuilder
    >>> from pydrake.systems.primitives import ConstantVectorSource
    >>> from systems.tactile import MotionVibration
    >>> builder = DiagramBuilder()
    >>> vib = builder.AddSystem(MotionVibration(
    ...     2, 5000.0, 0.01, 380.0, (1.0,), np.zeros(2), np.zeros((1, 2)), 0.1, 0.0, seed=0))
    >>> speed = builder.AddSystem(ConstantVectorSource([0.3, 0.0]))
    >>> builder.Connect(speed.get_output_port(), vib.GetInputPort("arm.velocity"))
    >>> simulator = Simulator(builder.Build())
    >>> _ = simulator.AdvanceTo(0.2)
    >>> w = vib.GetOutputPort("robot.window").Eval(vib.GetMyContextFromRoot(
    ...     simulator.get_context()))
    >>> w.shape, bool(0.05 < np.std(w) < 0.2)  # a 114 Hz hum of 0.1 N through the sensor
    ((50,), True)
    """

    def __init__(self, n_joints: int, rate_hz: float, window_seconds: float,
                 hz_per_rad_s: float, harmonics, start_phases, harmonic_phases,
                 hum_amplitude: float, noise_amplitude: float, seed: int = 0,
                 fade_speed: float = 0.05, params: SensorParameters | None = None,
                 oversample: int = 4, max_samples: int = 1 << 16):
        super().__init__()
        if int(n_joints) != n_joints or n_joints < 1:
            raise ValueError(f"n_joints must be an integer >= 1, got {n_joints!r}")
        self._J = int(n_joints)
        self._period = 1.0 / float(check_positive(rate_hz, "rate_hz"))
        self._window = int(round(float(check_positive(window_seconds, "window_seconds"))
                                 * rate_hz))
        if self._window < 1:
            raise ValueError("window_seconds * rate_hz must give at least one sample")
        self._k = float(check_positive(hz_per_rad_s, "hz_per_rad_s"))
        self._a = check_array(harmonics, "harmonics", ndim=1)
        phi0 = check_array(start_phases, "start_phases", shape=(self._J,))
        self._psi = check_array(harmonic_phases, "harmonic_phases",
                                shape=(len(self._a), self._J))
        self._hum = float(check_positive(hum_amplitude, "hum_amplitude", allow_zero=True))
        self._noise = float(check_positive(noise_amplitude, "noise_amplitude", allow_zero=True))
        self._fade = float(check_positive(fade_speed, "fade_speed"))
        self._white = np.random.default_rng(int(seed)).standard_normal(int(max_samples))
        self._M = discrete_sensor_matrix(params or SensorParameters(), self._period, oversample)
        self._nx = self._M.shape[0] - 1
        n, N = self._nx, self._window
        self._i_phi = 0
        self._i_x = self._J
        self._i_buf = self._J + n
        self._i_idx = self._i_buf + N
        self._i_count = self._i_idx + 1
        self._i_y = self._i_idx + 2
        x0 = np.zeros(self._i_y + 1)
        x0[: self._J] = phi0
        self._state = self.DeclareDiscreteState(x0)
        self._qdot = self.DeclareVectorInputPort("arm.velocity", self._J)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort("robot.signal", 1, self._calc_signal,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("robot.window", N, self._calc_window,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.set_name("robot_vibration")

    @property
    def window_size(self) -> int:
        """Samples in ``robot.window``."""
        return self._window

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        s = context.get_discrete_state(self._state).get_value()
        new = s.copy()
        count = int(s[self._i_count])
        if count >= len(self._white):
            raise RuntimeError(f"MotionVibration ran past max_samples ({len(self._white)})")
        speed = np.abs(self._qdot.Eval(context))
        phi = s[: self._J] + 2 * np.pi * self._k * speed * self._period
        fade = np.minimum(speed / self._fade, 1.0)
        hum = sum(a * float(fade @ np.sin((k + 1) * phi + self._psi[k]))
                  for k, a in enumerate(self._a))
        u = self._hum * hum + self._noise * float(speed.sum()) * self._white[count]
        new[: self._J] = phi
        new[self._i_x: self._i_x + self._nx], y = sensor_step(
            self._M, s[self._i_x: self._i_x + self._nx], u)
        push_window_sample(new, y, self._i_buf, self._i_idx, self._i_count, self._i_y,
                           self._window)
        discrete_state.set_value(self._state, new)

    def _calc_signal(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._state).GetAtIndex(self._i_y))

    def _calc_window(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(unrolled_window(context.get_discrete_state(self._state).get_value(),
                                             self._i_buf, self._i_idx, self._window))
