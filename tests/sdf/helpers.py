"""Shared plant-building helpers for the sdf model tests (the station's settings)."""

from __future__ import annotations

from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    ContactModel,
    DiscreteContactApproximation,
)
from pydrake.systems.framework import DiagramBuilder

TIME_STEP = 1e-3


def make_builder_plant(time_step: float = TIME_STEP):
    """A DiagramBuilder with a discrete SAP plant, hydroelastic contact with point fallback."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    plant.set_contact_model(ContactModel.kHydroelasticWithFallback)
    return builder, plant, scene_graph


def add_model(plant, path, name: str | None = None):
    """Parse one model file into ``plant``, optionally renaming its instance to ``name``."""
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    (instance,) = parser.AddModels(str(path))
    if name is not None:
        plant.RenameModelInstance(instance, name)
    return instance
