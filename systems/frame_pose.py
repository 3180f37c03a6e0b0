"""Poses of named frames as 7-vectors, computed from the plant's ``body_poses`` output."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame
from pydrake.systems.framework import LeafSystem, ValueProducer

from systems.pose_vector import POSE_SIZE, pose_to_vector

__all__ = ["FramePoses"]


class FramePoses(LeafSystem):
    """Outputs the world pose of each given frame as ``[x y z qw qx qy qz]``.

    Input port ``body_poses`` takes the plant's ``body_poses`` output (one RigidTransform per
    body). One output port (7; metres, unit quaternion) per frame, named as given (e.g.
    ``left_hand.pose``). Outputs are
    computed on demand only (no events), so an unused port costs nothing.

    Parameters
    ----------
    plant : MultibodyPlant
        The finalised plant.
    frames : dict of str to Frame
        Output port name -> frame of ``plant``.

    Examples
    --------
    >>> from pydrake.math import RigidTransform
    >>> from pydrake.multibody.plant import MultibodyPlant
    >>> from pydrake.multibody.tree import SpatialInertia
    >>> from pydrake.systems.framework import DiagramBuilder
    >>> from systems.frame_pose import FramePoses
    >>> builder = DiagramBuilder()
    >>> plant = builder.AddSystem(MultibodyPlant(0.0))
    >>> box = plant.AddRigidBody("box", SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
    >>> plant.Finalize()
    >>> plant.SetDefaultFloatingBaseBodyPose(box, RigidTransform([0.1, 0.2, 0.3]))
    >>> poses = builder.AddSystem(FramePoses(plant, {"box.pose": box.body_frame()}))
    >>> builder.Connect(plant.get_body_poses_output_port(), poses.get_input_port())
    >>> diagram = builder.Build()
    >>> context = poses.GetMyContextFromRoot(diagram.CreateDefaultContext())
    >>> poses.GetOutputPort("box.pose").Eval(context)
    array([0.1, 0.2, 0.3, 1. , 0. , 0. , 0. ])
    """

    def __init__(self, plant: MultibodyPlant, frames: dict[str, Frame]) -> None:
        super().__init__()
        self._body_poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self._frames = [(int(frame.body().index()), frame.GetFixedPoseInBodyFrame())
                        for frame in frames.values()]
        # all frames at once: the plant's pose list is converted to Python once per evaluation
        self._cache = self.DeclareCacheEntry(
            "frame_poses",
            ValueProducer(allocate=AbstractValue.Make(np.zeros((len(frames), POSE_SIZE))).Clone,
                          calc=self._calc_all),
            prerequisites_of_calc={self._body_poses.ticket()},
        )
        for k, name in enumerate(frames):
            self.DeclareVectorOutputPort(
                name,
                POSE_SIZE,
                lambda context, out, k=k: out.SetFromVector(self._cache.Eval(context)[k]),
                prerequisites_of_calc={self._cache.ticket()},
            )

    def _calc_all(self, context, value: AbstractValue) -> None:
        X_WB = self._body_poses.Eval(context)
        value.set_value(np.array([pose_to_vector(X_WB[i] @ X_BF) for i, X_BF in self._frames]))
