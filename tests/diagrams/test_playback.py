"""play_through_station: commands in, logs out, clear errors."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.trajectories import PiecewisePolynomial

from diagrams.playback import play_through_station
from diagrams.scenario import load_scenario
from diagrams.station import make_station


def _light_station():
    scenario = load_scenario("bimanual_box")
    scenario.boxes, scenario.contact_pairs, scenario.vibration = [], [], None
    return make_station(scenario)


def test_logs_at_the_requested_periods_and_follows_the_command():
    station = _light_station()
    p0 = station.GetOutputPort("left_hand.pose").Eval(station.CreateDefaultContext()).copy()
    target = p0.copy()
    target[2] -= 0.03
    command = PiecewisePolynomial.FirstOrderHold([0.0, 0.5], np.column_stack([p0, target]))
    run = play_through_station(station, {"left_hand.pose_desired": command},
                               {"left_hand.pose": 0.01, "left_arm.position": 0.05}, 1.2)
    assert_allclose(run.times["left_hand.pose"], np.arange(121) * 0.01, atol=1e-9)
    assert run.data["left_hand.pose"].shape == (121, 7)
    assert run.data["left_arm.position"].shape[1] == 7
    assert 24 <= len(run.times["left_arm.position"]) <= 25  # 1.2 s / 0.05 s (+1 if 1.2 is hit)
    assert abs(run.data["left_hand.pose"][-1, 2] - target[2]) < 3e-3
    assert run.cpu_s > 0 and run.diagram.get_name() == "playback"


def test_bad_ports_and_duration():
    with pytest.raises(ValueError, match="no input port 'left_hand.nope'"):
        play_through_station(_light_station(), {"left_hand.nope": [0.0]}, {}, 0.1)
    with pytest.raises(ValueError, match="no output port 'nope'"):
        play_through_station(_light_station(), {}, {"nope": 0.01}, 0.1)
    with pytest.raises(ValueError, match="duration"):
        play_through_station(_light_station(), {}, {}, 0.0)
    with pytest.raises(ValueError, match="period"):
        play_through_station(_light_station(), {}, {"left_hand.pose": 0.0}, 0.1)
