"""The hand model: fingers, frames, the tactile pin, and the hand welded to an arm's flange."""

import numpy as np
from numpy.testing import assert_allclose
from pydrake.geometry import Box, Cylinder, Role, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import ForceElementIndex, JointActuatorIndex, PrismaticSpring
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import ConstantVectorSource

from sdf import model_path
from sdf.objects import BOX_VARIANTS, write_box_sdf
from tests.sdf.helpers import add_model, make_builder_plant


def _hand_on_world():
    builder, plant, scene_graph = make_builder_plant()
    hand = add_model(plant, model_path("hand.sdf"), "left_hand")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("palm", hand), RigidTransform())
    return builder, plant, scene_graph, hand


def test_hand_parses_with_two_actuated_fingers():
    builder, plant, scene_graph = make_builder_plant()
    hand = add_model(plant, model_path("hand"))
    plant.Finalize()
    assert plant.num_positions() == 7 + 2  # free palm + two prismatic fingers
    assert plant.num_actuators() == 2
    names = [plant.get_joint_actuator(JointActuatorIndex(i)).joint().name() for i in range(2)]
    assert names == ["finger_left_joint", "finger_right_joint"]
    for name in names:
        joint = plant.GetJointByName(name, hand)
        assert_allclose(joint.position_lower_limits(), [0.0])
        assert_allclose(joint.position_upper_limits(), [0.05])
    actuator = plant.get_joint_actuator(JointActuatorIndex(0))
    assert actuator.effort_limit() == 40.0
    assert actuator.get_controller_gains().p == 500.0
    masses = [plant.GetBodyByName(n, hand).default_mass() for n in
              ("palm", "finger_left", "finger_right", "pin")]
    assert_allclose(masses, [0.5, 0.04, 0.04, 0.002])


def test_hand_frames_and_pin_is_furthest_along_approach():
    _, plant, scene_graph, hand = _hand_on_world()
    plant.Finalize()
    context = plant.CreateDefaultContext()
    X_WC = plant.GetFrameByName("palm_contact", hand).CalcPoseInWorld(context)
    assert_allclose(X_WC.translation(), [0, 0, 0.03], atol=1e-12)
    p_tip = plant.GetFrameByName("pin_tip", hand).CalcPoseInWorld(context).translation()
    assert_allclose(p_tip, [0, 0.008, 0.0785], atol=1e-12)
    # open the fingers: each moves 5 cm outwards along +-y
    plant.SetPositions(context, hand, [0.05, 0.05])
    p_left = plant.GetBodyByName("finger_left", hand).EvalPoseInWorld(context).translation()
    p_right = plant.GetBodyByName("finger_right", hand).EvalPoseInWorld(context).translation()
    assert_allclose(p_left, [0, 0.058, 0.02], atol=1e-12)
    assert_allclose(p_right, [0, -0.058, 0.02], atol=1e-12)
    # every proximity geometry is hydroelastic and ends below the pin apex along +z
    inspector = scene_graph.model_inspector()
    tops = {}
    for geometry_id in inspector.GetAllGeometryIds(Role.kProximity):
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
        props = inspector.GetProximityProperties(geometry_id)
        assert props.HasProperty("hydroelastic", "compliance_type"), body.name()
        X_WG = body.EvalPoseInWorld(context) @ inspector.GetPoseInFrame(geometry_id)
        tops[inspector.GetName(geometry_id)] = X_WG.translation()[2] + _half_height(
            inspector.GetShape(geometry_id)
        )
    assert len(tops) == 5  # pad, two fingers, pin stalk, pin tip
    highest = max(tops, key=tops.get)
    assert highest.endswith("pin_tip_collision")
    assert_allclose(tops[highest], 0.0785, atol=1e-12)
    fingertip = tops["left_hand::finger_right_collision"]
    assert_allclose(fingertip - X_WC.translation()[2], 0.04, atol=1e-12)


def _half_height(shape):
    """Half extent along the geometry's own z of an axis-aligned primitive."""
    if isinstance(shape, Box):
        return shape.height() / 2
    if isinstance(shape, Sphere):
        return shape.radius()
    if isinstance(shape, Cylinder):
        return shape.length() / 2
    raise AssertionError(f"unexpected shape {shape}")


def test_fingers_track_an_opening_command():
    builder, plant, scene_graph, hand = _hand_on_world()
    plant.Finalize()
    opening = 0.03
    desired = builder.AddSystem(ConstantVectorSource([opening, opening, 0.0, 0.0]))
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(hand))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.5)
    context = plant.GetMyContextFromRoot(simulator.get_context())
    assert_allclose(plant.GetPositions(context, hand), [opening, opening], atol=1e-3)


def test_hand_welded_to_the_arm_flange():
    builder, plant, scene_graph = make_builder_plant()
    arm = add_model(plant, model_path("arm"), "left_arm")
    hand = add_model(plant, model_path("hand"), "left_hand")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", arm))
    plant.WeldFrames(plant.GetFrameByName("flange", arm), plant.GetFrameByName("palm", hand))
    plant.Finalize()
    assert plant.num_positions() == 9
    assert plant.num_actuators() == 9
    context = plant.CreateDefaultContext()
    X_WC = plant.GetFrameByName("palm_contact", hand).CalcPoseInWorld(context)
    assert_allclose(X_WC.translation(), [0, 0, 1.306 + 0.03], atol=1e-9)


def _hand_facing_down(z_tip):
    """A free hand above the welded table, approach axis down, pin apex at height ``z_tip``."""
    builder, plant, scene_graph = make_builder_plant()
    table = add_model(plant, model_path("table"))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table))
    hand = add_model(plant, model_path("hand"), "left_hand")
    plant.Finalize()
    X_WP = RigidTransform(RollPitchYaw(np.pi, 0, 0), [0, 0, z_tip + 0.0785])
    plant.SetDefaultFloatingBaseBodyPose(plant.GetBodyByName("palm", hand), X_WP)
    return plant, scene_graph, builder


def _contacts(plant, builder):
    """Contact results after two 1 ms steps (a discrete plant reports the last step's contacts)."""
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.002)
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    return plant.get_contact_results_output_port().Eval(plant_context)


def test_pin_makes_hydroelastic_contact_with_the_table():
    plant, scene_graph, builder = _hand_facing_down(0.75 - 5e-4)  # 0.5 mm into the table
    results = _contacts(plant, builder)
    assert results.num_point_pair_contacts() == 0
    assert results.num_hydroelastic_contacts() == 1
    info = results.hydroelastic_contact_info(0)
    inspector = scene_graph.model_inspector()
    surface = info.contact_surface()
    names = {inspector.GetName(surface.id_M()), inspector.GetName(surface.id_N())}
    assert "left_hand::pin_tip_collision" in names
    # a 0.5 mm indentation of a 2.5 mm compliant sphere: a contact patch of ~ 1.6 mm radius
    area = surface.total_area()
    assert 1e-6 < area < np.pi * 0.0025**2
    force = info.F_Ac_W().translational()
    if inspector.GetName(surface.id_M()) != "left_hand::pin_tip_collision":
        force = -force  # F_Ac_W acts on the body of geometry M: make it the force on the pin
    # Hertz-like estimate: mean pressure ~ E * depth / r / 2 = 1e6 Pa over ~ 6e-6 m^2 -> ~ 6 N
    assert 2.0 < force[2] < 20.0


def test_fingertips_and_pin_press_a_compliant_box():
    builder, plant, scene_graph = make_builder_plant()
    box = add_model(plant, write_box_sdf(**BOX_VARIANTS["medium"].kwargs()))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("box", box))
    hand = add_model(plant, model_path("hand"), "left_hand")
    plant.Finalize()
    # a free hand, fingertips (z = 0.07 in the palm frame) 2 mm into the box top (z = 0.075)
    X_WP = RigidTransform(RollPitchYaw(np.pi, 0, 0), [0, 0, 0.075 + 0.07 - 0.002])
    plant.SetDefaultFloatingBaseBodyPose(plant.GetBodyByName("palm", hand), X_WP)
    results = _contacts(plant, builder)
    inspector = scene_graph.model_inspector()
    touching = set()
    for i in range(results.num_hydroelastic_contacts()):
        surface = results.hydroelastic_contact_info(i).contact_surface()
        touching |= {inspector.GetName(surface.id_M()), inspector.GetName(surface.id_N())}
    assert results.num_point_pair_contacts() == 0
    assert {
        "left_hand::finger_left_collision",
        "left_hand::finger_right_collision",
        "left_hand::pin_tip_collision",
        "left_hand::pin_stalk_collision",
    } <= touching
    assert "left_hand::pad_collision" not in touching  # the pad is 4 cm behind the fingertips


def test_sprung_pin_variant_has_a_passive_spring_joint():
    builder, plant, scene_graph = make_builder_plant()
    hand = add_model(plant, model_path("hand_sprung_pin"), "left_hand")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("palm", hand))
    plant.Finalize()
    assert plant.num_positions() == 3  # two fingers + the pin
    assert plant.num_actuators() == 2  # the pin is passive
    joint = plant.GetJointByName("pin_joint", hand)
    assert_allclose(joint.position_lower_limits(), [-0.003])
    assert_allclose(joint.position_upper_limits(), [0.0])
    springs = [plant.get_force_element(ForceElementIndex(i)) for i in
               range(plant.num_force_elements())]
    (spring,) = [f for f in springs if isinstance(f, PrismaticSpring)]
    assert spring.stiffness() == 500.0 and spring.joint().name() == "pin_joint"
    context = plant.CreateDefaultContext()
    p_tip = plant.GetFrameByName("pin_tip", hand).CalcPoseInWorld(context).translation()
    assert_allclose(p_tip, [0, 0.008, 0.0785], atol=1e-12)  # the same apex as hand.sdf at q = 0
