"""A DMP reproduces a hand trajectory recorded from the simulated ``bimanual_box`` station.

The station's right hand is commanded along a minimum-jerk reach (diff IK + joint impedance in
the station); the *measured* palm positions are logged at 100 Hz and imitated.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial

from diagrams.playback import play_through_station
from diagrams.station import make_station
from models.dmp import DMP, minimum_jerk

MOVE = np.array([-0.1, 0.15, -0.12])
T_MOVE, T_SETTLE = 1.5, 1.0


@pytest.fixture(scope="module")
def recording() -> tuple[np.ndarray, np.ndarray]:
    station = make_station("bimanual_box")
    p0 = station.GetOutputPort("right_hand.pose").Eval(station.CreateDefaultContext()).copy()
    t = np.linspace(0.0, T_MOVE + T_SETTLE, 126)
    P = minimum_jerk(t, p0[:3], p0[:3] + MOVE, T_MOVE)
    poses = np.column_stack([P, np.tile(p0[3:], (len(t), 1))])
    command = PiecewisePolynomial.CubicShapePreserving(t, poses.T, zero_end_point_derivatives=True)
    run = play_through_station(station, {"right_hand.pose_desired": command},
                               {"right_hand.pose": 0.01}, T_MOVE + T_SETTLE)
    return run.times["right_hand.pose"], run.data["right_hand.pose"][:, :3]


def test_recorded_station_reach_is_reproduced_within_one_percent(recording) -> None:
    t, Y = recording
    amplitude = np.linalg.norm(Y[-1] - Y[0])
    assert amplitude == pytest.approx(np.linalg.norm(MOVE), rel=0.05)  # the hand really moved
    dmp = DMP(3, n_basis=40).fit(t, Y)
    _, Yr, _, _ = dmp.rollout(dt=0.01)
    assert Yr.shape == Y.shape
    rms = np.linalg.norm(np.sqrt(np.mean((Yr - Y) ** 2, axis=0)))
    assert rms <= 0.01 * amplitude, rms / amplitude
    assert rms <= 0.003 * amplitude  # measured: 0.08% of the amplitude


def test_recorded_reach_generalises_to_a_new_goal(recording) -> None:
    t, Y = recording
    dmp = DMP(3, n_basis=40).fit(t, Y)
    goal = Y[-1] + np.array([0.05, -0.04, 0.03])
    amplitude = np.linalg.norm(goal - Y[0])
    _, Yr, Ydr, _ = dmp.rollout(duration=2 * t[-1], dt=0.01, goal=goal)
    assert np.linalg.norm(Yr[-1] - goal) <= 1e-3 * amplitude
    assert np.linalg.norm(Ydr[-1]) <= 1e-3 * amplitude / t[-1]
