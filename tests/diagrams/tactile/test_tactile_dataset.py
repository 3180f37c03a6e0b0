"""The simulated materials data set (small preset): layout, reproducibility, images, spectra."""

import os

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from scipy.signal import welch

from diagrams.tactile import (
    DatasetConfig,
    build_dataset,
    load_tactile_dataset,
    plan_surfaces,
    simulate_surface,
)
from models.tactile import DATASET_LAYOUT


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small data set built in a temporary cache (``MULTIPHASE_CACHE``), 2 processes."""
    cache = tmp_path_factory.mktemp("cache")
    old = os.environ.get("MULTIPHASE_CACHE")
    os.environ["MULTIPHASE_CACHE"] = str(cache)
    try:
        config = DatasetConfig.small(seed=3)
        path = build_dataset(config, progress=False)
        arrays, meta = load_tactile_dataset(path)
        yield config, path, arrays, meta
    finally:
        if old is None:
            os.environ.pop("MULTIPHASE_CACHE", None)
        else:
            os.environ["MULTIPHASE_CACHE"] = old


def test_layout_shapes_and_dtypes(small):
    config, path, a, meta = small
    assert str(path).startswith(os.environ["MULTIPHASE_CACHE"])
    assert set(DATASET_LAYOUT) <= set(a)
    n_surfaces = len(config.materials) + len(config.second_instances)
    n_strokes = n_surfaces * config.n_regions
    assert a["tactile_signals"].shape == (n_strokes, config.n_stroke_samples)
    assert a["tactile_signals"].dtype == np.float32
    assert np.all(np.isfinite(a["tactile_signals"]))
    assert float(a["tactile_fs"]) == 5000.0
    for key in ("stroke_material", "stroke_surface", "stroke_region"):
        assert a[key].shape == (n_strokes,) and a[key].dtype.kind == "i"
    assert_array_equal(np.bincount(a["stroke_surface"]), np.full(n_surfaces, config.n_regions))
    assert_array_equal(np.unique(a["stroke_material"]), np.arange(len(config.materials)))
    n_images = n_surfaces * config.n_images
    assert a["images"].shape == (n_images, config.image_pixels, config.image_pixels)
    assert a["images"].dtype == np.uint8
    assert a["image_surface"].shape == a["image_material"].shape == (n_images,)
    # an image's material is its surface's, as for the strokes
    pairs = zip(a["stroke_surface"], a["stroke_material"], strict=True)
    surface_material = {int(s): int(m) for s, m in pairs}
    assert all(surface_material[int(s)] == int(m)
               for s, m in zip(a["image_surface"], a["image_material"], strict=True))
    assert bool(a["synthetic"]) is False
    assert meta["material_names"] == list(config.materials)
    assert len(meta["strokes"]) == n_strokes and len(meta["images"]) == n_images
    # the pin pressed on the plate during every stroke (~0.5 N from the 1 mm press)
    forces = np.array([s["mean_force_n"] for s in meta["strokes"]])
    assert np.all((forces > 0.2) & (forces < 1.5)), forces
    assert min(s["contact_fraction"] for s in meta["strokes"]) > 0.9


def test_loadable_by_the_tactile_experiments(small):
    from models.tactile import load_materials_dataset

    ds = load_materials_dataset(str(small[1]))
    assert ds["tactile_signals"].shape == small[2]["tactile_signals"].shape
    assert bool(ds["synthetic"]) is False


def test_same_seed_same_arrays(small):
    """Re-simulating one surface in this process gives the data set's arrays bit for bit."""
    config, _, a, _ = small
    plan = plan_surfaces(config)
    assert plan == plan_surfaces(DatasetConfig.small(seed=3))
    assert plan != plan_surfaces(DatasetConfig.small(seed=4))
    sid = 0
    res = simulate_surface(config, plan[sid])
    assert_array_equal(res["signals"], a["tactile_signals"][a["stroke_surface"] == sid])
    assert_array_equal(res["images"], a["images"][a["image_surface"] == sid])


def test_images_differ_between_rotations_and_colour_variants(small):
    config, _, a, meta = small
    imgs = a["images"].astype(float)
    first = a["image_surface"] == 0
    rot = np.abs(imgs[first][0] - imgs[first][1]).mean()
    assert rot > 5.0, rot  # grey levels
    yaws = [m["yaw_deg"] for m in meta["images"] if m["surface"] == 0]
    assert abs(((yaws[0] - yaws[1] + 180) % 360) - 180) > 30
    for name in config.second_instances:
        mid = config.materials.index(name)
        s0, s1 = [s["surface"] for s in meta["surfaces"] if s["material"] == mid]
        c0 = np.array(meta["surfaces"][s0]["color"])
        c1 = np.array(meta["surfaces"][s1]["color"])
        assert np.abs(c0 - c1).max() > 0.1
        mean0 = imgs[a["image_surface"] == s0].mean(0)
        diff = np.abs(mean0 - imgs[a["image_surface"] == s1].mean(0))
        assert diff.mean() > 5.0, (name, diff.mean())


def _surface_spectra(a) -> dict[int, np.ndarray]:
    """Mean log power spectral density (Welch, 5 Hz - 1 kHz) of each surface's strokes."""
    out = {}
    for sid in np.unique(a["stroke_surface"]):
        f, p = welch(a["tactile_signals"][a["stroke_surface"] == sid], fs=5000.0, nperseg=256)
        band = (f > 5) & (f < 1000)
        out[int(sid)] = np.log(p[:, band] + 1e-20).mean(0)
    return out


def test_instances_of_a_material_are_closer_in_touch_than_other_materials(small):
    config, _, a, meta = small
    spectra = _surface_spectra(a)
    material = {s["surface"]: s["material"] for s in meta["surfaces"]}
    for name in config.second_instances:
        mid = config.materials.index(name)
        s0, s1 = [s for s, m in material.items() if m == mid]
        same = np.linalg.norm(spectra[s0] - spectra[s1])
        others = [np.linalg.norm(spectra[s0] - spectra[s]) for s, m in material.items()
                  if m != mid]
        assert same < 0.8 * min(others), (name, same, min(others))


def test_config_checks_its_arguments():
    with pytest.raises(ValueError, match="materials must be names"):
        DatasetConfig(materials=("velvet",))
    with pytest.raises(ValueError, match="does not fit across the plate"):
        DatasetConfig(n_regions=9)
    with pytest.raises(ValueError, match="second_instances must be among materials"):
        DatasetConfig(materials=("ridges_2mm",), second_instances=("studs",))
    assert DatasetConfig().key() == DatasetConfig(processes=1).key()
    assert DatasetConfig().key() != DatasetConfig(seed=1).key()
    full = DatasetConfig()
    assert len(full.materials) >= 17
    assert len(full.materials) + len(full.second_instances) == 26


def test_repeated_strokes_of_a_line_differ_by_the_robots_vibrations_only():
    """``n_repeats = 2`` on one line: the two strokes share the simulated contact, so their
    difference is the difference of two robot-vibration draws (small next to the signal, and
    with the hum's spectral peaks), and both carry the line's region index."""
    import dataclasses as dc

    config = dc.replace(DatasetConfig.small(seed=3), n_regions=1, n_repeats=2, n_images=1)
    assert DatasetConfig.small(seed=3).key() == dc.replace(config, n_regions=3, n_repeats=1,
                                                            n_images=2).key()
    assert config.key() != dc.replace(config, n_repeats=1).key()
    res = simulate_surface(config, plan_surfaces(config)[0])
    assert res["signals"].shape == (2, config.n_stroke_samples)
    assert [(m["region"], m["repeat"]) for m in res["strokes"]] == [(0, 0), (0, 1)]
    assert res["strokes"][0]["hum_hz"] != res["strokes"][1]["hum_hz"]
    x = res["signals"].astype(float)
    diff = x[0] - x[1]
    rms = np.sqrt(np.mean(x * x, axis=1))
    assert 0.05 * rms.min() < np.sqrt(np.mean(diff * diff)) < 0.6 * rms.min()
    with pytest.raises(ValueError, match="n_repeats must be an integer >= 1"):
        DatasetConfig(n_repeats=0)
