"""SensedPhaseState: the sensed phase state of :mod:`models.phase._sensing`, online.

The same 22 numbers (``models.phase._sensing.SENSED_STATE_NAMES``) as
:func:`models.phase._sensing.sensed_states` computes from a logged demonstration, computed at
the control period from the station's outputs: hand positions relative to the sensed box pose,
per hand the wrist's normal force, the tactile area and centroid, the tracked box height and
x, y, the vibration energy, the carried load and ``box_lift``; each sensor with the
:class:`models.phase._sensing.SensorModel`'s bias, white noise and first-order bandwidth. Like
the offline function it never reads a contact threshold or the ground-truth phase.

Ports (docs/ports.md): inputs ``left_hand.pose``, ``right_hand.pose``, ``box.pose`` (7 each),
``contact.left_hand.box``, ``contact.right_hand.box``, ``contact.box.table`` (15 each),
``vibration.window`` (N, oldest first) and, with ``noise_input=True`` only, ``sensor.noise``
(27, :data:`NOISE_NAMES`) and ``sensor.bias`` (25, :data:`BIAS_NAMES`); outputs
``phase.sensed`` (22) and ``phase.sensed_sampled`` (22, the ``phase.sensed`` of the latest
update, from the Context).

Noise. Every random number enters as a standard normal ``z``; a channel adds ``std * z`` with
the channel's (``noise_scale``-scaled) std. The 25 bias numbers are latched once per episode
(the initialisation event, or the first update without one); the 27 white-noise numbers are
read at every sample. Entry ``vibration_floor`` is the standardised chi-square fluctuation of
the mean-square noise over the period's ``m = round(7000 period)`` raw F/T samples: the
offline ``chi2_m / m - 1`` is ``sqrt(2 / m) z``. By default (``noise_input=False``) the
system draws them itself, reproducibly, from the ``seed`` numeric parameter (in the Context,
:meth:`SensedPhaseState.set_seed`) and the sample counter (discrete state): the biases from
``numpy.random.default_rng([seed, 0])``, the noise of sample ``k`` from
``default_rng([seed, 1, k])`` (25 normals, then one exact chi-square draw standardised);
no generator object is kept anywhere. With ``noise_input=True`` the caller feeds them (e.g. a
``RandomSource`` it seeds through the Context, or the offline function's own draws in a test).

Timing (as :class:`systems.phase.PhaseStateFeatures`): a periodic discrete update (``period``,
offset 0) keeps the filters in the Context; the output is a direct function of the inputs and
that state, so the estimator updating at the same instant reads sample ``k``. The vibration RMS
is over the ``rms_samples`` window samples before the newest one.

Where the online value differs from the offline one (the offline function reads a few future
samples; everything else equals it to rounding when fed the same noise):

- ``box_height``: the offline reference is the mean sensed height of the first
  ``HEIGHT_REFERENCE`` = 10 samples; online, sample ``k < 10`` uses the mean of samples
  ``0..k`` (from sample 9 on the two are the same number). ``box_lift`` is computed as
  ``tanh((u_k - ref_k) / LIFT_SCALE)`` with ``u`` the one-pole smoothing (gain
  ``LIFT_SMOOTHING``) of the absolute sensed height: equal to the offline value (smoothing of
  the referenced height) from sample 9 on, to rounding.
- ``carried_load``: the offline inertial term ``m z''`` uses the central second difference
  ``z_{k+1} - 2 z_k + z_{k-1}``; online it is the backward one (``z_k - 2 z_{k-1} + z_{k-2}``,
  zero for ``k < 2``), i.e. the offline term one sample late. The difference after the 30 Hz
  low-pass is at most the largest step-to-step change of ``m z''`` while a hand touches.
- the box weight ``m g`` is the running mean of the table load from sample 1 until a hand first
  touches (frozen then): the offline mean over the same samples, except when a hand touches at
  sample 0 (offline: the table load of sample 1; online: of sample 0).

Pure computation on numpy; pydrake only for the system.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiscreteValues,
    LeafSystem,
    ValueProducer,
)

from models.phase import ENERGY_POLE, FIRST_SAMPLE, FORCE_SCALE, LIFT_SCALE
from models.phase._sensing import (
    AREA_SCALE,
    GRAVITY,
    HEIGHT_REFERENCE,
    LIFT_SMOOTHING,
    PAD_AREA,
    SENSED_STATE_NAMES,
    TAXEL_THRESHOLD_COUNTS,
    VIBRATION_RAW_RATE,
    SensorModel,
    pole_gain,
)
from models.validation import check_flag, check_positive, check_scalar

__all__ = ["BIAS_NAMES", "NOISE_NAMES", "SensedPhaseState"]

_POSES = ("left_hand.pose", "right_hand.pose", "box.pose")
_PAIRS = ("contact.left_hand.box", "contact.right_hand.box", "contact.box.table")
_HAND_CHANNELS = ("force", "pressure", "area", "centroid_x", "centroid_y", "centroid_z")
_XYZ = ("x", "y", "z")
_COMMON = (
    tuple(f"tracker_{a}" for a in _XYZ) + tuple(f"tracker_r{a}" for a in _XYZ)
    + tuple(f"left_hand_{a}" for a in _XYZ) + tuple(f"right_hand_{a}" for a in _XYZ)
    + tuple(f"left_{c}" for c in _HAND_CHANNELS) + tuple(f"right_{c}" for c in _HAND_CHANNELS)
)
#: white-noise inputs, one standard normal each per sample (offline draw order)
NOISE_NAMES = _COMMON + ("vibration_cross", "vibration_floor", "carried_load")
#: bias inputs, one standard normal each per episode
BIAS_NAMES = _COMMON + ("carried_load",)
# slots shared by both layouts
_TRACKER, _ORIENT = slice(0, 3), slice(3, 6)
_HAND = {"left": slice(6, 9), "right": slice(9, 12)}
_TACTILE = {"left": 12, "right": 18}  # force, pressure, area, centroid (3)
_VIB_CROSS, _VIB_FLOOR = 24, 25
_LOAD_NOISE, _LOAD_BIAS = 26, 24
# filter values (discrete state): tracker (3), hands (3 + 3), per hand force, pressure, area,
# centroid (6 + 6), carried load (1)
_F_TRACKER, _F_HAND = slice(0, 3), {"left": slice(3, 6), "right": slice(6, 9)}
_F_TACTILE = {"left": 9, "right": 15}
_F_LOAD, _N_FILTERS = 21, 22
# scalar state: started, samples done, energy, u (smoothed absolute height), references
# taken, table-load sum and count before the first touch, touched, frozen weight, biases
# latched, box z at k-1 and k-2
(_STARTED, _STEP, _ENERGY, _SMOOTH, _N_REF, _W_SUM, _W_COUNT, _TOUCHED, _WEIGHT, _HAS_BIAS,
 _Z1, _Z2) = range(12)
_N_MISC = 12


def _box_rotation(q: np.ndarray) -> np.ndarray:
    """``models.dmp.quat_to_matrix`` of one quaternion (4,) (w, x, y, z), normalised here,
    without its input checks (the caller checks it is finite and non-zero): (3, 3)."""
    w, x, y, z = q / np.sqrt(q @ q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _rotation(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a rotation vector (3,) (Rodrigues, as the offline model)."""
    angle = float(np.linalg.norm(rotvec))
    axis = rotvec / (angle if angle > 0 else 1.0)
    k = np.zeros((3, 3))
    k[0, 1], k[0, 2], k[1, 2] = -axis[2], axis[1], -axis[0]
    k = k - k.T
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


class SensedPhaseState(LeafSystem):
    """Online sensed phase state from the station (see the module docstring).

    Parameters
    ----------
    period : float
        Update period (s): the control period the demonstrations were logged at (it sets the
        filters' poles and the vibration channel's raw-sample count, as the log's sample
        period does offline).
    window_size : int
        Samples N of the ``vibration.window`` input.
    rms_samples : int
        Window samples per control period (``period * rate``); ``1 <= rms_samples <
        window_size``.
    sensors : SensorModel, optional
        Channel figures and ``noise_scale``; default ``SensorModel(1.0)``.
    seed : int
        Default of the ``seed`` numeric parameter (>= 0; used without ``noise_input``).
    noise_input : bool
        Declare the ``sensor.noise`` and ``sensor.bias`` inputs instead of drawing the
        standard normals from the seed.
    name : str

    Examples
    --------
    >>> import numpy as np
    >>> from systems.phase import SensedPhaseState
    >>> system = SensedPhaseState(0.01, 25, 5)
    >>> context = system.CreateDefaultContext()
    >>> _ = system.GetInputPort("box.pose").FixValue(context, [0.6, 0, 0.8, 1, 0, 0, 0])
    >>> for name in ("left_hand.pose", "right_hand.pose"):
    ...     _ = system.GetInputPort(name).FixValue(context, [0.6, 0.2, 0.9, 1, 0, 0, 0])
    >>> for name in ("contact.left_hand.box", "contact.right_hand.box", "contact.box.table"):
    ...     _ = system.GetInputPort(name).FixValue(context, np.zeros(15))
    >>> _ = system.GetInputPort("vibration.window").FixValue(context, np.zeros(25))
    >>> state = system.GetOutputPort("phase.sensed").Eval(context)
    >>> state.shape, float(state[7])  # no contact: the left palm's taxels do not fire
    ((22,), 0.0)
    """

    def __init__(self, period: float, window_size: int, rms_samples: int,
                 sensors: SensorModel | None = None, seed: int = 0,
                 noise_input: bool = False, name: str = "sensed_state") -> None:
        super().__init__()
        self._period = float(check_positive(period, "period"))
        window_size = check_scalar(window_size, "window_size", kind=int, low=2)
        rms_samples = check_scalar(rms_samples, "rms_samples", kind=int, low=1,
                                   high=window_size, high_inclusive=False)
        sensors = SensorModel(1.0) if sensors is None else sensors
        if not isinstance(sensors, SensorModel):
            raise ValueError(f"sensors must be a SensorModel, got {type(sensors).__name__}")
        self._sensors = sensors
        seed = check_scalar(seed, "seed", kind=int, low=0, high=2**53)
        self._noise_input = check_flag(noise_input, "noise_input")
        self._rms = slice(-rms_samples - 1, -1)
        spec = sensors.spec
        dt = self._period
        alpha = {n: (1.0 if spec(n).bandwidth_hz is None else pole_gain(spec(n).bandwidth_hz, dt))
                 for n in ("tracker_position", "hand_position", "wrist_force",
                           "tactile_pressure", "tactile_area", "tactile_centroid")}
        # per-slot gains of the filters, biases and noises (layouts of the module constants)
        tactile = ("wrist_force", "tactile_pressure", "tactile_area") + ("tactile_centroid",) * 3
        channels = (("tracker_position",) * 3 + ("tracker_orientation",) * 3
                    + ("hand_position",) * 6 + tactile * 2)
        self._alpha = np.array([alpha[c] for c in ("tracker_position",) * 3
                                + ("hand_position",) * 6 + tactile * 2] + [alpha["wrist_force"]])
        wrist = spec("wrist_force")
        self._bias_std = np.array([spec(c).bias_std for c in channels]
                                  + [np.sqrt(2.0) * wrist.bias_std])
        self._sigma = spec("vibration").noise_std
        self._m = max(1, int(round(VIBRATION_RAW_RATE * dt)))
        self._noise_std = np.array([spec(c).noise_std for c in channels]
                                   + [0.0, 0.0, np.sqrt(2.0) * wrist.noise_std])
        self._fires = TAXEL_THRESHOLD_COUNTS * sensors.specs["tactile_pressure"].noise_std
        self._poses = [self.DeclareVectorInputPort(n, 7) for n in _POSES]
        self._contacts = [self.DeclareVectorInputPort(p, 15) for p in _PAIRS]
        self._window = self.DeclareVectorInputPort("vibration.window", window_size)
        if self._noise_input:
            self._noise = self.DeclareVectorInputPort("sensor.noise", len(NOISE_NAMES))
            self._bias = self.DeclareVectorInputPort("sensor.bias", len(BIAS_NAMES))
        self._seed = self.DeclareNumericParameter(BasicVector([float(seed)]))
        self._filters = self.DeclareDiscreteState(np.zeros(_N_FILTERS))
        self._misc = self.DeclareDiscreteState(np.zeros(_N_MISC))
        self._refs = self.DeclareDiscreteState(np.zeros(HEIGHT_REFERENCE))
        self._biases = self.DeclareDiscreteState(np.zeros(len(BIAS_NAMES)))
        self._sampled = self.DeclareDiscreteState(np.zeros(len(SENSED_STATE_NAMES)))
        # one computation per sample: the output and the update read this cache entry
        # [state (22), filters, scalars, height references, bias normals]
        size = len(SENSED_STATE_NAMES) + _N_FILTERS + _N_MISC + HEIGHT_REFERENCE + len(BIAS_NAMES)
        self._sample = self.DeclareCacheEntry(
            "sensed sample and the state after it",
            ValueProducer(allocate=AbstractValue.Make(BasicVector(size)).Clone,
                          calc=self._calc_sample),
            # inputs, state and the seed, not the time (as PhaseStateFeatures' output)
            prerequisites_of_calc={self.all_input_ports_ticket(), self.xd_ticket(),
                                   self.all_parameters_ticket()})
        self._parts = np.cumsum([len(SENSED_STATE_NAMES), _N_FILTERS, _N_MISC,
                                 HEIGHT_REFERENCE])
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self._output = self.DeclareVectorOutputPort(
            "phase.sensed", len(SENSED_STATE_NAMES), self._calc_state,
            prerequisites_of_calc={self._sample.ticket()})
        self.DeclareStateOutputPort("phase.sensed_sampled", self._sampled)
        self.set_name(name)

    # ------------------------------------------------------------------ noise
    @property
    def sensors(self) -> SensorModel:
        """The sensor figures (read-only)."""
        return self._sensors

    def set_seed(self, context: Context, seed: int) -> None:
        """Set the ``seed`` parameter of ``context`` (this system's; >= 0). A context whose
        biases were latched keeps them until its next initialisation."""
        seed = check_scalar(seed, "seed", kind=int, low=0, high=2**53)
        context.get_mutable_numeric_parameter(self._seed).SetAtIndex(0, float(seed))

    def _seed_of(self, context: Context) -> int:
        return int(context.get_numeric_parameter(self._seed).GetAtIndex(0))

    def _draw_bias(self, context: Context) -> np.ndarray:
        if self._noise_input:
            return np.array(self._bias.Eval(context), float)
        return np.random.default_rng([self._seed_of(context), 0]).standard_normal(
            len(BIAS_NAMES))

    def _draw_noise(self, context: Context, step: int) -> np.ndarray:
        if self._noise_input:
            return np.asarray(self._noise.Eval(context), float)
        rng = np.random.default_rng([self._seed_of(context), 1, step])
        z = np.empty(len(NOISE_NAMES))
        z[:_VIB_FLOOR] = rng.standard_normal(_VIB_FLOOR)
        z[_VIB_FLOOR] = (rng.chisquare(self._m) / self._m - 1.0) / np.sqrt(2.0 / self._m)
        z[_LOAD_NOISE] = rng.standard_normal()
        return z

    # ------------------------------------------------------------------ events
    def _initialize(self, context: Context, discrete_state: DiscreteValues) -> None:
        """Simulator initialisation: latch the episode's biases; the filters start empty."""
        for index, size in ((self._filters, _N_FILTERS), (self._refs, HEIGHT_REFERENCE),
                            (self._sampled, len(SENSED_STATE_NAMES))):
            discrete_state.set_value(index, np.zeros(size))
        misc = np.zeros(_N_MISC)
        misc[_HAS_BIAS] = 1.0
        discrete_state.set_value(self._misc, misc)
        discrete_state.set_value(self._biases, self._draw_bias(context))

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        """Keep this sample's filter values, scalars, references, biases and the sample."""
        out, filters, misc, refs, bias = np.split(self._sample.Eval(context).value(),
                                                  self._parts)
        discrete_state.set_value(self._filters, filters)
        discrete_state.set_value(self._misc, misc)
        discrete_state.set_value(self._refs, refs)
        discrete_state.set_value(self._biases, bias)
        discrete_state.set_value(self._sampled, out)

    def _calc_sample(self, context: Context, value: AbstractValue) -> None:
        value.get_mutable_value().SetFromVector(np.concatenate(self._compute(context)))

    def _calc_state(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._sample.Eval(context).value()[:len(SENSED_STATE_NAMES)])

    # ------------------------------------------------------------------ the sample
    def _compute(self, context: Context):
        """This sample's state (22,) and the Context's values after it (filters, scalars,
        height references, biases)."""
        prev = context.get_discrete_state(self._filters).value()
        misc = context.get_discrete_state(self._misc).value().copy()
        refs = context.get_discrete_state(self._refs).value().copy()
        started, step = misc[_STARTED] > 0.5, int(misc[_STEP])
        bias_z = (context.get_discrete_state(self._biases).value().copy()
                  if misc[_HAS_BIAS] > 0.5 else self._draw_bias(context))
        z = self._draw_noise(context, step)
        bias = self._bias_std * bias_z
        noise = self._noise_std[:_VIB_CROSS] * z[:_VIB_CROSS]
        left, right, box = (np.asarray(p.Eval(context), float) for p in self._poses)
        c_left, c_right, c_table = (np.asarray(p.Eval(context), float) for p in self._contacts)
        if not np.all(np.isfinite(box)) or not np.any(box[3:]):
            raise ValueError(f"box.pose must be a finite pose with a non-zero quaternion, "
                             f"got {box}")
        filters = np.empty(_N_FILTERS)

        def sense(f: slice | int, x, b: slice | int):
            """Low-pass ``x`` into filter slot(s) ``f`` (``y_0 = x_0``), + bias + noise."""
            p = prev[f] if started else x
            filters[f] = p + self._alpha[f] * (x - p)
            return filters[f] + bias[b] + noise[b]

        R_wb = _box_rotation(box[3:])
        # box tracker: position, orientation error
        p_box = sense(_F_TRACKER, box[:3], _TRACKER)
        rv = bias[_ORIENT] + noise[_ORIENT]
        R_sensed = R_wb @ _rotation(rv)
        out = np.empty(len(SENSED_STATE_NAMES))
        rel_true = {}
        for j, (h, pose) in enumerate((("left", left), ("right", right))):
            # the offline model rebuilds the world palm position from the logged relative one
            # (box + R rel = the palm's, to rounding)
            rel_true[h] = (pose[:3] - box[:3]) @ R_wb
            sensed = sense(_F_HAND[h], pose[:3], _HAND[h])
            out[3 * j:3 * j + 3] = R_sensed.T @ (sensed - p_box)
        forces = []
        for j, (h, c) in enumerate((("left", c_left), ("right", c_right))):
            f, b = _F_TACTILE[h], _TACTILE[h]
            active = c[0] > 0
            force_true = c[1] if active else 0.0
            forces.append(force_true)
            force = sense(f, force_true, b)
            area_true = c[2] if active else 0.0
            pressure_true = force_true / max(area_true, 1e-12) if area_true > 0 else 0.0
            fires = float(sense(f + 1, pressure_true / 1e3, b + 1) > self._fires)
            area = min(max(sense(f + 2, min(area_true, PAD_AREA), b + 2), 0.0), PAD_AREA) * fires
            offset_true = c[3:6] - rel_true[h] if active else np.zeros(3)
            centroid = sense(slice(f + 3, f + 6), offset_true, slice(b + 3, b + 6)) * fires
            k = 6 + 5 * j
            out[k], out[k + 1], out[k + 2:k + 5] = force / FORCE_SCALE, area / AREA_SCALE, centroid
        # tracked height against the mean of the first samples; box x, y
        n_ref = int(misc[_N_REF])
        if n_ref < HEIGHT_REFERENCE:
            refs[n_ref] = p_box[2]
            n_ref += 1
        reference = np.mean(refs[:n_ref])
        out[16], out[17:19] = p_box[2] - reference, p_box[:2]
        # vibration energy from the sensed mean square
        w = np.asarray(self._window.Eval(context), float)[self._rms]
        rms = float(np.sqrt(np.mean(w * w)))
        power = rms ** 2
        if self._sigma > 0:
            power = (power + 2.0 * rms * self._sigma * z[_VIB_CROSS] / np.sqrt(self._m)
                     + self._sigma ** 2 * (np.sqrt(2.0 / self._m) * z[_VIB_FLOOR]))
        energy = ENERGY_POLE * misc[_ENERGY] + (1.0 - ENERGY_POLE) * max(power, 0.0)
        out[19] = energy
        # carried load: m g + m z'' - F_table through a hand contact
        f_table = c_table[1] if c_table[0] > 0 else 0.0
        touching = forces[0] > 0 or forces[1] > 0
        if misc[_TOUCHED] < 0.5:
            if touching:
                misc[_TOUCHED] = 1.0
                misc[_WEIGHT] = (misc[_W_SUM] / misc[_W_COUNT] if misc[_W_COUNT] > 0
                                 else f_table)
            elif step >= FIRST_SAMPLE:
                misc[_W_SUM] += f_table
                misc[_W_COUNT] += 1.0
        z_box = box[2]
        accel = (z_box - 2.0 * misc[_Z1] + misc[_Z2]) / self._period ** 2 if step >= 2 else 0.0
        weight = misc[_WEIGHT]
        load_true = weight + weight / GRAVITY * accel - f_table if touching else 0.0
        p = prev[_F_LOAD] if started else load_true
        filters[_F_LOAD] = p + self._alpha[_F_LOAD] * (load_true - p)
        out[20] = (filters[_F_LOAD] + bias[_LOAD_BIAS]
                   + self._noise_std[_LOAD_NOISE] * z[_LOAD_NOISE]) / FORCE_SCALE
        # box_lift from the robot's own smoothing of the tracked height
        u = misc[_SMOOTH] if started else p_box[2]
        u = u + LIFT_SMOOTHING * (p_box[2] - u)
        out[21] = np.tanh((u - reference) / LIFT_SCALE)
        misc[_STARTED], misc[_STEP], misc[_ENERGY], misc[_SMOOTH] = 1.0, step + 1, energy, u
        misc[_N_REF], misc[_HAS_BIAS] = n_ref, 1.0
        misc[_Z2], misc[_Z1] = misc[_Z1], z_box
        return out, filters, misc, refs, bias_z
