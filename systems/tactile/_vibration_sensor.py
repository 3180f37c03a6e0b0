"""The dynamic tactile sensor of [1]_: a compliant pin on a microphone membrane.

The real sensor (Kroemer's PA-10 setup) is a compliant plastic pin whose tip strokes the surface;
its vibrations reach the membrane of a capacitor microphone sampled at 44.1 kHz (an FA-II-like
afferent: no DC, no localisation). Here the simulated contact force on the pin goes through a linear
sensor model, discretised once with the bilinear (Tustin) transform, each resonance pre-warped so it
stays at its frequency, so that each sample is one small matmul:

``u = a . F_pin (+ robot vibrations)`` -> pin -> membrane -> coupling high-pass -> ``gain`` ->
``+ sensor noise`` -> ``y``.

Stages (continuous time; default parameters in :class:`SensorParameters`, with justification):

- **Pin / stalk** (second-order resonator, unity DC gain from the tip force to the force at its
  root):
  ``w_p^2 / (s^2 + 2 z_p w_p s + w_p^2)``. A 2 cm nylon stalk of 2 mm diameter (E ~ 2.5 GPa,
  rho ~ 1100 kg/m^3) has its first cantilever bending mode at
  ``f = (1.875^2 / 2 pi) sqrt(E I / (rho A L^4)) ~ 1.0 kHz``; polymer loss factors eta ~ 0.1 give
  ``z_p = eta / 2 = 0.05``.
- **Membrane** (second-order resonance, flat below it, as a condenser microphone's displacement
  response is): ``w_m^2 / (s^2 + 2 z_m w_m s + w_m^2)``. Small capsules resonate at 10-20 kHz
  unloaded; the pin's added mass (~0.1 g on a ~0.05 g diaphragm) brings it down to a few kHz:
  ``f_m = 3 kHz``, with air-film damping ``z_m = 0.3``.
- **Coupling high-pass** (first order, the microphone's bias/pre-amplifier RC; microphones pass no
  DC): ``s / (s + w_h)``, ``f_h = 20 Hz``. Together with the membrane this is the band-pass
  20 Hz - 3 kHz of the sensor.
- ``gain`` (V/N, default 1: the signal is in newton-equivalents at the pin tip) and optional white
  sensor noise (``noise_std``, in output units).

The sensing axis ``a`` (world frame; default ``+z``, a vertical pin pressed on a horizontal surface,
whose membrane senses axial load) projects the 3-D contact force; ``axis=None`` uses ``|F|``.

**Robot vibrations** (:class:`RobotNoise`): a motor hum at a fundamental plus harmonics and
broadband noise, as a force-equivalent added to ``u`` (they reach the sensor through the arm, so
they pass the same pin/membrane/high-pass chain), plus an optional ``robot.vibration`` input port
for a vibration signal computed elsewhere (e.g. from joint accelerations). All noise is
deterministic given ``seed``: white sequences are tables drawn once from a seeded
``numpy.random.Generator`` at construction and read by the sample counter held in the Context.

At update rates below twice a resonance (e.g. 1 kHz in ``bimanual_box``) the bilinear map compresses
that resonance towards Nyquist: stable and alias-free, which is what sensing making/breaking contact
needs. ``oversample`` (default 4) runs the filter at ``oversample x`` the update rate with the
input held (free at run time: the sub-steps are folded into one matrix at construction), which
keeps the response near the membrane resonance close to the continuous model times the input
hold's ``sinc(f T)``, where a single Tustin step per sample would compress it.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Section 6.4.1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem
from scipy.signal import cont2discrete

from models.validation import check_array, check_positive

__all__ = [
    "RobotNoise",
    "SensorParameters",
    "VibrationSensor",
    "discrete_sensor_matrix",
    "frequency_response",
    "hum_phases",
    "robot_hum",
    "sensor_state_space",
    "simulate_sensor",
]

_NOISE_TABLE_SIZE = 1 << 16


@dataclass(frozen=True)
class SensorParameters:
    """Physical parameters of the pin + microphone model (see the module docstring).

    Attributes
    ----------
    pin_frequency_hz, pin_damping : float
        First bending resonance of the stalk (Hz) and its damping ratio.
    membrane_frequency_hz, membrane_damping : float
        Pin-loaded membrane resonance (Hz) and damping ratio.
    highpass_hz : float
        Corner of the first-order coupling high-pass (Hz).
    gain : float
        Output units per newton at the pin tip (V/N).
    noise_std : float
        Standard deviation of the additive white sensor noise, output units (0: none).
    """

    pin_frequency_hz: float = 1000.0
    pin_damping: float = 0.05
    membrane_frequency_hz: float = 3000.0
    membrane_damping: float = 0.3
    highpass_hz: float = 20.0
    gain: float = 1.0
    noise_std: float = 0.0

    def __post_init__(self):
        for name in ("pin_frequency_hz", "pin_damping", "membrane_frequency_hz",
                     "membrane_damping", "highpass_hz", "gain"):
            check_positive(getattr(self, name), name)
        check_positive(self.noise_std, "noise_std", allow_zero=True)


@dataclass(frozen=True)
class RobotNoise:
    """The robot's own vibrations reaching the pin, as a force-equivalent (N).

    Attributes
    ----------
    hum_fundamental_hz : float
        Motor / gear-mesh hum fundamental (Hz), e.g. 50-200 Hz.
    hum_amplitudes : tuple of float
        Amplitude (N) of the fundamental and each harmonic (``k``-th entry: ``k+1`` times the
        fundamental); phases are drawn from ``seed``.
    broadband_std : float
        Standard deviation (N) of white broadband vibration at the sensor's input.
    seed : int
        Seed of the phases and of the white-noise tables.
    """

    hum_fundamental_hz: float = 120.0
    hum_amplitudes: tuple[float, ...] = (0.02, 0.01, 0.005)
    broadband_std: float = 0.005
    seed: int = 0

    def __post_init__(self):
        check_positive(self.hum_fundamental_hz, "hum_fundamental_hz")
        check_positive(np.asarray(self.hum_amplitudes, float), "hum_amplitudes", allow_zero=True)
        check_positive(self.broadband_std, "broadband_std", allow_zero=True)


# --------------------------------------------------------------------------- pure numerical core
def _prewarp(w: float, period: float | None) -> float:
    """Tustin pre-warping ``(2/T) tan(w T/2)`` for frequencies below 0.4 x the sample rate."""
    if period is None or w * period / (2 * np.pi) >= 0.4:
        return w
    return 2.0 / period * np.tan(w * period / 2.0)


def sensor_state_space(
    params: SensorParameters, prewarp_period: float | None = None
) -> tuple[np.ndarray, ...]:
    """Continuous-time state space ``(A, B, C, D)`` of pin -> membrane -> high-pass -> gain.

    States: pin root force and its rate, membrane deflection (force units) and its rate, high-pass
    state. Input: force at the pin tip (N). Output: the sensor signal (``gain`` units). With
    ``prewarp_period`` each corner / resonance frequency below 0.4 x the sample rate is pre-warped
    for a bilinear discretisation at that period (so it maps to its true frequency).
    """
    wp = _prewarp(2 * np.pi * params.pin_frequency_hz, prewarp_period)
    wm = _prewarp(2 * np.pi * params.membrane_frequency_hz, prewarp_period)
    wh = _prewarp(2 * np.pi * params.highpass_hz, prewarp_period)
    zp, zm = params.pin_damping, params.membrane_damping
    A = np.zeros((5, 5))
    B = np.zeros((5, 1))
    # pin: x0'' = wp^2 (u - x0) - 2 zp wp x0'
    A[0, 1] = 1.0
    A[1, 0] = -(wp**2)
    A[1, 1] = -2 * zp * wp
    B[1, 0] = wp**2
    # membrane driven by the pin root force x0
    A[2, 3] = 1.0
    A[3, 2] = -(wm**2)
    A[3, 3] = -2 * zm * wm
    A[3, 0] = wm**2
    # high-pass s / (s + wh) of the membrane deflection x2: x4' = -wh x4 + x2, y = x2 - wh x4
    A[4, 4] = -wh
    A[4, 2] = 1.0
    C = np.zeros((1, 5))
    C[0, 2] = params.gain
    C[0, 4] = -wh * params.gain
    D = np.zeros((1, 1))
    return A, B, C, D


def frequency_response(params: SensorParameters, freqs_hz: object) -> np.ndarray:
    """Continuous-model response ``C (j w I - A)^-1 B + D`` at ``freqs_hz`` (Hz), shape (n,)."""
    f = check_array(freqs_hz, "freqs_hz", ndim=1)
    A, B, C, D = sensor_state_space(params)
    eye = np.eye(A.shape[0])
    return np.array(
        [(C @ np.linalg.solve(2j * np.pi * fi * eye - A, B) + D)[0, 0] for fi in f]
    )


def discrete_sensor_matrix(
    params: SensorParameters, period: float, oversample: int = 4
) -> np.ndarray:
    """Tustin-discretised sensor as one matrix ``M`` with ``[x+; y] = M [x; u]``.

    Parameters
    ----------
    params : SensorParameters
        Sensor model.
    period : float
        Sample period (s).
    oversample : int
        Internal sub-steps per sample (input held constant over the period).

    Returns
    -------
    ndarray, shape (6, 6)
        ``[[Ad^k, sum_i Ad^i Bd], [C, D]]`` for ``k = oversample`` sub-steps; ``y`` is the output
        at the start of the sample (before the state advances).
    """
    check_positive(period, "period")
    if int(oversample) != oversample or oversample < 1:
        raise ValueError(f"oversample must be an integer >= 1, got {oversample!r}")
    dt = period / oversample
    A, B, C, D = sensor_state_space(params, prewarp_period=dt)
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), dt, method="bilinear")
    Ak = np.eye(A.shape[0])
    Bk = np.zeros_like(Bd)
    for _ in range(int(oversample)):
        Bk = Ad @ Bk + Bd
        Ak = Ad @ Ak
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = Ak
    M[:n, n:] = Bk
    M[n:, :n] = Cd
    M[n:, n:] = Dd
    return M


def hum_phases(noise: RobotNoise) -> np.ndarray:
    """The harmonics' phases (rad), drawn from ``noise.seed``."""
    return np.random.default_rng([noise.seed, 120]).uniform(
        0, 2 * np.pi, size=len(noise.hum_amplitudes)
    )


def robot_hum(t: object, noise: RobotNoise) -> np.ndarray:
    """Motor hum (N) at times ``t`` (s): ``sum_k a_k sin(2 pi (k+1) f0 t + phi_k)``, any shape."""
    t = np.asarray(t, dtype=float)
    amps = np.asarray(noise.hum_amplitudes, dtype=float)
    if amps.size == 0:
        return np.zeros_like(t)
    k = np.arange(1, amps.size + 1)
    arg = 2 * np.pi * noise.hum_fundamental_hz * t[..., None] * k + hum_phases(noise)
    return np.sin(arg) @ amps


def _noise_tables(noise: RobotNoise | None, params: SensorParameters) -> np.ndarray:
    """Two white tables (robot broadband force, sensor noise), scaled, shape (2, table size)."""
    seed = 0 if noise is None else noise.seed
    rng = np.random.default_rng([seed, 6041])
    table = rng.standard_normal((2, _NOISE_TABLE_SIZE))
    table[0] *= 0.0 if noise is None else noise.broadband_std
    table[1] *= params.noise_std
    return table


def sensor_step(M: np.ndarray, x: np.ndarray, u: float) -> tuple[np.ndarray, float]:
    """One sample of the discrete sensor: ``[x'; y] = M [x; u]``.

    Returns the next filter state (nx,) and the output before any white noise."""
    xu = np.empty(len(x) + 1)
    xu[:-1] = x
    xu[-1] = u
    out = M @ xu
    return out[:-1], float(out[-1])


def push_window_sample(new: np.ndarray, y: float, i_buf: int, i_idx: int, i_count: int,
                       i_y: int, window: int) -> None:
    """Write sample ``y`` into a discrete state's ring buffer (``window`` samples from
    ``i_buf``, write index at ``i_idx``), advance the sample count (``i_count``) and keep the
    latest sample (``i_y``), in place."""
    idx = int(new[i_idx])
    new[i_buf + idx] = y
    new[i_idx] = (idx + 1) % window
    new[i_count] += 1
    new[i_y] = y


def unrolled_window(s: np.ndarray, i_buf: int, i_idx: int, window: int) -> np.ndarray:
    """The ring buffer of :func:`push_window_sample` oldest sample first, shape (window,)."""
    buf = s[i_buf: i_buf + window]
    idx = int(s[i_idx])
    return np.concatenate([buf[idx:], buf[:idx]])


def simulate_sensor(
    force: object,
    period: float,
    params: SensorParameters | None = None,
    oversample: int = 4,
) -> np.ndarray:
    """Run the discrete sensor offline on a force sequence (no noise): the reference filter.

    Parameters
    ----------
    force : array_like, shape (n,)
        Force along the sensing axis at each sample (N).
    period : float
        Sample period (s).
    params : SensorParameters, optional
        Sensor model (defaults).
    oversample : int
        As in :func:`discrete_sensor_matrix`.

    Returns
    -------
    ndarray, shape (n,)
        The sensor signal, starting from rest.
    """
    u = check_array(force, "force", ndim=1)
    M = discrete_sensor_matrix(params or SensorParameters(), period, oversample)
    n = M.shape[0] - 1
    A, B, C, D = M[:n, :n], M[:n, n], M[n, :n], M[n, n]
    x = np.zeros(n)
    y = np.empty(len(u))
    for i, ui in enumerate(u):
        y[i] = C @ x + D * ui
        x = A @ x + B * ui
    return y


# --------------------------------------------------------------------------- Drake systems
class VibrationSensor(LeafSystem):
    """Sampled pin + microphone sensor (see the module docstring for the model).

    Parameters
    ----------
    rate_hz : float
        Sample rate (Hz): >= 5 kHz for texture sensing, the plant's 1 kHz for contact events.
    window_seconds : float
        Length of the rolling window output (s); ``N = round(window_seconds * rate_hz)`` samples.
    params : SensorParameters, optional
        Sensor model (defaults documented there).
    robot_noise : RobotNoise, optional
        The robot's own vibrations added at the input (``None``: none).
    axis : array_like, shape (3,), or None
        World-frame sensing axis (normalised); ``None`` senses ``|F|``.
    oversample : int
        Filter sub-steps per sample (default 4; no run-time cost).
    name : str
        System name (unique within a diagram).

    Ports
    -----
    Inputs ``pin.contact_force`` (3; newtons, world frame: the contact force on the pin, e.g. from
    :class:`PinContactForce`) and the optional ``robot.vibration`` (1; newton-equivalent,
    unconnected means 0). Outputs ``vibration.signal`` (1) and ``vibration.window``
    (``window_size`` samples, oldest first), both read from the discrete state (no direct
    feedthrough).

    Context state: one discrete group ``[filter state (5), window ring buffer (N), write index,
    sample counter, last signal]``.

    Examples
    --------
    The response to a 1 N press held from t = 0, sampled at 5 kHz into a 10 ms window:

    >>> import numpy as np
    >>> from pydrake.systems.analysis import Simulator
    >>> from pydrake.systems.framework import DiagramBuilder
    >>> from pydrake.systems.primitives import ConstantVectorSource
    >>> from systems.tactile import VibrationSensor, simulate_sensor
    >>> builder = DiagramBuilder()
    >>> sensor = builder.AddSystem(VibrationSensor(rate_hz=5000.0, window_seconds=0.01))
    >>> press = builder.AddSystem(ConstantVectorSource([0.0, 0.0, 1.0]))
    >>> builder.Connect(press.get_output_port(), sensor.GetInputPort("pin.contact_force"))
    >>> simulator = Simulator(builder.Build())
    >>> _ = simulator.AdvanceTo(0.01)
    >>> window = sensor.GetOutputPort("vibration.window").Eval(
    ...     sensor.GetMyContextFromRoot(simulator.get_context()))
    >>> window.shape, sensor.window_size
    ((50,), 50)
    >>> print(f"peak {window.max():.2f} N-equivalent at sample {window.argmax()}")
    peak 1.69 N-equivalent at sample 2
    >>> bool(np.allclose(window, simulate_sensor(np.ones(50), sensor.period)))
    True
    """

    def __init__(
        self,
        rate_hz: float,
        window_seconds: float = 0.05,
        params: SensorParameters | None = None,
        robot_noise: RobotNoise | None = None,
        axis: object | None = (0.0, 0.0, 1.0),
        oversample: int = 4,
        name: str = "vibration_sensor",
    ):
        super().__init__()
        rate_hz = float(check_positive(rate_hz, "rate_hz"))
        window_seconds = float(check_positive(window_seconds, "window_seconds"))
        self._params = params or SensorParameters()
        self._noise = robot_noise
        self._period = 1.0 / rate_hz
        self._window = int(round(window_seconds * rate_hz))
        if self._window < 1:
            raise ValueError(
                f"window_seconds * rate_hz must give at least one sample, got {window_seconds} s"
            )
        if axis is None:
            self._axis = None
        else:
            a = check_array(axis, "axis", shape=(3,))
            norm = np.linalg.norm(a)
            if not norm > 0:
                raise ValueError("axis must be a non-zero 3-vector or None")
            self._axis = a / norm
        M = discrete_sensor_matrix(self._params, self._period, oversample)
        self._nx = M.shape[0] - 1
        self._M = M
        self._tables = _noise_tables(robot_noise, self._params)
        self._has_white = bool(np.any(self._tables[1]))
        if robot_noise is not None and len(robot_noise.hum_amplitudes) > 0:
            # (omega_k, phi_k, a_k) as Python floats: math.sin per harmonic beats numpy here
            self._hum = [
                (2 * np.pi * robot_noise.hum_fundamental_hz * (k + 1), float(ph), float(a))
                for k, (ph, a) in enumerate(
                    zip(hum_phases(robot_noise), robot_noise.hum_amplitudes, strict=True)
                )
            ]
        else:
            self._hum = []

        n = self._nx
        N = self._window
        self._i_buf = n
        self._i_idx = n + N
        self._i_count = n + N + 1
        self._i_y = n + N + 2
        self._state = self.DeclareDiscreteState(n + N + 3)
        self._force_port = self.DeclareVectorInputPort("pin.contact_force", 3)
        self._robot_port = self.DeclareVectorInputPort("robot.vibration", 1)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "vibration.signal", 1, self._calc_signal, prerequisites_of_calc={self.xd_ticket()}
        )
        self.DeclareVectorOutputPort(
            "vibration.window", N, self._calc_window, prerequisites_of_calc={self.xd_ticket()}
        )
        self.set_name(name)

    @property
    def period(self) -> float:
        """Sample period (s)."""
        return self._period

    @property
    def window_size(self) -> int:
        """Samples in ``vibration.window``."""
        return self._window

    @property
    def params(self) -> SensorParameters:
        """The sensor model."""
        return self._params

    def _input_force(self, context: Context) -> float:
        F = self._force_port.Eval(context)
        u = float(np.linalg.norm(F)) if self._axis is None else float(self._axis @ F)
        if self._robot_port.HasValue(context):
            u += float(self._robot_port.Eval(context)[0])
        return u

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        s = context.get_discrete_state(self._state).get_value()
        new = s.copy()
        count = int(s[self._i_count])
        u = self._input_force(context)
        j = count % _NOISE_TABLE_SIZE
        if self._noise is not None:
            t = count * self._period
            u += float(self._tables[0, j]) + sum(a * math.sin(w * t + ph) for w, ph, a in self._hum)
        new[: self._nx], y = sensor_step(self._M, s[: self._nx], u)
        y += self._tables[1, j] if self._has_white else 0.0
        push_window_sample(new, y, self._i_buf, self._i_idx, self._i_count, self._i_y,
                           self._window)
        discrete_state.set_value(self._state, new)

    def _calc_signal(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._state).GetAtIndex(self._i_y))

    def _calc_window(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(unrolled_window(context.get_discrete_state(self._state).get_value(),
                                             self._i_buf, self._i_idx, self._window))
