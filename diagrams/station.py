"""The simulated station: a ``MultibodyPlant`` of arms, hands, a table, boxes and textured plates.

``make_station(scenario)`` returns a ``Diagram`` that a ``Simulator`` can run as it is: with no
command connected it holds its initial posture. The plant is built by Drake's
``AddMultibodyPlant`` from the scenario's ``plant_config``; apply the scenario's
``simulator_config`` to a ``Simulator`` of the station with ``ApplySimulatorConfig``. Exported
ports follow ``docs/ports.md``:

Inputs
    ``<hand>.pose_desired`` (7), ``<hand>.grip_desired`` (1) for each hand.
Outputs
    ``<arm>.position`` / ``<arm>.velocity`` (7), ``<hand>.pose`` (7), ``<box>.pose`` (7),
    ``contact.<pair>`` (15) for each configured contact pair, ``vibration.signal`` (1),
    ``vibration.window`` (N) and ``pin.contact_force`` (3) when the scenario has a vibration
    sensor, and ``contact_results``, ``body_poses``, ``plant_state``, ``query_object``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, MatrixGain

import sdf
from diagrams.arm_control import PALM_CONTACT, add_arm_control
from diagrams.scenario import Scenario, load_scenario
from systems.frame_pose import FramePoses
from systems.hand_command import HandCommandHold

__all__ = ["load_scenario", "make_station"]


def _pose(xyz, rpy_deg) -> RigidTransform:
    return RigidTransform(RollPitchYaw(np.radians(rpy_deg)), np.asarray(xyz, float))


def _add_model(parser: Parser, plant: MultibodyPlant, path: Path, name: str) -> ModelInstanceIndex:
    (instance,) = parser.AddModels(str(path))
    plant.RenameModelInstance(instance, name)
    return instance


def _add_models(scenario: Scenario, plant: MultibodyPlant) -> dict[str, ModelInstanceIndex]:
    parser = Parser(plant)
    instances: dict[str, ModelInstanceIndex] = {}
    for arm in scenario.arms:
        a = _add_model(parser, plant, sdf.model_path(arm.arm_model), arm.name)
        h = _add_model(parser, plant, sdf.model_path(arm.hand_model), arm.hand_name)
        plant.WeldFrames(
            plant.world_frame(),
            plant.GetFrameByName("base", a),
            _pose(arm.base_xyz, arm.base_rpy_deg),
        )
        plant.WeldFrames(
            plant.GetFrameByName("flange", a),
            plant.GetFrameByName("__model__", h),
            RigidTransform(),
        )
        instances[arm.name], instances[arm.hand_name] = a, h
    if scenario.table is not None:
        t = _add_model(parser, plant, sdf.model_path(scenario.table.model), "table")
        plant.WeldFrames(
            plant.world_frame(),
            plant.GetFrameByName("top", t),
            _pose(scenario.table.top_xyz, [0, 0, 0]),
        )
        instances["table"] = t
    for box in scenario.boxes:
        from sdf.objects import write_box_sdf

        path = write_box_sdf(
            size=tuple(box.size),
            mass=box.mass,
            mu=box.mu,
            name=box.name,
            compliant=box.compliant,
            modulus=box.hydroelastic_modulus,
        )
        b = _add_model(parser, plant, path, box.name)
        body = plant.GetBodyByName(box.name, b)
        plant.SetDefaultFloatingBaseBodyPose(body, _pose(box.xyz, [0, 0, box.yaw_deg]))
        instances[box.name] = b
    for plate in scenario.plates:
        from sdf.surfaces import SurfaceSpec, write_surface_sdf

        spec = SurfaceSpec(kind=plate.kind, params=dict(plate.params), seed=plate.seed)
        path = write_surface_sdf(
            spec,
            size=tuple(plate.size),
            resolution=plate.resolution,
            mu=plate.mu,
            color=tuple(plate.color),
            texture=plate.texture,
            texture_seed=plate.texture_seed,
            name=plate.name,
        )
        p = _add_model(parser, plant, path, plate.name)
        plant.WeldFrames(
            plant.world_frame(),
            plant.GetFrameByName("top", p),
            _pose(plate.xyz, [0, 0, plate.yaw_deg]),
        )
        instances[plate.name] = p
    return instances


def make_station(scenario: Scenario | str, meshcat: Meshcat | None = None) -> Diagram:
    """Build the station ``Diagram`` for ``scenario`` (a ``Scenario`` or a name/path).

    Parameters
    ----------
    scenario : Scenario or str
        What to build; a string is passed to :func:`load_scenario`.
    meshcat : Meshcat, optional
        Adds a ``MeshcatVisualizer`` (illustration geometry) when given.

    Returns
    -------
    Diagram
        Named ``station.<scenario name>``; its plant is the subsystem named ``plant``.

    Raises
    ------
    FileNotFoundError
        For a model file that does not exist.
    ValueError
        For an invalid scenario (see :meth:`diagrams.scenario.Scenario.validate`), an unknown
        body or joint name, or an unreachable initial hand pose.

    Examples
    --------
    >>> from diagrams.station import make_station
    >>> station = make_station("bimanual_box")
    >>> station.get_name(), station.GetSubsystemByName("plant").time_step()
    ('station.bimanual_box', 0.005)
    >>> [station.get_input_port(i).get_name() for i in range(station.num_input_ports())]
    ['left_hand.pose_desired', 'left_hand.grip_desired',
     'right_hand.pose_desired', 'right_hand.grip_desired']
    >>> [station.get_output_port(i).get_name() for i in range(station.num_output_ports())]
    ['left_arm.position', 'left_arm.velocity', 'right_arm.position', 'right_arm.velocity',
     'left_hand.pose', 'right_hand.pose', 'box.pose', 'contact.left_hand.box',
     'contact.right_hand.box', 'contact.box.table', 'vibration.signal', 'vibration.window',
     'pin.contact_force', 'contact_results', 'body_poses', 'plant_state', 'query_object']
    """
    if isinstance(scenario, (str, Path)):
        scenario = load_scenario(scenario)
    scenario.validate()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    instances = _add_models(scenario, plant)
    plant.Finalize()
    for arm in scenario.arms:
        h = instances[arm.hand_name]
        for actuator in plant.GetJointActuatorIndices(h):  # the finger joints (a sprung pin
            joint = plant.get_joint_actuator(actuator).joint()  # joint is passive)
            joint.set_default_positions([0.5 * arm.initial_grip])

    poses: dict = {}
    for arm in scenario.arms:
        a, h = instances[arm.name], instances[arm.hand_name]
        X_W_base = _pose(arm.base_xyz, arm.base_rpy_deg)
        ctrl = add_arm_control(
            builder,
            plant,
            a,
            h,
            str(sdf.model_path(arm.arm_model)),
            X_W_base,
            _pose(arm.initial_hand_xyz, arm.initial_hand_rpy_deg),
            arm.joint_seed,
            scenario.control_period,
            arm.name,
        )
        hold = builder.AddSystem(
            HandCommandHold(
                scenario.control_period,
                ctrl.X_W_hand0,
                arm.initial_grip,
                plant.num_actuated_dofs(h),
            )
        )
        hold.set_name(f"{arm.hand_name}.command")
        builder.Connect(hold.GetOutputPort("X_WE_desired"), ctrl.dik.GetInputPort("X_AE_desired"))
        builder.Connect(
            hold.GetOutputPort("finger_state_desired"), plant.get_desired_state_input_port(h)
        )
        builder.ExportInput(hold.GetInputPort("pose_desired"), f"{arm.hand_name}.pose_desired")
        builder.ExportInput(hold.GetInputPort("grip_desired"), f"{arm.hand_name}.grip_desired")
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuated_dofs(h))))
        zero.set_name(f"{arm.hand_name}.feedforward")
        builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(h))

        n = plant.num_positions(a)
        demux = builder.AddSystem(Demultiplexer([n, plant.num_velocities(a)]))
        demux.set_name(f"{arm.name}.state_split")
        builder.Connect(plant.get_state_output_port(a), demux.get_input_port())
        builder.ExportOutput(demux.get_output_port(0), f"{arm.name}.position")
        builder.ExportOutput(demux.get_output_port(1), f"{arm.name}.velocity")
        poses[f"{arm.hand_name}.pose"] = plant.GetFrameByName(PALM_CONTACT, h)
    for box in scenario.boxes:
        poses[f"{box.name}.pose"] = plant.GetBodyByName(box.name, instances[box.name]).body_frame()
    if poses:
        frame_poses = builder.AddSystem(FramePoses(plant, poses))
        frame_poses.set_name("frame_poses")
        builder.Connect(plant.get_body_poses_output_port(), frame_poses.get_input_port())
        for name in poses:
            builder.ExportOutput(frame_poses.GetOutputPort(name), name)

    _add_contact_sensing(builder, plant, scenario)

    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    if meshcat is not None:
        from pydrake.visualization import AddDefaultVisualization

        AddDefaultVisualization(builder, meshcat)
    diagram = builder.Build()
    diagram.set_name(f"station.{scenario.name}")
    return diagram


def _add_contact_sensing(
    builder: DiagramBuilder, plant: MultibodyPlant, scenario: Scenario
) -> None:
    """Contact distributions for the configured pairs and the tactile pin's vibration sensor."""
    if scenario.contact_pairs:
        from systems.contact import ContactPair, add_contact_distributions

        pairs = [
            ContactPair(p.name, tuple(p.body_a), tuple(p.body_b), frame=p.frame_body or None)
            for p in scenario.contact_pairs
        ]
        contacts = add_contact_distributions(builder, plant, pairs, name="contact_distributions")
        for p in scenario.contact_pairs:
            builder.ExportOutput(contacts.get_pair_output_port(p.name), f"contact.{p.name}")
    if scenario.vibration is not None:
        from systems.tactile import RobotNoise, make_vibration_sensor

        v = scenario.vibration
        pin = _pin_force_source(builder, plant, v)
        noise = None
        if v.robot_hum_amplitudes or v.robot_broadband_std > 0:
            noise = RobotNoise(
                hum_fundamental_hz=v.robot_hum_hz,
                hum_amplitudes=tuple(v.robot_hum_amplitudes),
                broadband_std=v.robot_broadband_std,
                seed=v.noise_seed,
            )
        # noiseless fixed-axis sensing: C++ primitives; otherwise the Python VibrationSensor
        sensor = builder.AddSystem(
            make_vibration_sensor(
                v.rate_hz,
                v.window_s,
                robot_noise=noise,
                axis=tuple(v.axis) if v.axis else None,
                name="vibration_sensor",
            )
        )
        builder.Connect(pin.get_output_port(), sensor.GetInputPort("pin.contact_force"))
        builder.ExportOutput(sensor.GetOutputPort("vibration.signal"), "vibration.signal")
        builder.ExportOutput(sensor.GetOutputPort("vibration.window"), "vibration.window")
        builder.ExportOutput(pin.get_output_port(), "pin.contact_force")


def _pin_force_source(builder: DiagramBuilder, plant: MultibodyPlant, v) -> object:
    """The system whose 3-vector output is the force the vibration sensor senses.

    With ``sensing_joint`` a C++ ``MatrixGain`` puts that joint's generalized contact force
    (newtons, sign flipped so that pressing is positive) in the z entry; the plant computes it
    in every step anyway. Otherwise ``PinContactForce`` sums the contact results on the pin body,
    which makes the plant compute its full contact results at the sensor rate.
    """
    if not v.sensing_joint:
        from systems.contact import PinContactForce

        pin = builder.AddSystem(PinContactForce(plant, v.pin_body, name="pin_contact_force"))
        builder.Connect(plant.get_contact_results_output_port(), pin.get_input_port())
        return pin
    if "::" not in v.sensing_joint:
        raise ValueError(
            f"VibrationConfig.sensing_joint must be 'model::joint', got {v.sensing_joint!r}"
        )
    model, joint_name = v.sensing_joint.split("::", 1)
    if not plant.HasModelInstanceNamed(model):
        raise ValueError(f"VibrationConfig.sensing_joint: unknown model instance {model!r}")
    instance = plant.GetModelInstanceByName(model)
    if not plant.HasJointNamed(joint_name, instance):
        raise ValueError(f"VibrationConfig.sensing_joint: unknown joint {v.sensing_joint!r}")
    joint = plant.GetJointByName(joint_name, instance)
    if joint.num_velocities() != 1:
        raise ValueError(f"VibrationConfig.sensing_joint {v.sensing_joint!r} must have 1 dof")
    # velocity index of the joint within its model instance's generalized forces
    start = joint.velocity_start()
    first = min(
        plant.get_joint(j).velocity_start()
        for j in plant.GetJointIndices(instance)
        if plant.get_joint(j).num_velocities() > 0
    )
    D = np.zeros((3, plant.num_velocities(instance)))
    D[2, start - first] = -1.0
    gain = builder.AddSystem(MatrixGain(D))
    gain.set_name("pin_contact_force")
    builder.Connect(
        plant.get_generalized_contact_forces_output_port(instance), gain.get_input_port()
    )
    return gain
