"""The table and the generated boxes: parsing, inertia, and a box resting on the table."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from sdf import cache_dir, model_path
from sdf.objects import BOX_VARIANTS, box_inertia, make_box_sdf, write_box_sdf
from tests.sdf.helpers import add_model, make_builder_plant

TABLE_HEIGHT = 0.75


def _table_and_box(box_path, z0):
    builder, plant, scene_graph = make_builder_plant()
    table = add_model(plant, model_path("table"))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table))
    box = add_model(plant, box_path)
    plant.Finalize()
    body = plant.GetBodyByName(plant.GetModelInstanceName(box), box)
    plant.SetDefaultFloatingBaseBodyPose(body, RigidTransform([0.0, 0.0, z0]))
    return builder, plant, body


def test_table_top_frame_and_collision():
    builder, plant, scene_graph = make_builder_plant()
    table = add_model(plant, model_path("table.sdf"))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    X_WT = plant.GetFrameByName("top", table).CalcPoseInWorld(context)
    assert_allclose(X_WT.translation(), [0, 0, TABLE_HEIGHT])
    assert plant.num_positions() == 0
    assert plant.GetBodyByName("table", table).default_mass() == 20.0
    assert len(plant.GetCollisionGeometriesForBody(plant.GetBodyByName("table", table))) == 1


def test_box_inertia_is_the_solid_box_formula():
    assert_allclose(
        box_inertia((0.2, 0.3, 0.15), 1.2),
        1.2 / 12 * np.array([0.09 + 0.0225, 0.04 + 0.0225, 0.04 + 0.09]),
    )


@pytest.mark.parametrize("variant", sorted(BOX_VARIANTS))
def test_box_variants_parse_with_mass_size_and_friction(variant, tmp_path):
    spec = BOX_VARIANTS[variant]
    path = write_box_sdf(directory=tmp_path, name=f"box_{variant}", **spec.kwargs())
    builder, plant, scene_graph = make_builder_plant()
    box = add_model(plant, path)
    plant.Finalize()
    assert plant.num_positions() == 7
    body = plant.GetBodyByName(f"box_{variant}", box)
    assert body.default_mass() == spec.mass
    assert 0.5 <= spec.mass <= 1.5
    inspector = scene_graph.model_inspector()
    (geometry,) = plant.GetCollisionGeometriesForBody(body)
    assert_allclose(inspector.GetShape(geometry).size(), spec.size)
    props = inspector.GetProximityProperties(geometry)
    friction = props.GetProperty("material", "coulomb_friction")
    assert_allclose([friction.static_friction(), friction.dynamic_friction()], [spec.mu] * 2)
    context = plant.CreateDefaultContext()
    X_BF = plant.GetFrameByName("face_pos_y", box).CalcPose(context, body.body_frame())
    assert_allclose(X_BF.translation(), [0, spec.size[1] / 2, 0], atol=1e-12)
    assert_allclose(X_BF.rotation().col(2), [0, 1, 0], atol=1e-12)


def test_variants_differ_as_named():
    assert BOX_VARIANTS["heavy"].mass > BOX_VARIANTS["medium"].mass
    assert BOX_VARIANTS["slippery"].mu < BOX_VARIANTS["medium"].mu
    assert np.prod(BOX_VARIANTS["small"].size) < np.prod(BOX_VARIANTS["medium"].size)


@pytest.mark.parametrize("variant", ["medium", "heavy"])
def test_box_rests_on_table_without_penetrating(variant, tmp_path):
    spec = BOX_VARIANTS[variant]
    path = write_box_sdf(directory=tmp_path, **spec.kwargs())
    half_height = spec.size[2] / 2
    builder, plant, body = _table_and_box(path, TABLE_HEIGHT + half_height + 1e-3)  # 1 mm drop
    simulator = Simulator(builder.Build())
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    lowest = []
    for t in np.arange(0.01, 0.5 + 1e-9, 0.01):
        simulator.AdvanceTo(t)
        X_WB = plant.EvalBodyPoseInWorld(context, body)
        lowest.append(X_WB.translation()[2] - half_height)
    penetration = TABLE_HEIGHT - min(lowest)
    assert penetration < 2e-3
    assert penetration > 0.0  # it does touch: hydroelastic contact needs some overlap
    V = plant.EvalBodySpatialVelocityInWorld(context, body)
    assert np.linalg.norm(V.translational()) < 1e-3
    results = plant.get_contact_results_output_port().Eval(context)
    assert results.num_hydroelastic_contacts() == 1
    force_z = results.hydroelastic_contact_info(0).F_Ac_W().translational()[2]
    assert_allclose(abs(force_z), spec.mass * 9.81, rtol=0.02)


def test_bad_box_input_names_the_argument():
    with pytest.raises(ValueError, match="size"):
        make_box_sdf(size=(0.2, 0.3))
    with pytest.raises(ValueError, match="mass"):
        make_box_sdf(mass=-1.0)
    with pytest.raises(ValueError, match="mu"):
        make_box_sdf(mu=0.0)
    with pytest.raises(ValueError, match="name"):
        make_box_sdf(name="my box")


def test_box_cache_reuses_the_file():
    first = write_box_sdf(size=(0.2, 0.3, 0.15), mass=1.0)
    assert first.parent == cache_dir()
    mtime = first.stat().st_mtime_ns
    second = write_box_sdf(size=(0.2, 0.3, 0.15), mass=1.0)
    assert second == first and second.stat().st_mtime_ns == mtime
    assert write_box_sdf(size=(0.2, 0.3, 0.15), mass=1.1) != first


def test_missing_model_file_is_named():
    with pytest.raises(FileNotFoundError, match="no_such_robot.sdf"):
        model_path("no_such_robot")
