"""PhaseStateFeatures against the offline state builder of models.phase."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.phase import PAIRS, contact_flag, relative_positions, vibration_energy
from systems.phase import PhaseStateFeatures

WINDOW, RMS = 50, 10


def test_online_rows_equal_the_offline_definitions():
    rng = np.random.default_rng(4)
    n = 12
    system = PhaseStateFeatures(0.01, WINDOW, RMS)
    assert system.get_name() == "phase_state"
    ctx = system.CreateDefaultContext()
    yaw = np.radians(10.0)
    box0 = np.array([0.6, 0.0, 0.07, np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
    left = np.array([0.6, 0.2, 0.1, 1, 0, 0, 0])
    right = np.array([0.6, -0.2, 0.1, 1, 0, 0, 0])
    forces = np.array([0.0, 0.3, 0.7, 0.2, 0.04, 0.6, 1.0, 0.0, 0.6, 0.6, 0.01, 2.0])
    contacts = np.zeros((n, 15))
    contacts[:, 0], contacts[:, 1] = forces > 0, forces
    windows = rng.normal(size=(n, WINDOW))
    heights = np.linspace(0.0, 0.02, n)
    system.GetInputPort("left_hand.pose").FixValue(ctx, left)
    system.GetInputPort("right_hand.pose").FixValue(ctx, right)
    system.GetInputPort(PAIRS[0]).FixValue(ctx, np.zeros(15))
    system.GetInputPort(PAIRS[2]).FixValue(ctx, np.zeros(15))
    rows = []
    for k in range(n):
        box = box0.copy()
        box[2] += heights[k]
        system.GetInputPort("box.pose").FixValue(ctx, box)
        system.GetInputPort(PAIRS[1]).FixValue(ctx, contacts[k])
        system.GetInputPort("vibration.window").FixValue(ctx, windows[k])
        if k == 0:  # what Simulator.Initialize does
            system.ExecuteInitializationEvents(ctx)
        rows.append(system.GetOutputPort("phase.state").Eval(ctx).copy())
        values = system.EvalUniquePeriodicDiscreteUpdate(ctx)
        ctx.SetDiscreteState(values)
        # the update keeps the sample it read: a logger sees it without a new computation
        assert_array_equal(system.GetOutputPort("phase.state_sampled").Eval(ctx), rows[-1])
    rows = np.array(rows)
    rms = np.sqrt(np.mean(windows[:, -RMS - 1 : -1] ** 2, axis=1))
    assert_allclose(rows[:, 13], vibration_energy(rms), rtol=1e-12)
    assert_allclose(rows[:, 8], contact_flag(contacts))
    assert_allclose(rows[:, 9], forces / 10.0)
    assert_allclose(rows[:, 12], heights, atol=1e-15)
    boxes = np.tile(box0, (n, 1))
    boxes[:, 2] += heights
    assert_allclose(rows[:, 0:3], relative_positions(np.tile(left, (n, 1)), boxes), atol=1e-15)
    assert_allclose(rows[:, [6, 7, 10, 11]], 0.0)
    assert rows.shape == (n, 16)
    assert_allclose(rows[:, 14:16], boxes[:, :2], rtol=0, atol=0)


@pytest.mark.parametrize("window, rms", [(1, 1), (50, 0), (50, 50)])
def test_bad_sizes_raise(window, rms):
    with pytest.raises(ValueError, match="rms_samples"):
        PhaseStateFeatures(0.01, window, rms)
    with pytest.raises(ValueError, match="period"):
        PhaseStateFeatures(0.0, 50, 10)
