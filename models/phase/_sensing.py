"""What a robot senses of the bimanual grasp-and-lift: sensor models and the sensed phase state.

The phase state of :mod:`models.phase._features` holds contact flags computed with the force
hysteresis that defines the ground-truth phases, so reading them scores ~99 % without learning.
This module builds a state from what the robot's own sensors would report, with noise, bias and
bandwidth taken from datasheet figures; no column uses :func:`models.phase.contact_flag`,
``ON_FORCE``/``OFF_FORCE`` or the ground-truth ``phase``.

Sensors (:data:`SENSOR_SPECS`, one :class:`ChannelSpec` each; figures at ``noise_scale = 1``):

- ``wrist_force``: a 6-axis wrist force/torque sensor per arm, ATI Mini45 (calibration
  SI-145-5) class: datasheet resolution 1/16 N on Fx, Fy, Fz, taken as the white-noise std
  0.0625 N per sample; residual offset after taring (temperature drift over a demonstration)
  bias std 0.1 N (our figure, the datasheet gives no drift number for this case: ~2 resolution
  steps); the F/T controller's selectable low-pass set to 30 Hz (first-order here). It gives the
  palm-normal force of the hand-box contact and, summed over both wrists, the box weight the
  hands carry (below).
- ``tactile_pressure``, ``tactile_area``, ``tactile_centroid``: a palm tactile matrix, Weiss
  Robotics DSA 9205 class (6 x 14 taxels at 3.4 mm pitch, 12-bit pressure over 250 kPa): taxel
  pressure noise one count, 0.061 kPa; a taxel fires above 3 counts (0.18 kPa), so the area and
  centroid read 0 until the mean contact pressure (sensed normal force / contact area) exceeds
  it; the pad's 84 taxels cover 84 x 0.1156 = 9.71 cm^2 (:data:`PAD_AREA`), so the sensed area
  saturates there (a contact patch larger than the pad, e.g. a palm pressed flat on the box,
  reads as the whole pad: the true area is clipped to it before the sensor's filter and noise,
  the reading after them); area noise 0.35 cm^2 (a 9 cm^2 patch has ~35 edge taxels of
  0.1156 cm^2 that fire or not, std ~ sqrt(35) x 0.1156 / 2), area bias 0.2 cm^2 (taxel
  threshold spread), centroid noise 0.5 mm (pitch / sqrt(12) / 2, sub-taxel interpolation),
  centroid bias 0.5 mm (mounting); frame rate ~ 200 fps, modelled as a 25 Hz first-order
  low-pass.
- ``tracker_position``, ``tracker_orientation``: an RGB-D object pose tracker on an Intel
  RealSense D435 class camera at ~0.5 m (depth RMS error <= 2 % at 2 m in the datasheet, ~1 mm
  at 0.5 m): position noise 1.0 mm, per-demonstration extrinsic-calibration bias 1.5 mm,
  orientation noise 0.3 deg and bias 0.3 deg; 30 fps with temporal smoothing, a 10 Hz
  first-order low-pass.
- ``hand_position``: joint encoders + forward kinematics of a KUKA LBR iiwa class arm (pose
  repeatability +-0.1 mm, ISO 9283, in the datasheet): palm-position noise 0.05 mm, bias 0.5 mm
  (kinematic calibration and link compliance under the squeeze; our figure), 40 Hz.
- ``vibration``: the contact-vibration channel (newton-equivalent, like the station's
  ``vibration.signal``) read by the wrist F/T at its raw rate (Net F/T class: 7 kHz): per-sample
  noise 1/16 N as ``wrist_force``; the per-period RMS then carries a noise floor
  ``sigma^2`` (subtracted, it is known) with fluctuation ``sigma^2 sqrt(2 / n)`` for
  ``n = 7000 * dt`` raw samples; no bias (an offset does not survive the RMS of a high-passed
  signal) and no extra low-pass (the RMS over a period is the filter).

``noise_scale`` multiplies every noise and bias std (1 = the figures above, 3 = stress test);
bandwidths do not change. Biases are drawn once per demonstration, white noise per sample; the
low-pass is causal, ``y_t = y_{t-1} + alpha (x_t - y_{t-1})`` with ``alpha`` set so that the gain
at the stated bandwidth ``f`` is exactly -3 dB at the log's sample period (:func:`pole_gain`;
``y_0 = x_0``), applied before noise and bias are added (the datasheet noise
is measured at the output).

The box-table contact: there is no sensor on the table. What the robot has is the box height
from the tracker (columns ``box_height``, relative to the mean sensed height over the first
:data:`HEIGHT_REFERENCE` samples, when the box surely rests) and the load the wrists carry:
the box's vertical balance ``m z'' = F_hands,z + F_table - m g`` gives the summed vertical wrist
force ``F_hands,z = m g + m z'' - F_table``, i.e. the box weight minus what the table still
holds. It is measured only through a hand contact (zero while neither hand touches, by the
physics of a wrench sensor, not by a threshold: the gate is whether any hand-box normal force
is nonzero). ``m g`` is the box's weight as the robot knows it (here the mean table load
before any hand touches); ``z''`` the second difference of the true box height (the inertial
part a wrench sensor feels). The wrist load column is then the sensed sum of the two wrists'
vertical forces (two ``wrist_force`` channels: noise and bias std times sqrt(2)).

Columns (:data:`SENSED_STATE_NAMES`, 22): hand positions relative to the sensed box pose (box
frame, m, left then right); per hand the sensed normal force (units of ``FORCE_SCALE`` = 10 N),
the tactile area (units of :data:`AREA_SCALE` = 10 cm^2) and the tactile centroid relative
to the palm (box-frame axes, m); the box height (m) and world x, y (m) from the tracker; the
vibration energy (the same one-pole filter as :func:`models.phase.vibration_energy`); the
carried load (units of ``FORCE_SCALE``); ``box_lift``, ``tanh(h_s / LIFT_SCALE)`` of the robot's
own causal smoothing ``h_s`` of the tracked height (one-pole gain :data:`LIFT_SMOOTHING`), a
saturating "how far off the table" in [-1, 1]. Hand positions come from the commanded arm's
forward kinematics (world palm position rebuilt from the logged relative position and the
true box pose, then sensed), so their error is the encoders' plus the tracker's.

Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from models.dmp import quat_to_matrix
from models.phase._features import (
    ENERGY_POLE,
    FIRST_SAMPLE,
    FORCE_SCALE,
    LIFT_SCALE,
    action_features,
)
from models.validation import check_array, check_positive_scalar, check_rng

__all__ = [
    "AREA_SCALE",
    "ChannelSpec",
    "PAD_AREA",
    "HEIGHT_REFERENCE",
    "LIFT_SMOOTHING",
    "SENSED_AREA_COLUMNS",
    "SENSED_FORCE_COLUMNS",
    "SENSED_LEVEL_COLUMNS",
    "SENSED_STATE_NAMES",
    "SENSOR_SPECS",
    "SensorModel",
    "low_pass",
    "pole_gain",
    "sensed_sequence",
    "sensed_states",
]

AREA_SCALE = 1e-3  # m^2 per state unit (10 cm^2)
PAD_AREA = 6 * 14 * 3.4e-3 ** 2  # m^2, the tactile pad's 6 x 14 taxels at 3.4 mm pitch
HEIGHT_REFERENCE = 10  # samples averaged for the resting box height
GRAVITY = 9.81
VIBRATION_RAW_RATE = 7000.0  # Hz, the F/T's raw sample rate for the vibration channel
TAXEL_THRESHOLD_COUNTS = 3.0  # a taxel fires above this many noise stds

SENSED_STATE_NAMES = (
    "left_rel_x", "left_rel_y", "left_rel_z", "right_rel_x", "right_rel_y", "right_rel_z",
    "left_force", "left_area", "left_centroid_x", "left_centroid_y", "left_centroid_z",
    "right_force", "right_area", "right_centroid_x", "right_centroid_y", "right_centroid_z",
    "box_height", "box_x", "box_y", "vibration_energy", "carried_load", "box_lift",
)
SENSED_FORCE_COLUMNS = (6, 11)
SENSED_AREA_COLUMNS = (7, 12)
_HEIGHT, _ENERGY, _LOAD, _LIFT = 16, 19, 20, 21
SENSED_LEVEL_COLUMNS = (7, 12, 21)
LIFT_SMOOTHING = 0.2  # one-pole gain of the robot's own smoothing of the tracked height


@dataclass(frozen=True)
class ChannelSpec:
    """One sensor channel's figures at ``noise_scale = 1``.

    Attributes
    ----------
    name : str
    unit : str
        Unit of ``noise_std`` and ``bias_std``.
    noise_std : float
        White noise std per sample (>= 0).
    bias_std : float
        Std of the bias drawn once per demonstration (>= 0).
    bandwidth_hz : float or None
        -3 dB frequency of the first-order low-pass; None: no filter.
    source : str
        The datasheet the figures come from.
    """

    name: str
    unit: str
    noise_std: float
    bias_std: float
    bandwidth_hz: float | None
    source: str


SENSOR_SPECS: dict[str, ChannelSpec] = {s.name: s for s in (
    ChannelSpec("wrist_force", "N", 1.0 / 16.0, 0.1, 30.0,
                "ATI Mini45 SI-145-5: resolution 1/16 N; F/T low-pass 30 Hz"),
    ChannelSpec("tactile_pressure", "kPa", 0.061, 0.0, 25.0,
                "Weiss DSA 9205 class: 12-bit over 250 kPa, one count; ~200 fps"),
    ChannelSpec("tactile_area", "m^2", 0.35e-4, 0.2e-4, 25.0,
                "Weiss DSA 9205 class: 3.4 mm taxel pitch, edge-taxel quantisation"),
    ChannelSpec("tactile_centroid", "m", 0.5e-3, 0.5e-3, 25.0,
                "Weiss DSA 9205 class: 3.4 mm pitch, sub-taxel interpolation"),
    ChannelSpec("tracker_position", "m", 1.0e-3, 1.5e-3, 10.0,
                "RGB-D tracker, RealSense D435 class: depth RMS <= 2 % at 2 m; 30 fps"),
    ChannelSpec("tracker_orientation", "rad", np.deg2rad(0.3), np.deg2rad(0.3), 10.0,
                "RGB-D tracker, RealSense D435 class"),
    ChannelSpec("hand_position", "m", 0.05e-3, 0.5e-3, 40.0,
                "KUKA LBR iiwa class: repeatability +-0.1 mm (ISO 9283)"),
    ChannelSpec("vibration", "N", 1.0 / 16.0, 0.0, None,
                "wrist F/T raw channel (Net F/T class, 7 kHz), resolution 1/16 N"),
)}


def pole_gain(bandwidth_hz: float, dt: float) -> float:
    """Gain ``alpha`` of the one-pole low-pass ``y_t = y_{t-1} + alpha (x_t - y_{t-1})`` whose
    gain at ``bandwidth_hz`` is exactly 1/sqrt(2) (-3 dB) at the sample period ``dt``.

    With ``b = 1 - alpha`` and ``w = 2 pi f dt``: ``|H|^2 = alpha^2 / (1 - 2 b cos w + b^2)
    = 1/2`` gives ``b = (2 - cos w) - sqrt((2 - cos w)^2 - 1)`` (``~ exp(-w)`` for ``f << 1/dt``).
    A cut-off at or above the Nyquist frequency ``1 / (2 dt)`` gives ``alpha = 1`` (the
    sampling, not the sensor, limits the bandwidth).

    Parameters
    ----------
    bandwidth_hz : float
        Cut-off frequency (Hz, > 0).
    dt : float
        Sample period (s, > 0).

    Returns
    -------
    float
        ``alpha`` in (0, 1].
    """
    f = check_positive_scalar(bandwidth_hz, "bandwidth_hz")
    dt = check_positive_scalar(dt, "dt")
    if f * dt >= 0.5:
        return 1.0
    c = 2.0 - np.cos(2.0 * np.pi * f * dt)
    return float(1.0 - (c - np.sqrt(c * c - 1.0)))


def low_pass(signal: np.ndarray, bandwidth_hz: float | None, dt: float) -> np.ndarray:
    """Causal first-order low-pass along axis 0, -3 dB at ``bandwidth_hz``; ``y_0 = x_0``.

    Parameters
    ----------
    signal : ndarray, shape (T, ...)
    bandwidth_hz : float or None
        Cut-off frequency (Hz, > 0); None returns a copy.
    dt : float
        Sample period (s, > 0).

    Returns
    -------
    ndarray, shape (T, ...)
    """
    x = check_array(signal, "signal", ndim=(1, 2, 3))
    dt = check_positive_scalar(dt, "dt")
    if bandwidth_hz is None:
        return x.copy()
    alpha = pole_gain(bandwidth_hz, dt)
    out = np.empty_like(x)
    if len(x) == 0:
        return out
    acc = x[0].copy()
    for t in range(len(x)):
        acc = acc + alpha * (x[t] - acc)
        out[t] = acc
    return out


class SensorModel:
    """Seeded sensor channels: per-demonstration bias, white noise, first-order bandwidth.

    Parameters
    ----------
    noise_scale : float
        Multiplier of every noise and bias std (>= 0; 1 = the datasheet figures of
        :data:`SENSOR_SPECS`, 3 = the stress test).
    specs : dict of str to ChannelSpec, optional
        Channel figures; default :data:`SENSOR_SPECS`.

    Examples
    --------
    >>> import numpy as np
    >>> from models.phase._sensing import SensorModel
    >>> sensors = SensorModel(noise_scale=1.0)
    >>> y = sensors.measure("wrist_force", np.zeros(20000), np.random.default_rng(0), 0.01)
    >>> print(f"{np.std(y):.3f}")  # the noise: 1/16 N (the bias is one constant per run)
    0.062
    """

    def __init__(self, noise_scale: float = 1.0,
                 specs: dict[str, ChannelSpec] | None = None) -> None:
        self.noise_scale = check_positive_scalar(noise_scale, "noise_scale", allow_zero=True)
        specs = dict(SENSOR_SPECS if specs is None else specs)
        missing = sorted(set(SENSOR_SPECS) - set(specs))
        if missing:
            raise ValueError(f"specs misses the channels {missing}")
        self.specs = specs

    def spec(self, name: str) -> ChannelSpec:
        """The channel's figures with ``noise_scale`` applied."""
        if name not in self.specs:
            raise ValueError(f"name must be one of {sorted(self.specs)}, got {name!r}")
        s = self.specs[name]
        return replace(s, noise_std=s.noise_std * self.noise_scale,
                       bias_std=s.bias_std * self.noise_scale)

    def measure(self, name: str, signal: np.ndarray, rng: np.random.Generator,
                dt: float) -> np.ndarray:
        """Sense ``signal`` (T, ...) through channel ``name``: low-pass, + bias, + noise.

        The bias has the shape of one sample (drawn once), the noise of the whole signal.

        Returns
        -------
        ndarray, shape of ``signal``
        """
        s = self.spec(name)
        rng = check_rng(rng)
        x = low_pass(signal, s.bandwidth_hz, dt)
        bias = rng.normal(0.0, s.bias_std, x.shape[1:]) if s.bias_std > 0 else 0.0
        noise = rng.normal(0.0, s.noise_std, x.shape) if s.noise_std > 0 else 0.0
        return x + bias + noise


def _rotation(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices (T, 3, 3) of small rotation vectors (T, 3) (Rodrigues)."""
    angle = np.linalg.norm(rotvec, axis=1)
    axis = rotvec / np.where(angle > 0, angle, 1.0)[:, None]
    k = np.zeros((len(rotvec), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k = k - k.transpose(0, 2, 1)
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def _check_demo(demo: dict) -> int:
    needed = ("t", "left_rel", "right_rel", "action", "contact.left_hand.box",
              "contact.right_hand.box", "contact.box.table", "vibration", "box_pose")
    if not isinstance(demo, dict):
        raise ValueError(f"demo must be a dict of arrays, got {type(demo).__name__}")
    missing = [k for k in needed if k not in demo]
    if missing:
        raise ValueError(f"demo misses the keys {missing}")
    n = len(np.asarray(demo["t"]))
    if n < HEIGHT_REFERENCE + 2:
        raise ValueError(f"demo['t'] must have at least {HEIGHT_REFERENCE + 2} samples, got {n}")
    shapes = {"left_rel": 3, "right_rel": 3, "action": 6, "contact.left_hand.box": 15,
              "contact.right_hand.box": 15, "contact.box.table": 15, "box_pose": 7}
    for k, d in shapes.items():
        check_array(demo[k], f"demo[{k!r}]", shape=(n, d))
    check_array(demo["vibration"], "demo['vibration']", shape=(n,))
    return n


def _dt(demo: dict) -> float:
    t = check_array(demo["t"], "demo['t']", ndim=1)
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        raise ValueError(f"demo['t'] must increase, got a median step of {dt}")
    return dt


def sensed_states(demo: dict, sensors: SensorModel, rng: int | np.random.Generator | None
                  ) -> np.ndarray:
    """The sensed phase state of one logged demonstration, every sample (T, 22).

    Parameters
    ----------
    demo : dict of ndarray
        A demonstration of :func:`models.phase.load_demonstrations` (``phase`` is not read).
    sensors : SensorModel
        Channel figures and ``noise_scale``.
    rng : int or numpy.random.Generator or None
        Seed of the biases and noise.

    Returns
    -------
    ndarray, shape (T, 22)
        Columns :data:`SENSED_STATE_NAMES`.

    Raises
    ------
    ValueError
        ``demo`` misses a key or has arrays of wrong shapes; ``sensors`` is not a SensorModel.
    """
    if not isinstance(sensors, SensorModel):
        raise ValueError(f"sensors must be a SensorModel, got {type(sensors).__name__}")
    n = _check_demo(demo)
    dt, rng = _dt(demo), check_rng(rng)
    box = np.asarray(demo["box_pose"], float)
    R_wb = quat_to_matrix(box[:, 3:])  # (T, 3, 3) box in world
    rel = {h: np.asarray(demo[f"{h}_rel"], float) for h in ("left", "right")}
    # ---- box tracker
    p_box = sensors.measure("tracker_position", box[:, :3], rng, dt)
    s_or = sensors.spec("tracker_orientation")
    # error rotation (bias + noise); the box turns < 1 deg, so the lag of the orientation
    # estimate is negligible and not modelled
    rv = rng.normal(0.0, s_or.bias_std, 3) + rng.normal(0.0, s_or.noise_std, (n, 3))
    R_sensed = R_wb @ _rotation(rv)
    # ---- hands by forward kinematics, then relative to the sensed box
    cols = []
    hands_world = {}
    for h in ("left", "right"):
        world = box[:, :3] + np.einsum("tij,tj->ti", R_wb, rel[h])
        hands_world[h] = sensors.measure("hand_position", world, rng, dt)
        cols.append(np.einsum("tji,tj->ti", R_sensed, hands_world[h] - p_box))
    # ---- per hand: wrist normal force, tactile area and centroid
    forces = []
    for h, pair in (("left", "contact.left_hand.box"), ("right", "contact.right_hand.box")):
        c = np.asarray(demo[pair], float)
        force_true = np.where(c[:, 0] > 0, c[:, 1], 0.0)
        forces.append(force_true)
        force = sensors.measure("wrist_force", force_true, rng, dt)
        area_true = np.where(c[:, 0] > 0, c[:, 2], 0.0)
        pressure_true = np.where(area_true > 0, force_true / np.maximum(area_true, 1e-12), 0.0)
        pressure = sensors.measure("tactile_pressure", pressure_true / 1e3, rng, dt)  # kPa
        s_p = sensors.specs["tactile_pressure"]  # the taxels' own threshold: datasheet counts
        fires = pressure > TAXEL_THRESHOLD_COUNTS * s_p.noise_std
        area = np.clip(sensors.measure("tactile_area", np.minimum(area_true, PAD_AREA), rng, dt),
                       0.0, PAD_AREA) * fires
        offset_true = np.where(c[:, :1] > 0, c[:, 3:6] - rel[h], 0.0)
        centroid = sensors.measure("tactile_centroid", offset_true, rng, dt) * fires[:, None]
        cols += [force[:, None] / FORCE_SCALE, area[:, None] / AREA_SCALE, centroid]
    # ---- tracker height and world position
    height = p_box[:, 2] - np.mean(p_box[:HEIGHT_REFERENCE, 2])
    cols += [height[:, None], p_box[:, :2]]
    # ---- vibration energy from the sensed RMS
    cols.append(_sensed_energy(np.asarray(demo["vibration"], float), sensors, rng, dt)[:, None])
    # ---- the load the wrists carry
    cols.append(_carried_load(demo, forces, sensors, rng, dt)[:, None] / FORCE_SCALE)
    # ---- "how far off the table", from the robot's own causal smoothing of the tracked height
    smooth = np.empty(n)
    acc = height[0]
    for t in range(n):
        acc = acc + LIFT_SMOOTHING * (height[t] - acc)
        smooth[t] = acc
    cols.append(np.tanh(smooth / LIFT_SCALE)[:, None])
    return np.hstack(cols)


def _sensed_energy(rms: np.ndarray, sensors: SensorModel, rng: np.random.Generator,
                   dt: float) -> np.ndarray:
    sigma = sensors.spec("vibration").noise_std
    m = max(1, int(round(VIBRATION_RAW_RATE * dt)))
    power = rms ** 2
    if sigma > 0:  # mean square of (x + noise) over m raw samples, known floor subtracted
        power = (power + 2.0 * rms * sigma * rng.standard_normal(len(rms)) / np.sqrt(m)
                 + sigma ** 2 * (rng.chisquare(m, len(rms)) / m - 1.0))
    power = np.maximum(power, 0.0)
    out = np.empty(len(power))
    acc = 0.0
    for t, v in enumerate(power):
        acc = ENERGY_POLE * acc + (1.0 - ENERGY_POLE) * v
        out[t] = acc
    return out


def _carried_load(demo: dict, hand_forces: list[np.ndarray], sensors: SensorModel,
                  rng: np.random.Generator, dt: float) -> np.ndarray:
    table = np.asarray(demo["contact.box.table"], float)
    f_table = np.where(table[:, 0] > 0, table[:, 1], 0.0)
    touching = (hand_forces[0] > 0) | (hand_forces[1] > 0)
    first = int(np.argmax(touching)) if touching.any() else len(touching)
    resting = slice(FIRST_SAMPLE, max(FIRST_SAMPLE + 1, first))
    weight = float(np.mean(f_table[resting]))  # m g: the box's known weight
    z = np.asarray(demo["box_pose"], float)[:, 2]
    accel = np.zeros_like(z)
    accel[1:-1] = (z[2:] - 2.0 * z[1:-1] + z[:-2]) / dt ** 2
    load_true = np.where(touching, weight + weight / GRAVITY * accel - f_table, 0.0)
    s = sensors.spec("wrist_force")  # the sum of two wrists' vertical channels
    x = low_pass(load_true, s.bandwidth_hz, dt)
    return (x + np.sqrt(2.0) * rng.normal(0.0, s.bias_std)
            + np.sqrt(2.0) * rng.normal(0.0, s.noise_std, len(x)))


def sensed_sequence(demo: dict, sensors: SensorModel, rng: int | np.random.Generator | None,
                    start: int = FIRST_SAMPLE) -> tuple[np.ndarray, np.ndarray]:
    """Sensed states (T - start, 22) and action features (T - start, 12) of one demonstration.

    The actions are :func:`models.phase.action_features` of the commanded palm velocities (the
    robot knows what it commands). Rows start at ``start`` like
    :func:`models.phase.demonstration_sequence`.
    """
    states = sensed_states(demo, sensors, rng)
    return states[start:], action_features(np.asarray(demo["action"], float)[start:])
