"""The tactile bench: the pin stroked across textured plates in the full station."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import welch

from diagrams.tactile import StrokeConfig, StrokeRig, run_stroke, stroke_scenario


def peak_frequency(x: np.ndarray, rate: float, fmin: float = 3.0) -> float:
    """Frequency of the largest spectral peak (Hann window, 16x zero padding)."""
    x = x - x.mean()
    n = len(x)
    spectrum = np.abs(np.fft.rfft(x * np.hanning(n), 16 * n))
    f = np.fft.rfftfreq(16 * n, 1.0 / rate)
    spectrum[f < fmin] = 0.0
    return float(f[np.argmax(spectrum)])


@pytest.fixture(scope="module")
def strokes():
    return {p: run_stroke(StrokeConfig(plate=p)) for p in ("ridges_2mm", "ridges_4mm")}


@pytest.mark.parametrize("plate, period", [("ridges_2mm", 2e-3), ("ridges_4mm", 4e-3)])
def test_ridges_give_a_peak_at_speed_over_period(strokes, plate, period):
    stroke = strokes[plate]
    speed = StrokeConfig().speed
    assert_allclose(peak_frequency(stroke.stroke_samples(), stroke.rate_hz), speed / period,
                    rtol=0.03)
    # the pin presses with a bounded, positive mean load while stroking
    a, b = stroke.stroke_window
    fz = stroke.force[(stroke.t_sensor > a) & (stroke.t_sensor < b), 2]
    assert 0.2 < fz.mean() < 10.0


def test_two_textures_are_separable(strokes):
    """Spectral correlation: Pearson correlation of the two power spectral densities (Welch,
    5 Hz - 1 kHz)."""
    spectra = []
    for stroke in strokes.values():
        f, p = welch(stroke.stroke_samples(), fs=stroke.rate_hz, nperseg=1024)
        spectra.append(p[(f > 5) & (f < 1000)])
    assert np.corrcoef(*spectra)[0, 1] < 0.8


def test_the_pin_follows_the_commanded_straight_line(strokes):
    stroke = strokes["ridges_2mm"]
    a, b = stroke.stroke_window
    moving = (stroke.t > a + 0.1) & (stroke.t < b)
    velocity = np.gradient(stroke.pin[moving, 0], stroke.t[moving])
    assert_allclose(np.median(velocity), StrokeConfig().speed, rtol=0.05)
    assert np.ptp(stroke.pin[moving, 1]) < 1e-3


def test_stroke_scenario_checks_the_plate_name():
    with pytest.raises(ValueError, match="no plate named 'velvet'"):
        stroke_scenario(StrokeConfig(plate="velvet"))


def test_rig_strokes_match_a_station_built_for_each_stroke():
    """StrokeRig (one build, a fresh Context per stroke) gives the signal of a station built for
    that stroke's start, and the same stroke twice gives the same signal."""
    config = StrokeConfig(plate="mosaic", start=(-0.012, 0.004), length=0.008, press_time=0.03,
                          settle_time=0.02, lift_time=0.0, approach_height=3e-4,
                          press_depth=1e-3)
    fresh = run_stroke(config)
    rig = StrokeRig("mosaic", first=StrokeConfig(plate="mosaic", start=(-0.012, -0.006)))
    a, b = rig.run(config), rig.run(config)
    assert len(a.vibration) == len(fresh.vibration) == round(config.duration * 5000) + 1
    assert_allclose(a.vibration, b.vibration, rtol=0, atol=0)
    scale = np.abs(fresh.vibration).max()
    assert scale > 1e-3
    assert np.abs(a.vibration - fresh.vibration).max() < 0.02 * scale
    fz = a.force[a.t_sensor > config.stroke_window[0], 2]
    assert 0.2 < fz.mean() < 1.5  # the 1 mm press on the 500 N/m pin spring


def test_robot_vibration_added_offline_equals_the_sensor_in_the_loop():
    """The sensor is linear: noise-free signal + simulate_sensor(robot hum) equals the signal of a
    VibrationSensor with the hum in the loop (what the data set relies on)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from systems.tactile import RobotNoise, VibrationSensor, robot_hum, simulate_sensor

    rate, n = 5000.0, 600
    t = np.arange(n) / rate
    force = 0.5 + 0.05 * np.random.default_rng(0).standard_normal(n)
    noise = RobotNoise(hum_fundamental_hz=111.0, hum_amplitudes=(0.01, 0.004), broadband_std=0.0,
                       seed=5)
    builder = DiagramBuilder()
    src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        t, np.vstack([np.zeros((2, n)), force[None]]))))
    sensor = builder.AddSystem(VibrationSensor(rate, robot_noise=noise))
    builder.Connect(src.get_output_port(), sensor.GetInputPort("pin.contact_force"))
    log = LogVectorOutput(sensor.GetOutputPort("vibration.signal"), builder, 1.0 / rate)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(t[-1])
    in_loop = log.FindLog(sim.get_context()).data()[0]
    offline = simulate_sensor(force, 1.0 / rate) + simulate_sensor(robot_hum(t, noise), 1.0 / rate)
    # the logged signal lags the input by one sample (the sensor's output is its state)
    assert in_loop[0] == 0.0
    assert_allclose(in_loop[1:], offline[: len(in_loop) - 1], rtol=0,
                    atol=1e-9 * np.abs(offline).max())


def test_speed_ramp_is_smooth_and_the_window_starts_at_full_speed():
    """With ``accel_time`` the commanded pin speed rises continuously (min-jerk) from 0 to
    ``speed``; the constant-speed window starts at the ramp's end and covers the rest."""
    from diagrams.scenario import load_scenario
    from diagrams.tactile import pin_offset, stroke_poses
    from diagrams.tactile._stroke import _plate

    config = StrokeConfig(plate="ridges_2mm", length=0.03, speed=0.24, accel_time=0.02,
                          press_time=0.02, settle_time=0.02, lift_time=0.0)
    a, b = config.stroke_window
    assert a == pytest.approx(0.06)
    assert b - a == pytest.approx((0.03 - 0.5 * 0.24 * 0.02) / 0.24)
    dt = 1e-4
    plate = _plate(load_scenario("tactile_bench"), "ridges_2mm")
    t, poses = stroke_poses(config, plate, pin_offset("hand_sprung_pin.sdf"), dt)
    speed = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1) / dt
    tm = 0.5 * (t[1:] + t[:-1])
    assert np.max(np.abs(np.diff(speed))) < 0.24 * 3 * dt / 0.02  # no step: bounded accel.
    assert_allclose(speed[(tm > a + 1e-3) & (tm < b - 1e-3)], 0.24, rtol=1e-6)
    assert_allclose(speed[tm < 0.04 - 1e-3], 0.0, atol=1e-9)
    with pytest.raises(ValueError, match="accel_time"):
        StrokeConfig(length=0.001, speed=0.24, accel_time=0.02)
