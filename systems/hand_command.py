"""Sample-and-hold of a hand's desired pose and grip (the station's ``<hand>.*_desired`` inputs)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from systems.pose_vector import POSE_SIZE, pose_to_vector, vector_to_pose

__all__ = ["HandCommandHold"]


class HandCommandHold(LeafSystem):
    """Samples a hand's desired pose and grip at the control period and holds them.

    An unconnected input keeps the initial value, so a station with no command holds its
    posture.

    Input ports
    -----------
    pose_desired : (7,)
        Desired palm-contact pose ``[x y z qw qx qy qz]`` in the world (m).
    grip_desired : (1,)
        Desired finger opening (m); each of the two fingers moves by half of it.

    Output ports
    ------------
    X_WE_desired : RigidTransform (abstract)
        The held pose, for ``DifferentialInverseKinematicsIntegrator``.
    finger_state_desired : (2 * n_fingers,)
        Desired finger positions then zero velocities, for the plant's PD actuators.

    Parameters
    ----------
    period : float
        Sampling period (s).
    initial_pose : RigidTransform
        Pose held until a command arrives.
    initial_grip : float
        Opening held until a command arrives (m).
    n_fingers : int
        Number of prismatic finger joints (default 2).

    Examples
    --------
    >>> from pydrake.math import RigidTransform
    >>> from systems.hand_command import HandCommandHold
    >>> hold = HandCommandHold(0.01, RigidTransform([0.5, 0.0, 1.0]), initial_grip=0.04)
    >>> context = hold.CreateDefaultContext()
    >>> hold.GetOutputPort("finger_state_desired").Eval(context)  # each finger opens 2 cm
    array([0.02, 0.02, 0.  , 0.  ])
    >>> hold.GetOutputPort("X_WE_desired").Eval(context).translation()
    array([0.5, 0. , 1. ])
    """

    def __init__(
        self, period: float, initial_pose: RigidTransform, initial_grip: float, n_fingers: int = 2
    ) -> None:
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be > 0 s, got {period}")
        self._n_fingers = n_fingers
        self._pose_in = self.DeclareVectorInputPort("pose_desired", POSE_SIZE)
        self._grip_in = self.DeclareVectorInputPort("grip_desired", 1)
        self._pose_state = self.DeclareDiscreteState(pose_to_vector(initial_pose))
        self._finger_state = self.DeclareDiscreteState(self._finger_vector(initial_grip))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareAbstractOutputPort(
            "X_WE_desired",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_pose,
            prerequisites_of_calc={self.discrete_state_ticket(self._pose_state)},
        )
        self.DeclareStateOutputPort("finger_state_desired", self._finger_state)

    def _finger_vector(self, grip: float) -> np.ndarray:
        q = np.full(self._n_fingers, 0.5 * float(grip))
        return np.concatenate([q, np.zeros(self._n_fingers)])

    def _update(self, context, discrete_state) -> None:
        if self._pose_in.HasValue(context):
            discrete_state.set_value(self._pose_state, self._pose_in.Eval(context))
        if self._grip_in.HasValue(context):
            grip = self._grip_in.Eval(context)[0]
            discrete_state.set_value(self._finger_state, self._finger_vector(grip))

    def _calc_pose(self, context, output) -> None:
        v = context.get_discrete_state(self._pose_state).get_value()
        output.set_value(vector_to_pose(v))
