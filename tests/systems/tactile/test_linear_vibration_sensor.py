"""The C++-primitive vibration sensor gives the Python VibrationSensor's numbers."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from systems.tactile import (
    RobotNoise,
    SensorParameters,
    VibrationSensor,
    linear_sensor_matrices,
    make_linear_vibration_sensor,
    make_vibration_sensor,
)


def _run(sensor, forces, rate):
    """Simulate the sensor on a zero-order-held force; log signal and window every sample."""
    builder = DiagramBuilder()
    builder.AddSystem(sensor)
    t = np.arange(len(forces)) / rate
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        np.append(t, t[-1] + 1 / rate), np.vstack([forces, forces[-1:]]).T)))
    builder.Connect(source.get_output_port(), sensor.GetInputPort("pin.contact_force"))
    signal = LogVectorOutput(sensor.GetOutputPort("vibration.signal"), builder, 1 / rate)
    window = LogVectorOutput(sensor.GetOutputPort("vibration.window"), builder, 1 / rate)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(t[-1])
    ctx = simulator.get_context()
    return signal.FindLog(ctx).data()[0], window.FindLog(ctx).data()


@pytest.mark.parametrize("rate", [1000.0, 5000.0])
def test_same_signal_and_window_as_the_python_sensor(rate):
    rng = np.random.default_rng(3)
    forces = rng.normal(size=(300, 3))
    forces[100:, 2] += 4.0  # a contact step
    axis = (0.0, 0.3, 1.0)
    y_py, w_py = _run(VibrationSensor(rate, 0.01, axis=axis), forces, rate)
    y_cpp, w_cpp = _run(make_linear_vibration_sensor(rate, 0.01, axis=axis), forces, rate)
    assert np.max(np.abs(y_py)) > 1.0  # the step is seen
    assert_allclose(y_cpp, y_py, rtol=0, atol=1e-12 * np.max(np.abs(y_py)))
    assert_allclose(w_cpp, w_py, rtol=0, atol=1e-12 * np.max(np.abs(y_py)))


def test_shift_register_matrices():
    A, B, C, D = linear_sensor_matrices(SensorParameters(), 1e-3, 4)
    assert A.shape == (9, 9) and B.shape == (9, 1) and C.shape == (5, 9) and D.shape == (5, 1)
    assert_allclose(A[5:8, 6:9], np.eye(3))  # window entries shift towards the oldest
    assert_allclose(C[0], np.eye(9)[8])  # the signal is the newest window entry
    assert not D.any()


def test_factory_picks_the_python_sensor_when_needed_and_bad_input():
    assert isinstance(make_vibration_sensor(1000.0, axis=None), VibrationSensor)
    assert isinstance(make_vibration_sensor(1000.0, robot_noise=RobotNoise()), VibrationSensor)
    assert isinstance(
        make_vibration_sensor(1000.0, params=SensorParameters(noise_std=0.1)), VibrationSensor
    )
    assert not isinstance(make_vibration_sensor(1000.0), VibrationSensor)
    with pytest.raises(ValueError, match="axis"):
        make_linear_vibration_sensor(1000.0, axis=None)
    with pytest.raises(ValueError, match="axis"):
        make_linear_vibration_sensor(1000.0, axis=(0.0, 0.0))
    with pytest.raises(ValueError, match="rate_hz"):
        make_linear_vibration_sensor(0.0)
    with pytest.raises(ValueError, match="window"):
        make_linear_vibration_sensor(1000.0, window_seconds=1e-5)
