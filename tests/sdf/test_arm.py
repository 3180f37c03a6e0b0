"""The 7-DoF arm model: parsing, limits, inertias, two instances, and PD + gravity hold."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_less
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JointActuatorIndex
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import ConstantVectorSource

from sdf import model_path
from tests.sdf.helpers import add_model, make_builder_plant

DEG = np.pi / 180
LIMITS = np.array([170, 120, 170, 120, 170, 120, 175]) * DEG
VELOCITY = np.array([85, 85, 100, 75, 130, 135, 135]) * DEG
EFFORT = np.array([320, 320, 176, 176, 110, 40, 40], dtype=float)


def _welded_arm(name="arm", X_WB=None):
    builder, plant, scene_graph = make_builder_plant()
    arm = add_model(plant, model_path("arm.sdf"), name)
    plant.WeldFrames(
        plant.world_frame(), plant.GetFrameByName("base", arm), X_WB or RigidTransform()
    )
    return builder, plant, arm


def test_arm_parses_with_iiwa_limits():
    _, plant, arm = _welded_arm()
    plant.Finalize()
    assert plant.num_positions() == 7
    assert plant.num_actuators() == 7
    assert_allclose(plant.GetPositionUpperLimits(), LIMITS, rtol=1e-5)
    assert_allclose(plant.GetPositionLowerLimits(), -LIMITS, rtol=1e-5)
    assert_allclose(plant.GetVelocityUpperLimits(), VELOCITY, rtol=1e-5)
    assert_allclose(plant.GetEffortUpperLimits(), EFFORT)
    for i in range(7):
        actuator = plant.get_joint_actuator(JointActuatorIndex(i))
        assert actuator.joint().name() == f"joint{i + 1}"
        assert actuator.has_controller()
        assert actuator.get_controller_gains().p == 2000.0
        assert actuator.get_controller_gains().d == 100.0
        assert actuator.joint().default_damping() == 1.0


def test_arm_masses_and_inertias_are_physical():
    _, plant, arm = _welded_arm()
    plant.Finalize()
    context = plant.CreateDefaultContext()
    names = ["base"] + [f"link{i}" for i in range(1, 8)]
    masses = []
    for name in names:
        body = plant.GetBodyByName(name, arm)
        M = body.CalcSpatialInertiaInBodyFrame(context)
        assert M.IsPhysicallyValid(), name
        I = M.CalcRotationalInertia().CopyToFullMatrix3()
        assert_array_less(0.0, np.linalg.eigvalsh(I))
        masses.append(body.default_mass())
    assert_allclose(sum(masses), 30.61, atol=0.01)  # iiwa14 ~ 30 kg


def test_flange_is_at_the_tool_end():
    _, plant, arm = _welded_arm()
    plant.Finalize()
    context = plant.CreateDefaultContext()
    X_WF = plant.GetFrameByName("flange", arm).CalcPoseInWorld(context)
    # straight up at q = 0: 0.36 + 0.42 + 0.40 + 0.126 = 1.306 m, tool axis +z
    assert_allclose(X_WF.translation(), [0, 0, 1.306], atol=1e-9)
    assert_allclose(X_WF.rotation().matrix(), np.eye(3), atol=1e-12)


def test_two_arms_load_side_by_side():
    builder, plant, scene_graph = make_builder_plant()
    for name, y in (("left_arm", 0.4), ("right_arm", -0.4)):
        arm = add_model(plant, model_path("arm"), name)
        plant.WeldFrames(
            plant.world_frame(), plant.GetFrameByName("base", arm), RigidTransform([0, y, 0])
        )
    plant.Finalize()
    assert plant.num_positions() == 14
    assert plant.num_actuators() == 14
    left = plant.GetModelInstanceByName("left_arm")
    right = plant.GetModelInstanceByName("right_arm")
    joint_left = plant.GetJointByName("joint4", left)
    joint_right = plant.GetJointByName("joint4", right)
    assert joint_left.index() != joint_right.index()


@pytest.mark.parametrize("q0", [[0.0, 0.6, 0.0, -1.75, 0.0, 1.0, 0.0]])
def test_pd_with_gravity_feedforward_holds_posture(q0):
    builder, plant, arm = _welded_arm()
    plant.Finalize()
    q0 = np.asarray(q0)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, arm, q0)
    tau_g = -plant.CalcGravityGeneralizedForces(context)  # actuation = -tau_g holds the arm
    desired = builder.AddSystem(ConstantVectorSource(np.concatenate([q0, np.zeros(7)])))
    feedforward = builder.AddSystem(ConstantVectorSource(tau_g))
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(arm))
    builder.Connect(feedforward.get_output_port(), plant.get_actuation_input_port(arm))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant_context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(plant_context, arm, q0 + 0.05)  # start off the target
    simulator.AdvanceTo(1.0)
    q = plant.GetPositions(plant_context, arm)
    assert np.max(np.abs(q - q0)) < 2e-3
