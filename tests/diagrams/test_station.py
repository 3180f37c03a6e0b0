"""The station builder: scenarios, ports, holding posture, tracking and bounded squeezing."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.multibody.plant import (
    ContactModel,
    DiscreteContactApproximation,
    MultibodyPlantConfig,
)
from pydrake.systems.analysis import Simulator, SimulatorConfig
from pydrake.trajectories import PiecewisePolynomial

from diagrams.playback import play_through_station
from diagrams.scenario import load_scenario, scenario_names
from diagrams.station import make_station


@pytest.fixture(scope="module")
def bimanual():
    return make_station("bimanual_box")


def test_builtin_scenarios_load():
    names = scenario_names()
    assert {"bimanual_box", "tactile_bench"} <= set(names)
    s = load_scenario("bimanual_box")
    plant = s.plant_config
    assert plant.time_step == 5e-3 and plant.discrete_contact_approximation == "lagged"
    assert plant.contact_model == "hydroelastic_with_fallback"
    assert plant.contact_surface_representation == "polygon"
    # the fields the YAML omits keep Drake's defaults
    drake = MultibodyPlantConfig()
    assert plant.penetration_allowance == drake.penetration_allowance
    assert plant.sap_near_rigid_threshold == drake.sap_near_rigid_threshold
    assert s.simulator_config.integration_scheme == SimulatorConfig().integration_scheme
    assert [a.name for a in s.arms] == ["left_arm", "right_arm"]
    assert load_scenario("tactile_bench").plant_config.time_step == 2e-4


def test_scenario_pickles_and_converts_to_plain_values():
    """A scenario crosses process boundaries (``multiprocessing``) and serialises to JSON."""
    import json
    import pickle

    s = load_scenario("tactile_bench")
    s.plant_config.penetration_allowance = 2e-3
    s.simulator_config.target_realtime_rate = 1.0
    copy = pickle.loads(pickle.dumps(s))
    assert copy.plant_config.time_step == 2e-4
    assert copy.plant_config.penetration_allowance == 2e-3
    assert copy.simulator_config.target_realtime_rate == 1.0
    assert copy.to_dict() == s.to_dict()
    plain = json.loads(json.dumps(s.to_dict()))
    assert plain["plant_config"]["discrete_contact_approximation"] == "sap"
    assert plain["vibration"]["rate_hz"] == 5000.0


def test_station_plant_follows_the_plant_config(tmp_path):
    """``plant_config`` reaches the plant as Drake's ``AddMultibodyPlant`` applies it."""
    scenario = load_scenario("bimanual_box")
    scenario.boxes, scenario.contact_pairs, scenario.vibration = [], [], None
    scenario.plant_config.time_step = 2e-3
    scenario.plant_config.contact_model = "point"
    plant = make_station(scenario).GetSubsystemByName("plant")
    assert plant.time_step() == 2e-3
    assert plant.get_contact_model() == ContactModel.kPoint
    assert plant.get_discrete_contact_approximation() == DiscreteContactApproximation.kLagged
    # a partial plant_config in YAML keeps the scenario defaults of the fields it omits
    path = tmp_path / "partial.yaml"
    path.write_text("name: partial\nplant_config: {time_step: 0.002}\ncontact_pairs: []\n")
    partial = load_scenario(path).plant_config
    assert partial.time_step == 2e-3 and partial.discrete_contact_approximation == "sap"


def test_ports_have_dotted_names_and_sizes(bimanual):
    inputs = {
        bimanual.get_input_port(i).get_name(): bimanual.get_input_port(i).size()
        for i in range(bimanual.num_input_ports())
    }
    assert inputs == {
        "left_hand.pose_desired": 7,
        "left_hand.grip_desired": 1,
        "right_hand.pose_desired": 7,
        "right_hand.grip_desired": 1,
    }
    for name, size in [
        ("left_arm.position", 7),
        ("right_arm.velocity", 7),
        ("left_hand.pose", 7),
        ("box.pose", 7),
        ("contact.left_hand.box", 15),
        ("contact.box.table", 15),
        ("vibration.signal", 1),
    ]:
        assert bimanual.GetOutputPort(name).size() == size, name
    assert bimanual.get_name() == "station.bimanual_box"


def test_holds_posture_with_nothing_connected(bimanual):
    simulator = Simulator(bimanual)
    context = simulator.get_mutable_context()
    left0 = bimanual.GetOutputPort("left_hand.pose").Eval(context).copy()
    box0 = bimanual.GetOutputPort("box.pose").Eval(context).copy()
    simulator.AdvanceTo(1.0)
    left1 = bimanual.GetOutputPort("left_hand.pose").Eval(context)
    box1 = bimanual.GetOutputPort("box.pose").Eval(context)
    assert np.linalg.norm(left1[:3] - left0[:3]) < 1e-3
    assert_allclose(box1[:2], box0[:2], atol=1e-4)
    # the box rests on the table: its weight is carried, it barely sinks
    table = bimanual.GetOutputPort("contact.box.table").Eval(context)
    assert table[0] == 1.0
    assert abs(box1[2] - box0[2]) < 1e-3


def _play(scenario, left_poses, duration, times=None, left_grip=0.0):
    """Run the station with the left hand following pose way-points (linear interpolation);
    returns the station and its context at the end."""
    station = make_station(scenario)
    poses = np.atleast_2d(left_poses)
    command = poses[0] if times is None else PiecewisePolynomial.FirstOrderHold(times, poses.T)
    run = play_through_station(
        station, {"left_hand.pose_desired": command, "left_hand.grip_desired": [left_grip]}, {},
        duration,
    )
    return station, station.GetMyContextFromRoot(run.context)


def test_tracks_a_hand_pose_within_joint_limits():
    scenario = load_scenario("bimanual_box")
    scenario.boxes = []
    scenario.contact_pairs = []
    scenario.vibration = None
    probe = make_station(scenario)
    target = probe.GetOutputPort("left_hand.pose").Eval(probe.CreateDefaultContext()).copy()
    target[:3] += [0.05, -0.03, -0.04]
    station, sc = _play(scenario, target, 2.0)
    reached = station.GetOutputPort("left_hand.pose").Eval(sc)
    assert np.linalg.norm(reached[:3] - target[:3]) < 3e-3
    plant = station.GetSubsystemByName("plant")
    q = station.GetOutputPort("left_arm.position").Eval(sc)
    arm = plant.GetModelInstanceByName("left_arm")
    lower = plant.GetPositionLowerLimits()[plant.GetJointByName("joint1", arm).position_start() :][
        :7
    ]
    upper = plant.GetPositionUpperLimits()[plant.GetJointByName("joint1", arm).position_start() :][
        :7
    ]
    assert np.all(q >= lower) and np.all(q <= upper)


def test_pressing_a_box_builds_a_bounded_force():
    """The inner finger commanded into the box face: the force grows with the commanded depth
    and stays bounded (joint impedance, not a position-controlled crush)."""
    from pydrake.math import RigidTransform

    from diagrams.bimanual import palm_rotation
    from systems.pose_vector import pose_to_vector

    forces = []
    for depth in (0.005, 0.015):
        scenario = load_scenario("bimanual_box")
        box = scenario.boxes[0]
        X_WB = RigidTransform(box.xyz)
        p = np.array(box.xyz) + [0.0, 0.5 * box.size[1] + 0.014 - depth, 0.5 * box.size[2] + 0.004]
        pose = pose_to_vector(RigidTransform(palm_rotation("left", X_WB), p))
        box.mass = 5.0  # heavy enough not to slide far
        start = make_station(scenario).GetOutputPort("left_hand.pose")
        start = start.Eval(start.get_system().CreateDefaultContext())
        outside = pose.copy()
        outside[1] += 0.06
        station, sc = _play(scenario, [start, outside, pose, pose], 3.0,
                            times=[0.0, 1.0, 2.0, 3.0])
        forces.append(station.GetOutputPort("contact.left_hand.box").Eval(sc)[1])
    assert 0.5 < forces[0] < forces[1] < 300.0


def test_bad_scenarios_give_clear_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nbogus_field: 1\n")
    with pytest.raises(ValueError, match="bogus_field"):
        load_scenario(bad)
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        load_scenario("nope")
    with pytest.raises(ValueError, match="plant_config.time_step"):
        load_scenario("bimanual_box", plant_config=MultibodyPlantConfig(time_step=0.0))
    with pytest.raises(ValueError, match="unknown Scenario field 'time_step'"):
        load_scenario("bimanual_box", time_step=1e-3)
    with pytest.raises(ValueError, match="discrete_contact_approximation"):
        load_scenario("bimanual_box", plant_config=MultibodyPlantConfig(
            time_step=1e-3, discrete_contact_approximation="tamsi"))
    with pytest.raises(ValueError, match="integration_scheme"):
        load_scenario("bimanual_box",
                      simulator_config=SimulatorConfig(integration_scheme="no_such_scheme"))
    bad.write_text("name: x\nplant_config: {time_step: 0.001, bogus_plant_field: 1}\n")
    with pytest.raises(ValueError, match="bogus_plant_field"):
        load_scenario(bad)
    s = load_scenario("bimanual_box")
    s.arms[0].arm_model = "missing_arm.sdf"
    with pytest.raises(FileNotFoundError, match="missing_arm.sdf"):
        make_station(s)
    s = load_scenario("bimanual_box")
    s.contact_pairs[0].body_b = ["box::no_such_body"]
    with pytest.raises(ValueError, match="no_such_body"):
        make_station(s)
