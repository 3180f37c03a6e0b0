"""Textured surface plates: height fields, watertight meshes, SDF files, cache, and contact."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from PIL import Image
from pydrake.geometry import Mesh, Role
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from sdf import cache_dir, heightfields, model_path
from sdf.surfaces import (
    MATERIALS,
    SurfaceSpec,
    height_field,
    make_surface_mesh,
    slab_mesh,
    surface_grid,
    write_surface_sdf,
)
from tests.sdf.helpers import add_model, make_builder_plant


def _peak_frequency(signal, spacing):
    """Spatial frequency (1/m) of the largest non-DC FFT peak, refined by a parabola."""
    spectrum = np.abs(np.fft.rfft(signal - signal.mean()))
    k = int(np.argmax(spectrum[1:])) + 1
    a, b, c = np.log(spectrum[k - 1 : k + 2] + 1e-300)
    delta = 0.5 * (a - c) / (a - 2 * b + c)
    return (k + delta) / (len(signal) * spacing)


@pytest.mark.parametrize("period", [2e-3, 3e-3])
@pytest.mark.parametrize("profile", ["sine", "square", "triangle"])
def test_ridges_have_the_commanded_period(period, profile):
    x, y = surface_grid((0.06, 0.01), 2.5e-4)
    h = height_field(SurfaceSpec("ridges", {"period": period, "profile": profile}), x, y)
    dx = x[0, 1] - x[0, 0]
    row = h[h.shape[0] // 2, :-1]  # drop the duplicated end point: 240 samples over 6 cm
    assert_allclose(_peak_frequency(row, dx), 1 / period, rtol=0.01)
    assert_allclose(h.max(), 0.0, atol=1e-15)
    assert_allclose(h.min(), -3e-4, rtol=1e-3)  # the default depth, peak to valley


def test_oblique_ridges_peak_along_their_wave_vector():
    angle = np.deg2rad(30)
    x, y = surface_grid((0.04, 0.04), 2.5e-4)
    h = height_field(SurfaceSpec("ridges", {"period": 2e-3, "angle": angle}), x, y)[:-1, :-1]
    spectrum = np.abs(np.fft.fft2(h - h.mean()))
    freqs = np.fft.fftfreq(h.shape[0], d=x[0, 1] - x[0, 0])
    j, i = np.unravel_index(np.argmax(spectrum), spectrum.shape)
    k = np.array([freqs[i], freqs[j]])
    k *= np.sign(k[0])
    assert_allclose(np.linalg.norm(k), 500.0, rtol=0.03)  # 1 / 2 mm
    assert_allclose(np.arctan2(k[1], k[0]), angle, atol=np.deg2rad(3))


def test_bumps_grains_and_mosaic_statistics():
    x, y = surface_grid((0.03, 0.03), 2e-4)
    rng = np.random.default_rng(0)
    h = heightfields.bumps(x, y, rng, spacing=3e-3, radius=1e-3, height=4e-4, jitter=0.2)
    assert_allclose(h.max(), 4e-4, rtol=0.05)
    covered = np.mean(h > 0)  # ~ pi r^2 / spacing^2 = 0.349
    assert_allclose(covered, np.pi * 1e-6 / 9e-6, rtol=0.1)

    fine = heightfields.grains(x, y, np.random.default_rng(1), rms=3e-5, correlation_length=2e-4)
    coarse = heightfields.grains(x, y, np.random.default_rng(1), rms=3e-5, correlation_length=8e-4)
    assert_allclose([fine.std(), coarse.std()], [3e-5, 3e-5], rtol=1e-9)
    lag = 4  # 0.8 mm: the fine grain has decorrelated, the coarse one has not
    corr = [np.corrcoef(g[:, :-lag].ravel(), g[:, lag:].ravel())[0, 1] for g in (fine, coarse)]
    assert corr[0] < 0.3 < 0.5 < corr[1]

    spec = SurfaceSpec("mosaic", {"tile_size": 1e-2, "cement_width": 1.5e-3,
                                  "cement_depth": 6e-4}, seed=4)
    m = height_field(spec, x, y)
    tiles = m > m.max() - 3e-4 - 4e-4  # above the joints
    joint_fraction = 1 - np.mean(tiles)
    # joints: 1 - (1 - w / tile)^2 = 0.28, within the shoulder width
    assert 0.15 < joint_fraction < 0.35
    assert -m.min() > 5e-4


def test_random_textures_follow_their_seed():
    x, y = surface_grid((0.02, 0.01), 2.5e-4)
    a = height_field(SurfaceSpec("grains", seed=7), x, y)
    b = height_field(SurfaceSpec("grains", seed=7), x, y)
    c = height_field(SurfaceSpec("grains", seed=8), x, y)
    assert_allclose(a, b)
    assert np.abs(a - c).max() > 1e-5


@pytest.mark.parametrize("name", sorted(MATERIALS))
def test_material_meshes_are_closed_slabs(name):
    size, thickness = (0.06, 0.015), 5e-3
    mesh = make_surface_mesh(MATERIALS[name], size=size, thickness=thickness)
    assert mesh.is_watertight
    assert mesh.is_winding_consistent
    assert len(mesh.faces) < 70_000  # docs/drake_notes.md: keep hydroelastic meshes small
    lo, hi = mesh.bounds
    assert_allclose(lo, [-0.03, -0.0075, -thickness], atol=1e-12)
    assert_allclose(hi, [0.03, 0.0075, 0.0], atol=1e-12)
    # volume = footprint * thickness + integral of the (non-positive) relief
    x, y = surface_grid(size, 2.5e-4)
    h = height_field(MATERIALS[name], x, y)
    assert_allclose(mesh.volume, size[0] * size[1] * (thickness + h.mean()), rtol=0.01)
    assert mesh.volume > 0  # outward normals


@pytest.mark.parametrize("size", [(0.12, 0.025), (0.025, 0.12), (0.045, 0.04), (0.001, 0.003)])
def test_slab_bottom_is_strips_one_cell_wide(size):
    """The bottom's triangles stay one grid cell wide across the shorter side (no fan to the
    centre, whose long triangles slow a contact query near the plate's centre), facing -z, and
    the slab stays closed with the volume of its footprint."""
    thickness, dx = 5e-3, 2.5e-4
    x, y = surface_grid(size, dx)
    h = -1e-4 * (1 + np.sin(3000 * x) * np.cos(2000 * y))
    mesh = slab_mesh(x, y, h, thickness)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert_allclose(mesh.volume, size[0] * size[1] * (thickness + h.mean()), rtol=1e-9)
    bottom = np.all(np.isclose(mesh.triangles[:, :, 2], -thickness), axis=1)
    assert bottom.sum() == 2 * (x.shape[0] + x.shape[1]) - 6
    extent = np.ptp(mesh.triangles[bottom][:, :, :2], axis=1)  # (n, 2): x and y widths
    assert_allclose(extent.min(axis=1), dx, rtol=1e-6)
    assert np.all(mesh.face_normals[bottom][:, 2] < -0.999)


def test_write_surface_sdf_parses_as_rigid_hydroelastic(tmp_path):
    path = write_surface_sdf(MATERIALS["ridges_2mm"], directory=tmp_path)
    text = path.read_text()
    assert f"<uri>{path.stem}_collision.obj</uri>" in text  # relative paths
    visual = (tmp_path / f"{path.stem}_visual.obj").read_text()
    assert "\nvn " in visual
    n_visual = sum(line.startswith("f ") for line in visual.splitlines())
    assert n_visual <= 20_000
    builder, plant, scene_graph = make_builder_plant()
    plate = add_model(plant, path)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("plate", plate))
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    (geometry,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("plate", plate))
    props = inspector.GetProximityProperties(geometry)
    assert props.HasProperty("hydroelastic", "compliance_type")
    assert not props.HasProperty("hydroelastic", "hydroelastic_modulus")  # rigid, not compliant
    assert isinstance(inspector.GetShape(geometry), Mesh)
    assert len(inspector.GetGeometries(inspector.GetFrameId(geometry), Role.kIllustration)) == 1


def test_named_plate_has_a_top_frame(tmp_path):
    path = write_surface_sdf(MATERIALS["knurl"], size=(0.02, 0.01), name="plate_3",
                             directory=tmp_path)
    builder, plant, scene_graph = make_builder_plant()
    plate = add_model(plant, path)
    assert plant.GetModelInstanceName(plate) == "plate_3"
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("top", plate),
                     RigidTransform([0.6, 0.0, 0.75]))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    X_WP = plant.GetBodyByName("plate", plate).EvalPoseInWorld(context)
    assert_allclose(X_WP.translation(), [0.6, 0.0, 0.75])
    with pytest.raises(ValueError, match="name"):
        write_surface_sdf(MATERIALS["knurl"], name="plate 3", directory=tmp_path)


def test_textured_visual_has_a_diffuse_map(tmp_path):
    path = write_surface_sdf(MATERIALS["mosaic"], texture=True, color=(0.7, 0.5, 0.3),
                             directory=tmp_path)
    mtl = (tmp_path / f"{path.stem}_visual.mtl").read_text()
    assert f"map_Kd {path.stem}_diffuse.png" in mtl
    rgb = np.asarray(Image.open(tmp_path / f"{path.stem}_diffuse.png"), dtype=float) / 255
    assert_allclose(rgb[..., :3].reshape(-1, 3).mean(0), [0.7, 0.5, 0.3], atol=0.05)
    assert rgb[..., 0].std() > 0.02  # a brightness pattern, drawn independently of the relief
    builder, plant, scene_graph = make_builder_plant()
    add_model(plant, path)  # Drake accepts the textured visual


def test_cache_reuses_files(tmp_path, monkeypatch):
    monkeypatch.setenv("MULTIPHASE_CACHE", str(tmp_path / "cache"))
    assert cache_dir() == tmp_path / "cache"
    spec = SurfaceSpec("ridges", {"period": 2.5e-3})
    first = write_surface_sdf(spec)
    assert first.parent == tmp_path / "cache"
    stamps = {p.name: p.stat().st_mtime_ns for p in first.parent.iterdir()}
    assert len(stamps) == 3  # sdf, collision obj, visual obj
    second = write_surface_sdf(SurfaceSpec("ridges", {"period": 2.5e-3}))
    assert second == first
    assert stamps == {p.name: p.stat().st_mtime_ns for p in first.parent.iterdir()}
    other = write_surface_sdf(SurfaceSpec("ridges", {"period": 3e-3}))
    assert other != first
    assert write_surface_sdf(spec, mu=0.8) != first  # every argument is part of the key


def test_pin_presses_into_a_ridge_crest():
    path = write_surface_sdf(MATERIALS["ridges_2mm"], size=(0.02, 0.01))
    builder, plant, scene_graph = make_builder_plant()
    plate = add_model(plant, path)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("plate", plate))
    hand = add_model(plant, model_path("hand"), "hand")
    plant.Finalize()
    # approach axis down, pin apex (palm z = 0.0785, y = 0.008) 0.1 mm below a crest at x = 0
    X_WP = RigidTransform(RollPitchYaw(np.pi, 0, 0), [0.0, 0.008, 0.0785 - 1e-4])
    plant.SetDefaultFloatingBaseBodyPose(plant.GetBodyByName("palm", hand), X_WP)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.001)
    context = plant.GetMyContextFromRoot(simulator.get_context())
    results = plant.get_contact_results_output_port().Eval(context)
    assert results.num_point_pair_contacts() == 0
    assert results.num_hydroelastic_contacts() == 1
    surface = results.hydroelastic_contact_info(0).contact_surface()
    assert surface.num_faces() >= 4
    centroid = surface.centroid()
    assert_allclose(centroid[:2], [0.0, 0.0], atol=5e-4)  # on the crest under the pin


def test_bad_surface_input_is_named():
    with pytest.raises(ValueError, match="kind"):
        SurfaceSpec("velvet")
    with pytest.raises(ValueError, match="perod"):
        SurfaceSpec("ridges", {"perod": 1e-3})
    with pytest.raises(ValueError, match="max_triangles"):
        make_surface_mesh(MATERIALS["smooth"], size=(0.5, 0.5), resolution=1e-4)
    with pytest.raises(ValueError, match="thickness"):
        make_surface_mesh(SurfaceSpec("ridges", {"depth": 2e-3}), thickness=1e-3)
    with pytest.raises(ValueError, match="size"):
        make_surface_mesh(MATERIALS["smooth"], size=(0.05,))
    with pytest.raises(ValueError, match="profile"):
        height_field(SurfaceSpec("ridges", {"profile": "zigzag"}), *surface_grid((0.01, 0.01)))


def test_gallery_figure_is_written(tmp_path):
    from sdf.gallery import plot_materials

    subset = {k: MATERIALS[k] for k in ("ridges_2mm", "mosaic")}
    out = plot_materials(tmp_path / "gallery.png", subset, size=(0.02, 0.01), resolution=2e-4)
    image = np.asarray(Image.open(out))
    assert image.shape[0] > 200 and image.shape[1] > 500
    assert image[..., :3].std() > 10  # not blank
