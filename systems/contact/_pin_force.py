"""The net contact force on one body (the tactile pin) from a plant's ``ContactResults``."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from systems.contact._pairs import resolve_body

__all__ = ["PinContactForce"]


class PinContactForce(LeafSystem):
    """The net contact force on one body (N, world frame) from the plant's ``ContactResults``.

    Sums ``F_Ac_W`` of every hydroelastic surface touching the body's collision geometries (negated
    where the body is the surface's N side) and the point-contact forces (negated where the body is
    A). One ``F_Ac_W`` call per surface: no per-face work.

    Parameters
    ----------
    plant : MultibodyPlant
        Finalised plant.
    body_name : str
        The pin body (plain or ``"model::body"``); ``ValueError`` naming it if unknown.
    name : str
        System name (unique within a diagram, e.g. one per hand's pin).

    Ports
    -----
    Input ``contact_results`` (abstract ``ContactResults``); output ``pin.contact_force`` (3, N,
    world frame).

    Examples
    --------
    The ground's push on a compliant 1 kg box resting on it for 0.3 s:

    >>> from pydrake.geometry import (AddCompliantHydroelasticProperties,
    ...     AddRigidHydroelasticProperties, Box, ProximityProperties)
    >>> from pydrake.math import RigidTransform
    >>> from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    >>> from pydrake.multibody.tree import SpatialInertia
    >>> from pydrake.systems.analysis import Simulator
    >>> from pydrake.systems.framework import DiagramBuilder
    >>> from systems.contact import PinContactForce
    >>> builder = DiagramBuilder()
    >>> plant, _ = AddMultibodyPlant(
    ...     MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap"), builder)
    >>> box = plant.AddRigidBody("box", SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
    >>> soft, hard = ProximityProperties(), ProximityProperties()
    >>> AddCompliantHydroelasticProperties(0.01, 1e6, soft)
    >>> AddRigidHydroelasticProperties(hard)
    >>> _ = plant.RegisterCollisionGeometry(box, RigidTransform(), Box(0.1, 0.1, 0.1), "box", soft)
    >>> _ = plant.RegisterCollisionGeometry(
    ...     plant.world_body(), RigidTransform([0, 0, -0.05]), Box(1, 1, 0.1), "ground", hard)
    >>> plant.Finalize()
    >>> plant.SetDefaultFloatingBaseBodyPose(box, RigidTransform([0, 0, 0.0495]))
    >>> pin = builder.AddSystem(PinContactForce(plant, "box"))
    >>> builder.Connect(plant.get_contact_results_output_port(), pin.get_input_port())
    >>> simulator = Simulator(builder.Build())
    >>> _ = simulator.AdvanceTo(0.3)
    >>> force = pin.GetOutputPort("pin.contact_force").Eval(
    ...     pin.GetMyContextFromRoot(simulator.get_context()))
    >>> print(f"vertical force {force[2]:.2f} N")
    vertical force 9.81 N
    """

    def __init__(self, plant: MultibodyPlant, body_name: str, name: str = "pin_contact_force"):
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("plant must be finalized before building PinContactForce")
        body = resolve_body(plant, body_name, "body_name")
        self._geoms = {g.get_value() for g in plant.GetCollisionGeometriesForBody(body)}
        if not self._geoms:
            raise ValueError(f"body_name: body {body_name!r} has no collision geometry")
        self._body = int(body.index())
        self._port = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self.DeclareVectorOutputPort("pin.contact_force", 3, self._calc)
        self.set_name(name)

    def get_contact_results_input_port(self):
        """The ``contact_results`` input (abstract ``ContactResults``)."""
        return self._port

    def force(self, context: Context) -> np.ndarray:
        """The net contact force on the body (N, world frame), shape (3,), from ``context``."""
        results: ContactResults = self._port.Eval(context)
        F = np.zeros(3)
        geoms = self._geoms
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            s = info.contact_surface()
            if s.id_M().get_value() in geoms:
                F += info.F_Ac_W().translational()
            elif s.id_N().get_value() in geoms:
                F -= info.F_Ac_W().translational()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            if int(info.bodyB_index()) == self._body:
                F += info.contact_force()
            elif int(info.bodyA_index()) == self._body:
                F -= info.contact_force()
        return F

    def _calc(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self.force(context))
