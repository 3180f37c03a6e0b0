"""Retiming with toppra: limits hold on the dense output; cross-check against Drake's Toppra."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.multibody.optimization import Toppra
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.trajectories import PiecewisePolynomial

from models.dmp import RetimingError, joint_limits_from_plant, retime_joint_path
from sdf import model_path

ACCEL = np.array([8.0, 8.0, 10.0, 10.0, 12.0, 15.0, 15.0])  # rad/s^2, iiwa-like


@pytest.fixture(scope="module")
def arm() -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(model_path("arm.sdf")))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base"))
    plant.Finalize()
    return plant


@pytest.fixture(scope="module")
def waypoints() -> np.ndarray:
    rng = np.random.default_rng(7)
    home = np.array([0.0, 0.6, 0.0, -1.75, 0.0, 1.0, 0.0])
    walk = home + np.cumsum(rng.normal(scale=0.25, size=(8, 7)), axis=0)
    return np.clip(walk, -1.6, 1.6)  # inside the iiwa-like limits (+-2.09 rad and more)


def test_limits_hold_on_the_dense_output_and_endpoints_are_kept(arm, waypoints) -> None:
    lim = joint_limits_from_plant(arm, ACCEL)
    assert_allclose(lim["velocity"], np.deg2rad([85, 85, 100, 75, 130, 135, 135]), rtol=1e-4)
    result = retime_joint_path(
        waypoints, lim["velocity"], lim["acceleration"],
        position_limits=(lim["position_lower"], lim["position_upper"]), grid_points=1000,
    )  # fmt: skip
    t, q, qd, qdd = result.sample_uniform(5e-4)
    assert np.all(np.abs(qd) <= lim["velocity"] * 1.01)
    assert np.all(np.abs(qdd) <= lim["acceleration"] * 1.01)
    assert np.all((q >= lim["position_lower"]) & (q <= lim["position_upper"]))
    assert_allclose(q[0], waypoints[0], atol=1e-9)
    assert_allclose(q[-1], waypoints[-1], atol=1e-9)
    assert_allclose(qd[[0, -1]], 0.0, atol=1e-6)
    # time-optimal: some joint rides a velocity or acceleration limit
    ratio_v = np.max(np.abs(qd) / lim["velocity"])
    ratio_a = np.max(np.abs(qdd) / lim["acceleration"])
    assert max(ratio_v, ratio_a) > 0.97
    # the path goes through every waypoint, in order
    for w in waypoints:
        assert np.min(np.linalg.norm(q - w, axis=1)) < 2e-3


def test_matches_drakes_toppra(arm, waypoints) -> None:
    lim = joint_limits_from_plant(arm, ACCEL)
    result = retime_joint_path(waypoints, lim["velocity"], lim["acceleration"], grid_points=1000)
    path = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        result.path_s, waypoints.T, np.zeros((7, 1)), np.zeros((7, 1))
    )
    drake = Toppra(path, arm, np.linspace(0.0, 1.0, 1000))
    drake.AddJointVelocityLimit(-lim["velocity"], lim["velocity"])
    drake.AddJointAccelerationLimit(-lim["acceleration"], lim["acceleration"])
    s_of_t = drake.SolvePathParameterization()
    assert s_of_t is not None
    assert result.duration == pytest.approx(s_of_t.end_time(), rel=0.01)  # measured: 1e-6
    # same path: positions at equal path coordinates agree
    t = np.linspace(0.0, s_of_t.end_time(), 50)
    q_drake = np.array([path.value(s_of_t.value(ti)[0, 0]).ravel() for ti in t])
    for qd_ in q_drake[::7]:
        q_ours = result.sample(np.linspace(0, result.duration, 4001))[0]
        assert np.min(np.linalg.norm(q_ours - qd_, axis=1)) < 2e-3


def test_failures_are_clear(waypoints) -> None:
    v = np.ones(7)
    a = np.ones(7)
    with pytest.raises(ValueError, match="waypoints contains NaN"):
        bad = waypoints.copy()
        bad[2, 3] = np.nan
        retime_joint_path(bad, v, a)
    with pytest.raises(ValueError, match="waypoints 2 and 3 coincide"):
        retime_joint_path(np.insert(waypoints, 3, waypoints[2], axis=0), v, a)
    with pytest.raises(ValueError, match=r"velocity_limits must have shape \(7\)"):
        retime_joint_path(waypoints, np.ones(6), a)
    with pytest.raises(ValueError, match="must be > 0"):
        retime_joint_path(waypoints, v, np.zeros(7))
    with pytest.raises(RetimingError, match="leaves the position limits of joint"):
        retime_joint_path(waypoints, v, a, position_limits=(np.full(7, -0.1), np.full(7, 0.1)))
    with pytest.raises(ValueError, match="at least 2 rows"):
        retime_joint_path(waypoints[:1], v, a)
