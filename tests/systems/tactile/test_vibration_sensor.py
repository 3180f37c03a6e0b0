"""VibrationSensor: the discrete filter against its continuous model, the window and noise, and
stroking ridged plates with a compliant pin on an xyz gantry
(``diagrams.tactile.gantry_stroke``)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from diagrams.tactile import gantry_stroke, ridge_plate, sinusoidal_ridges
from models.tactile import magnitude_spectrum, spectral_correlation, spectral_peak
from systems.contact import PinContactForce
from systems.tactile import (
    RobotNoise,
    SensorParameters,
    VibrationSensor,
    discrete_sensor_matrix,
    frequency_response,
    robot_hum,
    sensor_state_space,
    simulate_sensor,
)


# ------------------------------------------------------------------ helpers
def step_sensor(sensor, forces, robot=None):
    """Drive a bare sensor sample by sample with fixed inputs; return the signal per sample."""
    ctx = sensor.CreateDefaultContext()
    out = []
    for k, F in enumerate(forces):
        sensor.get_input_port(0).FixValue(ctx, np.asarray(F, float))
        if robot is not None:
            sensor.get_input_port(1).FixValue(ctx, [robot[k]])
        ctx.SetTime(k * sensor.period)
        ctx.SetDiscreteState(sensor.EvalUniquePeriodicDiscreteUpdate(ctx))
        out.append(sensor.GetOutputPort("vibration.signal").Eval(ctx)[0])
    return np.array(out), ctx


def amplitude_at(signal, period, f):
    """Steady-state amplitude of the component at f (second half of the record)."""
    y = signal[len(signal) // 2 :]
    t = np.arange(len(y)) * period
    return 2 * np.abs(np.mean(y * np.exp(-2j * np.pi * f * t)))


# ------------------------------------------------------------------ the filter
def test_state_space_is_the_documented_cascade():
    params = SensorParameters()
    f = np.array([7.0, 200.0, 1500.0, 4000.0])
    s = 2j * np.pi * f
    wp, wm, wh = (2 * np.pi * params.pin_frequency_hz, 2 * np.pi * params.membrane_frequency_hz,
                  2 * np.pi * params.highpass_hz)
    cascade = (wp**2 / (s**2 + 2 * params.pin_damping * wp * s + wp**2)
               * wm**2 / (s**2 + 2 * params.membrane_damping * wm * s + wm**2)
               * s / (s + wh) * params.gain)
    assert_allclose(frequency_response(params, f), cascade, rtol=1e-10)
    assert sensor_state_space(params)[0].shape == (5, 5)


def test_discrete_filter_matches_continuous_model_in_the_passband():
    params = SensorParameters()
    period = 1e-4
    freqs = np.array([20.0, 50.0, 100.0, 300.0, 1000.0])
    H = frequency_response(params, freqs)
    n = int(1.0 / period)
    t = np.arange(n) * period
    measured = [amplitude_at(simulate_sensor(np.sin(2 * np.pi * f * t), period), period, f)
                for f in freqs]
    # passband and high-pass corner within 3 %; the 1 kHz pin resonance (Q = 10) within 10 %
    assert_allclose(measured[:4], np.abs(H[:4]), rtol=0.03)
    assert measured[4] == pytest.approx(abs(H[4]), rel=0.10)
    # the documented shape: -3 dB at 20 Hz, flat 50-100 Hz, resonance gain ~ 1 / (2 zeta) at 1 kHz
    assert measured[0] == pytest.approx(1 / np.sqrt(2), rel=0.03)
    assert_allclose(measured[1:3], 1.0, atol=0.08)
    assert 8.0 < measured[4] < 12.0


def test_no_dc_and_contact_transient_at_1khz():
    """At the plant's 1 kHz (bimanual box), making contact gives a transient that dies out."""
    sensor = VibrationSensor(rate_hz=1000.0, window_seconds=0.05)
    forces = np.zeros((400, 3))
    forces[100:, 2] = 5.0  # contact made at sample 100 with 5 N
    y, _ = step_sensor(sensor, forces)
    assert np.all(y[:100] == 0.0)
    assert np.max(np.abs(y[100:110])) > 1.0  # the making-contact event is seen (>20% of 5 N)
    assert np.max(np.abs(y[-50:])) < 0.05 * 5.0  # constant load is not (high-pass)
    assert np.all(np.isfinite(y))


def test_system_matches_offline_filter_and_window_is_oldest_first(rng):
    sensor = VibrationSensor(rate_hz=5000.0, window_seconds=0.01, axis=(0.0, 0.0, 2.0))
    assert sensor.window_size == 50
    forces = rng.normal(size=(180, 3))
    y, ctx = step_sensor(sensor, forces)
    assert_allclose(y, simulate_sensor(forces[:, 2], 1 / 5000.0), rtol=1e-12, atol=1e-14)
    window = sensor.GetOutputPort("vibration.window").Eval(ctx)
    assert_allclose(window, y[-50:], rtol=0, atol=0)
    # |F| sensing
    sensor_norm = VibrationSensor(rate_hz=5000.0, window_seconds=0.01, axis=None)
    y_norm, _ = step_sensor(sensor_norm, forces)
    assert_allclose(y_norm, simulate_sensor(np.linalg.norm(forces, axis=1), 1 / 5000.0))


def test_oversampling_brings_the_membrane_resonance_closer():
    """Near Nyquist, single-step Tustin compresses the response; 4 sub-steps recover the model
    (times the sinc droop of holding the input over each sample)."""
    params = SensorParameters()
    period = 1e-4
    t = np.arange(int(0.2 / period)) * period
    for f in (2500.0, 3000.0):
        H = frequency_response(params, [f])
        expected = abs(H[0]) * np.sinc(f * period)
        u = np.sin(2 * np.pi * f * t)
        single = amplitude_at(simulate_sensor(u, period, params, oversample=1), period, f)
        four = amplitude_at(simulate_sensor(u, period, params, oversample=4), period, f)
        assert abs(single / expected - 1) > 0.3
        assert four == pytest.approx(expected, rel=0.03)
    M = discrete_sensor_matrix(params, period, 4)
    assert M.shape == (6, 6)
    assert np.max(np.abs(np.linalg.eigvals(M[:5, :5]))) < 1.0  # stable


def test_robot_noise_is_deterministic_and_hums_at_its_fundamental():
    noise = RobotNoise(hum_fundamental_hz=120.0, hum_amplitudes=(0.05, 0.01), broadband_std=0.002,
                       seed=3)
    forces = np.zeros((2000, 3))
    ya, _ = step_sensor(VibrationSensor(5000.0, robot_noise=noise), forces)
    yb, _ = step_sensor(VibrationSensor(5000.0, robot_noise=noise), forces)
    yc, _ = step_sensor(
        VibrationSensor(5000.0, robot_noise=RobotNoise(hum_amplitudes=(0.05, 0.01), seed=4)),
        forces,
    )
    assert_allclose(ya, yb, rtol=0, atol=0)
    assert not np.allclose(ya, yc)
    t = np.arange(2000) / 5000.0
    f, S = magnitude_spectrum(t, ya, 0.1)
    assert spectral_peak(f, S) == pytest.approx(120.0, rel=0.01)
    assert amplitude_at(ya, 1 / 5000.0, 120.0) == pytest.approx(0.05, rel=0.1)
    # the hum function itself: amplitude and period
    h = robot_hum(t, noise)
    assert_allclose(h, robot_hum(t + 1 / 120.0, noise), atol=1e-12)
    assert np.max(np.abs(h)) <= 0.06 + 1e-12
    # the external robot.vibration input adds to the force
    y_ext, _ = step_sensor(VibrationSensor(5000.0), forces, robot=np.sin(2 * np.pi * 200 * t))
    assert amplitude_at(y_ext, 1 / 5000.0, 200.0) == pytest.approx(1.0, rel=0.05)


def test_sensor_noise_std():
    params = SensorParameters(noise_std=0.01)
    y, _ = step_sensor(VibrationSensor(5000.0, params=params), np.zeros((3000, 3)))
    assert np.std(y) == pytest.approx(0.01, rel=0.1)


def test_bad_parameters():
    with pytest.raises(ValueError, match="rate_hz"):
        VibrationSensor(rate_hz=0.0)
    with pytest.raises(ValueError, match="window_seconds"):
        VibrationSensor(rate_hz=1000.0, window_seconds=-1.0)
    with pytest.raises(ValueError, match="at least one sample"):
        VibrationSensor(rate_hz=1000.0, window_seconds=1e-5)
    with pytest.raises(ValueError, match="axis"):
        VibrationSensor(rate_hz=1000.0, axis=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="axis"):
        VibrationSensor(rate_hz=1000.0, axis=(0.0, 1.0))
    with pytest.raises(ValueError, match="oversample"):
        VibrationSensor(rate_hz=1000.0, oversample=0)
    with pytest.raises(ValueError, match="membrane_damping"):
        SensorParameters(membrane_damping=0.0)
    with pytest.raises(ValueError, match="noise_std"):
        SensorParameters(noise_std=-1.0)
    with pytest.raises(ValueError, match="hum_fundamental_hz"):
        RobotNoise(hum_fundamental_hz=-5.0)
    with pytest.raises(ValueError, match="force"):
        simulate_sensor(np.zeros((3, 3)), 1e-3)


# ------------------------------------------------------------------ stroking textures
def test_pin_contact_force_and_unknown_body(tmp_path):
    t, _, F = gantry_stroke(tmp_path, "flat", lambda x: 0.0 * x, duration=0.1)
    steady = t > 0.1
    assert np.mean(F[2, steady]) == pytest.approx(0.05 * 9.81, rel=0.05)  # the pin's weight
    # sliding friction opposes the +x stroke: -mu N
    assert np.mean(F[0, steady]) == pytest.approx(-0.3 * 0.05 * 9.81, rel=0.1)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3), builder)
    plant.Finalize()
    with pytest.raises(ValueError, match="'tactile_pin'"):
        PinContactForce(plant, "tactile_pin")


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"speed": 0.0}, "speed"), ({"dt": -1e-4}, "dt"), ({"rate": 0.0}, "rate"),
    ({"duration": 0.0}, "duration"), ({"settle": -0.01}, "settle"),
    ({"pin_radius": 0.0}, "pin_radius"), ({"pin_mass": -1.0}, "pin_mass"),
])
def test_gantry_stroke_bad_input_names_the_argument(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        gantry_stroke(tmp_path, "bad", sinusoidal_ridges(0.002), **kwargs)


def test_ridge_plate_is_watertight_and_refuses_relief_through_its_bottom(tmp_path):
    import trimesh

    path = ridge_plate(tmp_path / "ok.obj", sinusoidal_ridges(0.002), length=0.01)
    mesh = trimesh.load(path, force="mesh")
    assert mesh.is_watertight
    assert_allclose(mesh.bounds, [[-0.005, -0.002, -0.005], [0.005, 0.002, 3e-5]], atol=1e-9)
    with pytest.raises(ValueError, match="above the bottom"):
        ridge_plate(tmp_path / "deep.obj", sinusoidal_ridges(0.002, amplitude=0.006),
                    length=0.01)
    with pytest.raises(ValueError, match="dx"):
        ridge_plate(tmp_path / "dx.obj", sinusoidal_ridges(0.002), dx=0.0)


def test_ridges_give_spectral_peak_at_speed_over_period_and_textures_separate(tmp_path):
    """Fast variant (dt = 2e-4 s, 5 kHz, 0.4 s strokes at 0.1 m/s): ridges of 2 mm and 4 mm."""
    speed = 0.1
    spectra = {}
    for period in (0.002, 0.004):
        t, y, _ = gantry_stroke(tmp_path, f"ridges_{period * 1e3:.0f}mm",
                                sinusoidal_ridges(period), speed=speed)
        f, S = magnitude_spectrum(t, y, t_start=0.1)
        spectra[period] = S
        assert spectral_peak(f, S) == pytest.approx(speed / period, rel=0.03)
    assert spectral_correlation(f, spectra[0.002], spectra[0.004]) < 0.8


@pytest.mark.slow
def test_textures_at_10khz_with_robot_noise(tmp_path):
    """Slow variant: dt = 1e-4 s, 10 kHz, two speeds, a two-scale texture and robot noise."""
    noise = RobotNoise(hum_fundamental_hz=170.0, hum_amplitudes=(0.005, 0.002), seed=1)
    textures = {
        "ridges_2mm": sinusoidal_ridges(0.002),
        "ridges_4mm": sinusoidal_ridges(0.004),
        "two_scale": lambda x: sinusoidal_ridges(0.003, 2e-5)(x)
        + sinusoidal_ridges(0.0075, 2e-5)(x),
    }
    for speed in (0.06, 0.1):
        spectra = {}
        for name, h in textures.items():
            t, y, _ = gantry_stroke(tmp_path, f"{name}_{speed}", h, speed=speed, dt=1e-4,
                                    rate=10000.0,
                             duration=0.5, robot_noise=noise)
            f, S = magnitude_spectrum(t, y, t_start=0.1)
            spectra[name] = S
            if name.startswith("ridges"):
                period = 0.002 if name == "ridges_2mm" else 0.004
                assert spectral_peak(f, S, fmax=150.0) == pytest.approx(speed / period, rel=0.03)
        names = list(spectra)
        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                assert spectral_correlation(f, spectra[names[i]], spectra[names[j]]) < 0.8
