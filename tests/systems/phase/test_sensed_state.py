"""SensedPhaseState against the offline sensed state of models.phase._sensing.

The online system is fed, sample by sample, the inputs a station would give for a SYNTHETIC
demonstration (models.phase.make_synthetic_demonstrations: the station's log layout) and, on
its ``sensor.noise`` / ``sensor.bias`` inputs, the very standard normals the offline
``sensed_states`` draws from its seeded generator (replayed in the offline draw order). Every
column then equals the offline one to rounding, except the three documented differences
(the height reference of the first 10 samples and ``box_lift`` with it, and the carried
load's inertial term one sample late), which are checked against their documented definition
and bounded against the offline value.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.dmp import quat_to_matrix
from models.phase import FIRST_SAMPLE, LIFT_SCALE, make_synthetic_demonstrations
from models.phase._sensing import (
    GRAVITY,
    HEIGHT_REFERENCE,
    LIFT_SMOOTHING,
    SENSED_STATE_NAMES,
    SensorModel,
    low_pass,
    sensed_states,
)
from systems.phase import SensedPhaseState
from systems.phase._sensed_state import BIAS_NAMES, NOISE_NAMES

DT, WINDOW, RMS = 0.01, 25, 5
PAIRS = ("contact.left_hand.box", "contact.right_hand.box", "contact.box.table")
HEIGHT, LOAD, LIFT = (SENSED_STATE_NAMES.index(n) for n in ("box_height", "carried_load",
                                                            "box_lift"))
EXACT = [i for i in range(len(SENSED_STATE_NAMES)) if i not in (HEIGHT, LOAD, LIFT)]


@pytest.fixture(scope="module")
def demo():
    d = dict(make_synthetic_demonstrations(1, 700, DT, 3)[0])
    rng = np.random.default_rng(12)
    # vibration windows whose RMS over the samples before the newest is the logged RMS
    d["windows"] = rng.normal(0.0, 0.05, (len(d["t"]), WINDOW)) * (1.0 + 20.0 * (
        d["contact.left_hand.box"][:, :1] > 0))
    d["vibration"] = np.sqrt(np.mean(d["windows"][:, -RMS - 1:-1] ** 2, axis=1))
    R = quat_to_matrix(d["box_pose"][:, 3:])
    for h in ("left", "right"):  # world palm poses whose box-frame position is the logged one
        world = d["box_pose"][:, :3] + np.einsum("tij,tj->ti", R, d[f"{h}_rel"])
        d[f"{h}_pose"] = np.hstack([world, np.tile([1.0, 0, 0, 0], (len(world), 1))])
    return d


def offline_normals(n: int, sensors: SensorModel, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The standard normals ``sensed_states(demo, sensors, seed)`` draws, in its order, laid
    out as the system's ``sensor.bias`` (25) and ``sensor.noise`` (n, 27) inputs."""
    rng = np.random.default_rng(seed)
    bias, noise = np.zeros(len(BIAS_NAMES)), np.zeros((n, len(NOISE_NAMES)))

    def measure(name, slot, width):
        s = sensors.spec(name)
        shape = (width,) if width > 1 else ()
        if s.bias_std > 0:
            bias[slot] = rng.standard_normal(shape)
        if s.noise_std > 0:
            noise[:, slot] = rng.standard_normal((n, *shape))

    measure("tracker_position", slice(0, 3), 3)
    bias[3:6], noise[:, 3:6] = rng.standard_normal(3), rng.standard_normal((n, 3))
    measure("hand_position", slice(6, 9), 3)
    measure("hand_position", slice(9, 12), 3)
    for base in (12, 18):
        for k, name in enumerate(("wrist_force", "tactile_pressure", "tactile_area")):
            measure(name, base + k, 1)
        measure("tactile_centroid", slice(base + 3, base + 6), 3)
    m = int(round(7000 * DT))
    noise[:, 24] = rng.standard_normal(n)
    noise[:, 25] = (rng.chisquare(m, n) / m - 1.0) / np.sqrt(2.0 / m)
    bias[24], noise[:, 26] = rng.standard_normal(), rng.standard_normal(n)
    return bias, noise


def run_online(system: SensedPhaseState, d: dict, noise=None, bias=None, context=None,
               initialize: bool = True) -> np.ndarray:
    ctx = context if context is not None else system.CreateDefaultContext()
    if bias is not None:
        system.GetInputPort("sensor.bias").FixValue(ctx, bias)
    rows = []
    for k in range(len(d["t"])):
        system.GetInputPort("left_hand.pose").FixValue(ctx, d["left_pose"][k])
        system.GetInputPort("right_hand.pose").FixValue(ctx, d["right_pose"][k])
        system.GetInputPort("box.pose").FixValue(ctx, d["box_pose"][k])
        for p in PAIRS:
            system.GetInputPort(p).FixValue(ctx, d[p][k])
        system.GetInputPort("vibration.window").FixValue(ctx, d["windows"][k])
        if noise is not None:
            system.GetInputPort("sensor.noise").FixValue(ctx, noise[k])
        if k == 0 and initialize:  # what Simulator.Initialize does
            system.ExecuteInitializationEvents(ctx)
        rows.append(system.GetOutputPort("phase.sensed").Eval(ctx).copy())
        ctx.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(ctx))
        # the update keeps the sample it read
        assert_array_equal(system.GetOutputPort("phase.sensed_sampled").Eval(ctx), rows[-1])
    return np.array(rows)


@pytest.mark.parametrize("noise_scale, seed", [(1.0, 5), (3.0, 6)])
def test_online_columns_equal_the_offline_ones_fed_the_same_noise(demo, noise_scale, seed):
    sensors = SensorModel(noise_scale)
    n = len(demo["t"])
    offline = sensed_states(demo, sensors, seed)
    bias, noise = offline_normals(n, sensors, seed)
    system = SensedPhaseState(DT, WINDOW, RMS, sensors, noise_input=True)
    assert system.get_name() == "sensed_state"
    online = run_online(system, demo, noise, bias)
    assert online.shape == offline.shape == (n, 22)
    # the state has content: both hands touch, the taxels fire, the box is lifted
    assert np.all(online[:, [6, 7, 11, 12]].max(axis=0) > 0.1)
    assert online[-1, LIFT] > 0.9
    assert_allclose(online[:, EXACT], offline[:, EXACT], rtol=0, atol=1e-12)
    # height: from sample 9 on the same reference; before, the mean of the samples so far
    r = HEIGHT_REFERENCE - 1
    h = offline[:, HEIGHT]
    assert_allclose(online[r:, HEIGHT], h[r:], rtol=0, atol=1e-12)
    running = np.cumsum(h[:r]) / np.arange(1, r + 1)
    assert_allclose(online[:r, HEIGHT], h[:r] - running, rtol=0, atol=1e-12)
    assert np.all(online[1:r, HEIGHT] != h[1:r])  # really a different reference there
    # box_lift: the smoothed height against the same references
    smooth = np.empty(n)
    acc = h[0]
    for t in range(n):
        acc = acc + LIFT_SMOOTHING * (h[t] - acc)
        smooth[t] = acc
    assert_allclose(online[r:, LIFT], offline[r:, LIFT], rtol=0, atol=1e-12)
    assert_allclose(online[:r, LIFT], np.tanh((smooth[:r] - running) / LIFT_SCALE),
                    rtol=0, atol=1e-12)
    # carried load: the offline definition with the inertial term one sample late ...
    c = [demo[p] for p in PAIRS]
    force = [np.where(x[:, 0] > 0, x[:, 1], 0.0) for x in c]
    touching = (force[0] > 0) | (force[1] > 0)
    first = int(np.argmax(touching))
    assert first > FIRST_SAMPLE
    f_table = np.where(c[2][:, 0] > 0, c[2][:, 1], 0.0)
    weight = np.mean(f_table[FIRST_SAMPLE:first])
    z = demo["box_pose"][:, 2]
    accel = np.zeros(n)
    accel[1:-1] = (z[2:] - 2 * z[1:-1] + z[:-2]) / DT ** 2
    late = np.r_[0.0, accel[:-1]]
    wrist = sensors.spec("wrist_force")
    expected = (low_pass(np.where(touching, weight + weight / GRAVITY * late - f_table, 0.0),
                         30.0, DT) + np.sqrt(2) * wrist.bias_std * bias[24]
                + np.sqrt(2) * wrist.noise_std * noise[:, 26]) / 10.0
    assert_allclose(online[:, LOAD], expected, rtol=0, atol=1e-12)
    # ... so it differs from the offline one by at most the largest step of m z'' (the
    # low-pass has a unit, non-negative impulse response); measured here in units of 10 N
    step = np.abs(weight / GRAVITY * (late - accel) * touching).max() / 10.0
    difference = np.abs(online[:, LOAD] - offline[:, LOAD])
    assert difference.max() <= step + 1e-12
    assert_allclose(online[~touching, LOAD], offline[~touching, LOAD], rtol=0, atol=1e-12)


def test_noise_free_sensors_need_no_noise_and_match_offline(demo):
    sensors = SensorModel(0.0)
    online = run_online(SensedPhaseState(DT, WINDOW, RMS, sensors, seed=3), demo)
    offline = sensed_states(demo, sensors, 0)
    assert_allclose(online[:, EXACT], offline[:, EXACT], rtol=0, atol=1e-12)
    r = HEIGHT_REFERENCE - 1
    assert_allclose(online[r:, [HEIGHT, LIFT]], offline[r:, [HEIGHT, LIFT]], rtol=0, atol=1e-12)


def test_own_noise_is_seeded_reproducible_and_has_the_stated_std(demo):
    system = SensedPhaseState(DT, WINDOW, RMS, SensorModel(1.0), seed=11)
    a = run_online(system, demo)
    assert_array_equal(run_online(system, demo), a)  # a new default context: the same run
    other = system.CreateDefaultContext()
    system.set_seed(other, 12)
    b = run_online(system, demo, context=other)
    assert not np.allclose(a, b)
    # without the initialisation event the first update latches the same biases
    assert_array_equal(run_online(system, demo, initialize=False), a)
    # the same seed in another system instance gives the same run (no process-wide state)
    assert_array_equal(run_online(SensedPhaseState(DT, WINDOW, RMS, seed=11), demo), a)
    # the tracker's x: the filter is linear, so the run minus the noise-free one is the bias
    # plus the white noise (1 mm) at every sample
    clean = sensed_states(demo, SensorModel(0.0), 0)
    err = a[:, 17] - clean[:, 17]
    assert_allclose(np.std(err), 1e-3, rtol=0.1)
    assert abs(np.mean(err)) < 3 * 1.5e-3


def test_bad_construction_raises():
    with pytest.raises(ValueError, match="period"):
        SensedPhaseState(0.0, WINDOW, RMS)
    with pytest.raises(ValueError, match="rms_samples"):
        SensedPhaseState(DT, WINDOW, WINDOW)
    with pytest.raises(ValueError, match="window_size"):
        SensedPhaseState(DT, 1, 1)
    with pytest.raises(ValueError, match="sensors"):
        SensedPhaseState(DT, WINDOW, RMS, sensors=1.0)
    with pytest.raises(ValueError, match="seed"):
        SensedPhaseState(DT, WINDOW, RMS, seed=-1)
    with pytest.raises(TypeError, match="noise_input"):
        SensedPhaseState(DT, WINDOW, RMS, noise_input="yes")
    system = SensedPhaseState(DT, WINDOW, RMS)
    with pytest.raises(ValueError, match="seed"):
        system.set_seed(system.CreateDefaultContext(), 0.5)


def test_bad_box_pose_raises_naming_the_port():
    system = SensedPhaseState(DT, WINDOW, RMS)
    ctx = system.CreateDefaultContext()
    for name in ("left_hand.pose", "right_hand.pose"):
        system.GetInputPort(name).FixValue(ctx, [0.6, 0.2, 0.9, 1, 0, 0, 0])
    for p in PAIRS:
        system.GetInputPort(p).FixValue(ctx, np.zeros(15))
    system.GetInputPort("vibration.window").FixValue(ctx, np.zeros(WINDOW))
    system.GetInputPort("box.pose").FixValue(ctx, [0.6, 0, 0.8, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="box.pose"):
        system.GetOutputPort("phase.sensed").Eval(ctx)
