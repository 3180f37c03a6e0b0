"""End-to-end check of the tactile models: the hand's pin stroked over ridge plates.

A rig (no arm): a 1000 kg carriage slides at constant speed along x on a prismatic joint; the hand
hangs below it, approach axis down, on a prismatic z joint with a soft spring (50 N/m, 10 N s/m)
that presses the pin onto a ridge plate with 0.5 N. Gravity is off so the spring sets the load.
The vertical contact force on the hand must oscillate at v / period, with the welded pin
(``hand.sdf``) and with the sprung pin (``hand_sprung_pin.sdf``).
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import FixedOffsetFrame, PrismaticJoint, PrismaticSpring, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from sdf import model_path
from sdf.surfaces import SurfaceSpec, write_surface_sdf
from tests.sdf.helpers import add_model, make_builder_plant

PIN_APEX = 0.0785  # pin apex along the palm's +z (sdf/hand.sdf)
PIN_Y = 0.008  # pin axis offset along the palm's +y with the fingers closed
PIN_SPRING = 500.0  # N/m, sdf/hand_sprung_pin.sdf


def stroke_force(period, hand_file="hand.sdf", holder_stiffness=50.0, holder_damping=10.0,
                 speed=0.05, duration=0.4, time_step=2e-4, load=0.5, depth=3e-4):
    """Vertical contact force (N) on the hand, sampled every ``time_step``, during a stroke."""
    builder, plant, scene_graph = make_builder_plant(time_step)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    spec = SurfaceSpec("ridges", {"period": period, "depth": depth})
    plate = add_model(plant, write_surface_sdf(spec, size=(0.04, 0.01)))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("top", plate))
    hand = add_model(plant, model_path(hand_file), "hand")
    rig = plant.AddModelInstance("rig")
    carriage = plant.AddRigidBody("carriage", rig, SpatialInertia.SolidBoxWithMass(
        1000.0, 0.1, 0.1, 0.1))
    clearance = 0.01
    # the palm flipped (approach axis down) with the pin axis over y = 0
    rail = plant.AddFrame(FixedOffsetFrame(
        "rail", plant.world_frame(), RigidTransform([0.0, PIN_Y, PIN_APEX + clearance])))
    x_joint = plant.AddJoint(PrismaticJoint("x", rail, carriage.body_frame(), [1.0, 0.0, 0.0]))
    palm = plant.GetBodyByName("palm", hand)
    flipped = plant.AddFrame(FixedOffsetFrame(
        "palm_flipped", palm.body_frame(), RigidTransform(RotationMatrix.MakeXRotation(np.pi))))
    z_joint = plant.AddJoint(PrismaticJoint(
        "z", carriage.body_frame(), flipped, [0.0, 0.0, 1.0], damping=holder_damping))
    compression = load / PIN_SPRING if "sprung" in hand_file else 0.0
    plant.AddForceElement(PrismaticSpring(
        z_joint, -clearance - compression - load / holder_stiffness, holder_stiffness))
    plant.Finalize()
    fingers = builder.AddSystem(ConstantVectorSource(np.zeros(4)))  # hold the fingers closed
    builder.Connect(fingers.get_output_port(), plant.get_desired_state_input_port(hand))
    log = LogVectorOutput(plant.get_generalized_contact_forces_output_port(hand), builder,
                          time_step)
    simulator = Simulator(builder.Build())
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    x_joint.set_translation(context, -0.01)  # on a crest
    x_joint.set_translation_rate(context, speed)
    # start in static equilibrium: the pin tip indented by the load (hydroelastic sphere:
    # F = pi E d^2), a sprung pin compressed by load / k
    indent = np.sqrt(load / (np.pi * 1e7))
    compression = 0.0
    if plant.HasJointNamed("pin_joint", hand):
        compression = load / PIN_SPRING
        plant.GetJointByName("pin_joint", hand).set_translation(context, -compression)
    z_joint.set_translation(context, -clearance - indent - compression)
    simulator.AdvanceTo(duration)
    joints = [plant.get_joint(i) for i in plant.GetJointIndices(hand)]
    starts = sorted(j.velocity_start() for j in joints if j.num_velocities() > 0)
    data = log.FindLog(simulator.get_context()).data()
    return data[starts.index(z_joint.velocity_start())], x_joint.get_translation_rate(context)


def _peak_hz(force, time_step):
    signal = force - force.mean()
    spectrum = np.abs(np.fft.rfft(signal * np.hanning(len(signal))))
    k = int(np.argmax(spectrum[1:])) + 1
    a, b, c = np.log(spectrum[k - 1 : k + 2])
    return (k + 0.5 * (a - c) / (a - 2 * b + c)) / (len(signal) * time_step)


@pytest.mark.parametrize("period", [2e-3, 3e-3])
@pytest.mark.parametrize("hand_file", ["hand.sdf", "hand_sprung_pin.sdf"])
def test_stroking_ridges_peaks_at_speed_over_period(hand_file, period):
    speed, time_step = 0.05, 2e-4
    force, final_speed = stroke_force(period, hand_file, speed=speed, time_step=time_step)
    steady = force[len(force) // 4 :]  # skip the first 0.1 s
    assert_allclose(final_speed, speed, rtol=0.01)  # the heavy carriage keeps its speed
    assert_allclose(steady.mean(), 0.5, rtol=0.1)  # the spring's load on average
    assert_allclose(_peak_hz(steady, time_step), speed / period, rtol=0.03)
    if "sprung" in hand_file:
        # the 2 g sprung pin follows the ridges: it never leaves the surface
        assert steady.min() > 0.3
    else:
        # the welded pin rides on the 0.58 kg hand, which cannot follow 0.3 mm ridges at
        # 17-25 Hz under 0.5 N: it bounces from crest to crest (a measured limitation)
        assert np.mean(steady < 1e-6) > 0.3
