"""The in-loop motion-tied robot vibration equals the offline model through the sensor."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from systems.tactile import MotionVibration, simulate_sensor

RATE = 5000.0
T = 1.0 / RATE


def _reference(qdot, k, harmonics, phi0, psi, hum, noise, white, fade=0.05):
    """The module docstring's equations in numpy, then the sensor offline."""
    speed = np.abs(qdot)
    phi = phi0[None] + 2 * np.pi * k * np.cumsum(speed, axis=0) * T
    f = np.minimum(speed / fade, 1.0)
    h = sum(a * (f * np.sin((i + 1) * phi + psi[i])).sum(1) for i, a in enumerate(harmonics))
    u = hum * h + noise * speed.sum(1) * white[: len(speed)]
    return simulate_sensor(u, T)


def test_in_loop_vibration_is_the_offline_model_through_the_sensor():
    rng = np.random.default_rng(3)
    n_joints, n = 3, 1500
    t = np.arange(n) * T
    qdot = np.column_stack([0.3 * np.sin(2 * np.pi * 2 * t + j) + 0.1 * j for j in range(n_joints)])
    phi0 = rng.uniform(0, 2 * np.pi, n_joints)
    psi = rng.uniform(0, 2 * np.pi, (2, n_joints))
    builder = DiagramBuilder()
    # a zero-order hold of the samples: the system reads sample i at t_i
    src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        np.r_[t, t[-1] + T], np.vstack([qdot, qdot[-1:]]).T)))
    vib = builder.AddSystem(MotionVibration(n_joints, RATE, 0.01, 380.0, (1.0, 0.5), phi0, psi,
                                            0.2, 0.05, seed=7))
    builder.Connect(src.get_output_port(), vib.GetInputPort("arm.velocity"))
    log = LogVectorOutput(vib.GetOutputPort("robot.signal"), builder, T)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo((n - 0.5) * T)
    y = log.FindLog(sim.get_context()).data()[0]
    white = np.random.default_rng(7).standard_normal(n)
    ref = _reference(qdot, 380.0, (1.0, 0.5), phi0, psi, 0.2, 0.05, white)
    # the sample logged at t_i is the output of the update at t_(i-1): one sample of lag, as the
    # data set's offline robot vibration (np.r_[0, simulate_sensor(u)[:-1]]) has
    assert y.std() > 0.05
    assert y[0] == 0.0
    assert_allclose(y[1:], ref[:len(y) - 1], rtol=1e-9, atol=1e-12)


def test_window_is_the_last_samples_of_the_signal():
    builder = DiagramBuilder()
    vib = builder.AddSystem(MotionVibration(1, RATE, 0.004, 380.0, (1.0,), [0.0], [[0.0]],
                                            0.1, 0.02, seed=1))
    src = builder.AddSystem(TrajectorySource(PiecewisePolynomial(np.array([[0.4]]))))
    builder.Connect(src.get_output_port(), vib.GetInputPort("arm.velocity"))
    log = LogVectorOutput(vib.GetOutputPort("robot.signal"), builder, T)
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.0305)
    ctx = vib.GetMyContextFromRoot(sim.get_context())
    window = vib.GetOutputPort("robot.window").Eval(ctx)
    y = log.FindLog(sim.get_context()).data()[0]
    assert vib.window_size == 20
    # the window holds the newest sample (updated at the last time), the log its predecessors
    assert_allclose(window[:-1], y[-19:])


def test_bad_arguments_name_themselves():
    with pytest.raises(ValueError, match="start_phases"):
        MotionVibration(2, RATE, 0.01, 380.0, (1.0,), [0.0], [[0.0, 0.0]], 0.1, 0.0)
    with pytest.raises(ValueError, match="hum_amplitude"):
        MotionVibration(1, RATE, 0.01, 380.0, (1.0,), [0.0], [[0.0]], -0.1, 0.0)
