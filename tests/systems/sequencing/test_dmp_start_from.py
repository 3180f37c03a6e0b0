"""DmpTrajectorySource start_from: a primitive starts from the commanded or the measured pose."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator

from models.dmp import Demonstration, Primitive, minimum_jerk
from systems.sequencing import DmpTrajectorySource

PERIOD = 0.01
LIFT = np.array([0.0, 0.0, 0.1])  # m, the displacement primitive's movement
Q0 = np.array([1.0, 0.0, 0.0, 0.0])
Q1 = np.array([np.cos(0.2), 0.0, 0.0, np.sin(0.2)])  # 0.4 rad about z
P0 = np.concatenate([[0.3, 0.0, 0.5], Q0])  # the measured pose at the initialisation
P1 = np.concatenate([[0.45, 0.12, 0.35], Q1])  # where the hand is measured later (e.g. blocked)


@pytest.fixture(scope="module")
def lift() -> Primitive:
    t = np.linspace(0.0, 0.5, 51)
    p = minimum_jerk(t, np.zeros(3), LIFT, 0.5)
    demo = Demonstration(t, {"right_hand": np.column_stack([p, np.tile(Q0, (len(t), 1))])})
    return Primitive.learn("lift", demo, frame="hand_start", n_basis=10)


class Rig:
    """The source alone, its measured hand pose a fixed input."""

    def __init__(self, primitive: Primitive, start_from: str) -> None:
        self.source = DmpTrajectorySource([primitive], ("right_hand",), control_period=PERIOD,
                                          start_from=start_from)
        self.sim = Simulator(self.source)
        self.ctx = self.sim.get_mutable_context()
        self.measure(P0)
        self.trigger(0)
        self.sim.Initialize()

    def measure(self, pose: np.ndarray) -> None:
        self.source.GetInputPort("right_hand.pose").FixValue(self.ctx, pose)

    def trigger(self, count: int) -> None:
        self.source.GetInputPort("primitive.index").FixValue(self.ctx, [0.0])
        self.source.GetInputPort("primitive.trigger").FixValue(self.ctx, [float(count)])

    def advance_updates(self, n: int) -> None:
        """Run ``n`` more periodic updates (the output read half a period after the last)."""
        k = int(round(self.ctx.get_time() / PERIOD - 0.5)) + 1 if self.ctx.get_time() else 0
        self.sim.AdvanceTo((k + n - 1 + 0.5) * PERIOD)

    def pose(self) -> np.ndarray:
        return self.source.GetOutputPort("right_hand.pose_desired").Eval(self.ctx).copy()

    def done(self) -> float:
        return float(self.source.GetOutputPort("primitive.done").Eval(self.ctx)[0])


def _held_then_moved(primitive: Primitive, start_from: str) -> Rig:
    """Hold P0 for five updates, then the measured pose jumps to P1 (commanded still P0)."""
    rig = Rig(primitive, start_from)
    rig.advance_updates(5)
    assert_allclose(rig.pose(), P0)  # before any trigger: the measured pose of the first update
    rig.measure(P1)
    rig.advance_updates(3)
    assert_allclose(rig.pose(), P0)  # holding does not follow the measurement
    return rig


def test_desired_starts_from_the_commanded_pose(lift) -> None:
    rig = _held_then_moved(lift, "desired")
    rig.trigger(1)
    rig.advance_updates(1)  # the update that sees the trigger outputs the start pose
    assert rig.done() == 0.0
    assert_allclose(rig.pose(), P0, atol=1e-12)
    rig.advance_updates(70)  # 0.5 s movement, then hold
    assert rig.done() == 1.0
    assert_allclose(rig.pose()[:3], P0[:3] + LIFT, atol=2e-3)
    assert_allclose(rig.pose()[3:], Q0, atol=1e-12)


def test_measured_starts_from_the_measured_pose(lift) -> None:
    rig = _held_then_moved(lift, "measured")
    rig.trigger(1)
    rig.advance_updates(1)
    assert rig.done() == 0.0
    assert_allclose(rig.pose(), P1, atol=1e-12)
    rig.advance_updates(70)
    assert rig.done() == 1.0
    assert_allclose(rig.pose()[:3], P1[:3] + LIFT, atol=2e-3)
    assert_allclose(rig.pose()[3:], Q1, atol=1e-12)


def test_default_is_measured(lift) -> None:
    default = DmpTrajectorySource([lift], ("right_hand",), control_period=PERIOD)
    sim = Simulator(default)
    ctx = sim.get_mutable_context()
    default.GetInputPort("right_hand.pose").FixValue(ctx, P0)
    default.GetInputPort("primitive.index").FixValue(ctx, [0.0])
    default.GetInputPort("primitive.trigger").FixValue(ctx, [0.0])
    sim.Initialize()
    sim.AdvanceTo(0.045)
    default.GetInputPort("right_hand.pose").FixValue(ctx, P1)
    default.GetInputPort("primitive.trigger").FixValue(ctx, [1.0])
    sim.AdvanceTo(0.055)  # the update at 0.05 s starts the primitive
    assert_allclose(default.GetOutputPort("right_hand.pose_desired").Eval(ctx), P1, atol=1e-12)


def test_desired_chains_primitives_from_the_commanded_end(lift) -> None:
    """A second run starts where the first one commanded the hand, not where it was measured."""
    rig = Rig(lift, "desired")
    rig.advance_updates(2)
    rig.trigger(1)
    rig.advance_updates(70)  # the hand is measured at P0 throughout (it never moved)
    assert rig.done() == 1.0
    end = rig.pose()
    assert_allclose(end[:3], P0[:3] + LIFT, atol=2e-3)
    rig.trigger(2)
    rig.advance_updates(1)
    assert_allclose(rig.pose(), end, atol=1e-12)
    rig.advance_updates(70)
    assert_allclose(rig.pose()[:3], end[:3] + LIFT, atol=2e-3)
    # measured: the second run starts from P0 again and ends at the first run's end
    old = Rig(lift, "measured")
    old.advance_updates(2)
    old.trigger(1)
    old.advance_updates(70)
    old.trigger(2)
    old.advance_updates(1)
    assert_allclose(old.pose(), P0, atol=1e-12)
    old.advance_updates(70)
    assert_allclose(old.pose(), end, atol=1e-12)


@pytest.mark.parametrize("value", ["commanded", "Desired", "", None])
def test_bad_start_from_raises(lift, value) -> None:
    with pytest.raises(ValueError, match="start_from"):
        DmpTrajectorySource([lift], ("right_hand",), start_from=value)
