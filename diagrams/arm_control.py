"""Compliant hand-pose control of one arm: differential IK + joint impedance + gravity compensation.

Why this design: the station takes desired *hand poses* (what DMPs produce). Drake's C++
``DifferentialInverseKinematicsIntegrator`` turns them into joint positions inside the joint
position and velocity limits (a small QP per control period), in compiled code rather than a
Python QP at the same rate. Its joint positions are integrated open loop, so a hand pose
commanded *inside* an object leaves a bounded joint error: the plant's PD actuators
(``drake:controller_gains``) then press with a bounded force (joint stiffness x error), the
compliant squeeze that the bimanual grasp needs. ``InverseDynamics`` in gravity-compensation mode
on a control plant (the arm with the hand lumped into one body) feeds the weight forward, so
that the PD actuators need no steady error to hold the arm up.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsIntegrator,
    DifferentialInverseKinematicsParameters,
    InverseKinematics,
)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, ModelInstanceIndex
from pydrake.solvers import Solve
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, StateInterpolatorWithDiscreteDerivative

__all__ = ["ArmControl", "add_arm_control", "make_control_plant", "solve_initial_posture"]

FLANGE = "flange"
PALM_CONTACT = "palm_contact"


@dc.dataclass
class ArmControl:
    """Handles to one arm's controller systems (for tests and custom wiring).

    Attributes
    ----------
    control_plant : MultibodyPlant
        The arm with its hand lumped into one body (:func:`make_control_plant`).
    q0 : ndarray, shape (7,)
        Initial joint positions (rad).
    X_W_hand0 : RigidTransform
        Initial palm-contact pose in the world.
    dik : DifferentialInverseKinematicsIntegrator
        Its ``X_AE_desired`` input is left for the caller to connect.
    gravity : InverseDynamics
        The gravity compensation feeding the arm's actuation input.
    interpolator : StateInterpolatorWithDiscreteDerivative
        Desired joint state (positions, velocities) for the plant's PD actuators.
    """

    control_plant: MultibodyPlant
    q0: np.ndarray
    X_W_hand0: RigidTransform
    dik: DifferentialInverseKinematicsIntegrator
    gravity: InverseDynamics
    interpolator: StateInterpolatorWithDiscreteDerivative


def make_control_plant(
    plant: MultibodyPlant,
    arm: ModelInstanceIndex,
    hand: ModelInstanceIndex,
    arm_file: str,
    X_W_base: RigidTransform,
) -> MultibodyPlant:
    """The arm alone, with the hand lumped into one rigid body welded to the flange.

    The lumped body has the hand's composite spatial inertia about the flange (fingers at their
    default positions) and carries a ``palm_contact`` frame at the hand's palm-contact pose.
    """
    context = plant.CreateDefaultContext()
    flange = plant.GetFrameByName(FLANGE, arm)
    hand_bodies = plant.GetBodyIndices(hand)
    M_F = plant.CalcSpatialInertia(context, flange, hand_bodies)
    X_F_contact = plant.GetFrameByName(PALM_CONTACT, hand).CalcPose(context, flange)

    control = MultibodyPlant(0.0)
    (arm_c,) = Parser(control).AddModels(arm_file)
    control.WeldFrames(control.world_frame(), control.GetFrameByName("base", arm_c), X_W_base)
    flange_c = control.GetFrameByName(FLANGE, arm_c)
    body = control.AddRigidBody("hand_lumped", arm_c, M_F)
    control.WeldFrames(flange_c, body.body_frame(), RigidTransform())
    control.AddFrame(FixedOffsetFrame(PALM_CONTACT, body.body_frame(), X_F_contact))
    control.Finalize()
    return control


def solve_initial_posture(
    control_plant: MultibodyPlant,
    X_W_target: RigidTransform,
    seed: np.ndarray,
    arm_name: str,
    restarts: int = 12,
) -> np.ndarray:
    """Joint positions (rad, shape (7,)) that put ``palm_contact`` at ``X_W_target``.

    The constraints hold the position within 0.1 mm and the orientation within 1 mrad. Solves
    from ``seed`` and, if that fails, from ``restarts`` seeded perturbations of it; among the
    solutions the one closest to ``seed`` wins, so the posture is deterministic.

    Raises
    ------
    ValueError
        Naming ``arm_name`` when no start reaches the pose.
    """
    frame = control_plant.GetFrameByName(PALM_CONTACT)
    p = X_W_target.translation()
    lower = control_plant.GetPositionLowerLimits()
    upper = control_plant.GetPositionUpperLimits()
    rng = np.random.default_rng(0)
    guesses = [seed] + [
        np.clip(seed + rng.normal(0.0, 0.6, len(seed)), lower, upper) for _ in range(restarts)
    ]
    best = None
    for guess in guesses:
        ik = InverseKinematics(control_plant)
        ik.AddPositionConstraint(
            frame, np.zeros(3), control_plant.world_frame(), p - 1e-4, p + 1e-4
        )
        ik.AddOrientationConstraint(
            frame,
            RigidTransform().rotation(),
            control_plant.world_frame(),
            X_W_target.rotation(),
            1e-3,
        )
        q = ik.q()
        prog = ik.get_mutable_prog()
        prog.AddQuadraticErrorCost(np.eye(len(seed)), seed, q)
        prog.SetInitialGuess(q, guess)
        result = Solve(prog)
        if result.is_success():
            sol = result.GetSolution(q)
            if best is None or np.linalg.norm(sol - seed) < np.linalg.norm(best - seed):
                best = sol
            if np.linalg.norm(sol - seed) < 1.0:
                break
    if best is None:
        raise ValueError(
            f"initial hand pose of {arm_name!r} is not reachable: xyz={p.tolist()}, "
            f"rpy={RollPitchYaw(X_W_target.rotation()).vector().tolist()}"
        )
    return best


def add_arm_control(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    arm: ModelInstanceIndex,
    hand: ModelInstanceIndex,
    arm_file: str,
    X_W_base: RigidTransform,
    X_W_hand0: RigidTransform,
    joint_seed: np.ndarray,
    control_period: float,
    arm_name: str,
) -> ArmControl:
    """Add and wire one arm's controller and set the arm's default posture.

    Parameters
    ----------
    builder : DiagramBuilder
        Holds ``plant``.
    plant : MultibodyPlant
        The finalised station plant.
    arm, hand : ModelInstanceIndex
        The arm's and its hand's model instances in ``plant``.
    arm_file : str
        The arm's model file (for the control plant).
    X_W_base : RigidTransform
        Pose of the arm's base in the world.
    X_W_hand0 : RigidTransform
        Initial palm-contact pose; the initial posture is solved for it.
    joint_seed : array_like, shape (7,)
        Initial guess of the posture (rad).
    control_period : float
        Period of the differential IK and of the desired-state interpolator (s).
    arm_name : str
        Prefix of the added systems' names (``<arm_name>.diff_ik``, ...).

    Returns
    -------
    ArmControl
        Handles; the input ``X_AE_desired`` of ``dik`` is left for the caller to connect.
    """
    control = make_control_plant(plant, arm, hand, arm_file, X_W_base)
    q0 = solve_initial_posture(control, X_W_hand0, np.asarray(joint_seed), arm_name)
    control.SetDefaultPositions(q0)
    plant.SetDefaultPositions(arm, q0)

    params = DifferentialInverseKinematicsParameters(
        control.num_positions(), control.num_velocities()
    )
    params.set_joint_position_limits(
        (control.GetPositionLowerLimits(), control.GetPositionUpperLimits())
    )
    v_max = 0.9 * control.GetVelocityUpperLimits()
    params.set_joint_velocity_limits((-v_max, v_max))
    params.set_nominal_joint_position(q0)
    params.set_joint_centering_gain(0.5 * np.eye(control.num_positions()))
    params.set_end_effector_translational_velocity_limits([-0.6] * 3, [0.6] * 3)
    dik = builder.AddSystem(
        DifferentialInverseKinematicsIntegrator(
            control,
            control.world_frame(),
            control.GetFrameByName(PALM_CONTACT),
            control_period,
            params,
        )
    )
    dik.set_name(f"{arm_name}.diff_ik")
    use_state = builder.AddSystem(ConstantValueSource(AbstractValue.Make(False)))
    use_state.set_name(f"{arm_name}.use_robot_state")
    builder.Connect(use_state.get_output_port(), dik.GetInputPort("use_robot_state"))
    builder.Connect(plant.get_state_output_port(arm), dik.GetInputPort("robot_state"))

    interp = builder.AddSystem(
        StateInterpolatorWithDiscreteDerivative(control.num_positions(), control_period, True)
    )
    interp.set_name(f"{arm_name}.desired_state")
    builder.Connect(dik.GetOutputPort("joint_positions"), interp.get_input_port())
    builder.Connect(interp.get_output_port(), plant.get_desired_state_input_port(arm))

    gravity = builder.AddSystem(
        InverseDynamics(control, InverseDynamics.InverseDynamicsMode.kGravityCompensation)
    )
    gravity.set_name(f"{arm_name}.gravity_compensation")
    builder.Connect(plant.get_state_output_port(arm), gravity.get_input_port_estimated_state())
    builder.Connect(
        gravity.get_output_port_generalized_force(), plant.get_actuation_input_port(arm)
    )
    return ArmControl(control, q0, X_W_hand0, dik, gravity, interp)
