"""The simulated materials data set (small preset): layout, protocol rules, robot vibration,
reproducibility, images, spectra."""

import os

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from scipy.signal import welch

from diagrams.tactile import (
    DatasetConfig,
    build_dataset,
    load_tactile_dataset,
    motion_vibration,
    pass_starts,
    plan_surfaces,
    protocol_numbers,
    robot_scales,
    robot_vibration,
    simulate_surface,
)
from diagrams.tactile._robot_vibration import FADE_SPEED
from models.tactile import DATASET_LAYOUT, with_robot_level
from systems.tactile import MotionVibration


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
    assert a["tactile_signals"].shape == (n_strokes, config.n_region_samples)
    assert a["tactile_texture"].shape == a["tactile_robot"].shape == a["tactile_signals"].shape
    assert int(a["tactile_pass_samples"]) == config.n_stroke_samples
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
    assert all(len(s["passes"]) == config.n_passes for s in meta["strokes"])
    # the pin pressed on the plate during every pass (~1 N from the 2 mm preload)
    forces = np.array([q["mean_force_n"] for s in meta["strokes"] for q in s["passes"]])
    assert np.all((forces > 0.6) & (forces < 1.5)), forces
    # loss of contact is recorded per pass and reported; it stays rare
    loss = np.array([q["contact_loss"] for s in meta["strokes"] for q in s["passes"]])
    assert meta["contact_loss"]["mean"] == pytest.approx(loss.mean())
    assert meta["contact_loss"]["mean"] < 0.1 and loss.max() < 0.25, loss


def test_robot_vibration_follows_the_level_rule(small):
    """At level 1 the robot's rms equals the median texture rms; the stored signal is the sum."""
    config, _, a, meta = small
    tex, robot = a["tactile_texture"].astype(float), a["tactile_robot"].astype(float)
    median_rms = np.median(np.sqrt(np.mean(tex**2, axis=1)))
    assert np.sqrt(np.mean(robot**2)) == pytest.approx(median_rms, rel=1e-3)
    assert meta["robot_level_rule"]["texture_rms_median"] == pytest.approx(median_rms, rel=1e-5)
    np.testing.assert_allclose(a["tactile_signals"], tex + robot, atol=1e-5)
    for level in (0.3, 3.0):
        x = with_robot_level(a, level)["tactile_signals"].astype(float) - tex
        assert np.sqrt(np.mean(x**2)) == pytest.approx(level * median_rms, rel=1e-3)
    # the hum is tied to the motion: nearly the same fundamental on every pass
    hz = np.array([q["hum_hz_mean"] for s in meta["strokes"] for q in s["passes"]])
    assert 100.0 < hz.min() and hz.max() < 500.0, hz
    assert hz.std() / hz.mean() < 0.05, hz


def test_loadable_by_the_tactile_experiments(small):
    from models.tactile import load_materials_dataset

    ds = load_materials_dataset(str(small[1]))
    assert ds["tactile_signals"].shape == small[2]["tactile_signals"].shape
    assert bool(ds["synthetic"]) is False


def test_same_seed_same_arrays(small):
    """Re-simulating one surface in this process gives the data set's arrays bit for bit."""
    config, _, a, meta = small
    plan = plan_surfaces(config)
    assert plan == plan_surfaces(DatasetConfig.small(seed=3))
    assert plan != plan_surfaces(DatasetConfig.small(seed=4))
    sid = 0
    res = simulate_surface(config, plan[sid])
    assert_array_equal(res["texture"], a["tactile_texture"][a["stroke_surface"] == sid])
    rule = meta["robot_level_rule"]
    robot = rule["hum_scale"] * res["hum"].astype(float) + rule["noise_scale"] * res["noise"]
    np.testing.assert_allclose(robot, a["tactile_robot"][a["stroke_surface"] == sid], atol=1e-6)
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


def test_surfaces_are_distinct_objects_and_regions_distinct_patches(small):
    """Two surfaces of a material differ in scale, amplitude, layout and micro-grain; on a
    periodic relief (ridges) two regions of one surface give different signals."""
    config, _, a, meta = small
    for name in config.second_instances:
        s0, s1 = [s for s in meta["surfaces"] if s["material_name"] == name]
        assert s0["object"]["scale"] != s1["object"]["scale"]
        assert s0["params"] != s1["params"]
        assert config.scale_range[0] <= s0["object"]["scale"] <= config.scale_range[1]
    sid = next(s["surface"] for s in meta["surfaces"] if s["material_name"] == "ridges_2mm")
    tex = a["tactile_texture"][a["stroke_surface"] == sid].astype(float)
    rms = np.sqrt(np.mean(tex**2, axis=1))
    assert np.sqrt(np.mean((tex[0] - tex[1]) ** 2)) > 0.2 * rms.min()


def test_robot_vibration_tied_to_the_joint_speeds():
    """A joint turning at a constant 0.5 rad/s hums at hum_hz_per_rad_s * 0.5 (and harmonics);
    a still arm makes no vibration."""
    config = DatasetConfig.small()
    t = np.arange(0.0, 1.0, 0.002)
    qdot = np.zeros((len(t), 7))
    qdot[:, 2] = 0.5
    hum, noise, meta = robot_vibration(config, t, qdot, 5000, 2e-4, np.random.default_rng(0))
    spec = np.abs(np.fft.rfft(hum))
    f = np.fft.rfftfreq(5000, 2e-4)
    assert f[spec.argmax()] == pytest.approx(config.hum_hz_per_rad_s * 0.5, abs=1.0)
    assert meta["hum_hz_mean"] == pytest.approx(190.0)
    assert np.std(noise) == pytest.approx(0.5 * meta["joint_noise_level"], rel=0.05)
    hum0, noise0, _ = robot_vibration(config, t, np.zeros_like(qdot), 5000, 2e-4,
                                      np.random.default_rng(0))
    assert not hum0.any() and not noise0.any()
    h, n, tr = robot_scales(np.ones((2, 10)), np.full((2, 10), 2.0), np.full((2, 10), 4.0), 0.5)
    assert (h, n, tr) == pytest.approx((np.sqrt(0.5) / 2, np.sqrt(0.5) / 4, 1.0))


def test_robot_hum_fades_in_up_to_fade_speed():
    """Below FADE_SPEED a joint hums at a fraction of its full amplitude and does not count as
    moving (hum_hz_mean 0); above it the hum is full and hum_hz_mean its fundamental."""
    config = DatasetConfig.small()
    t = np.arange(0.0, 1.0, 0.002)
    amplitude, hz = [], []
    for speed in (0.5 * FADE_SPEED, 2 * FADE_SPEED, 4 * FADE_SPEED):
        qdot = np.zeros((len(t), 7))
        qdot[:, 3] = speed
        hum, _, meta = robot_vibration(config, t, qdot, 5000, 2e-4, np.random.default_rng(1))
        amplitude.append(np.std(hum) / meta["hum_level"])
        hz.append(meta["hum_hz_mean"])
    assert hz == pytest.approx([0.0, config.hum_hz_per_rad_s * 2 * FADE_SPEED,
                                config.hum_hz_per_rad_s * 4 * FADE_SPEED])
    assert amplitude[0] == pytest.approx(0.5 * amplitude[1], rel=0.05)
    assert amplitude[2] == pytest.approx(amplitude[1], rel=0.05)


def _pass(n_t=50, n_joints=7):
    t = np.linspace(0.0, 0.1, n_t)
    return t, np.full((n_t, n_joints), 0.2)


@pytest.mark.parametrize("change, match", [
    ({"qdot": np.full(50, 0.2)}, "qdot must have 2 dimension"),
    ({"qdot": np.zeros((50, 0))}, "qdot must have at least one joint"),
    ({"qdot": np.full((50, 7), np.nan)}, "qdot contains NaN"),
    ({"t_joint": np.linspace(0.0, 0.1, 49)}, r"t_joint must have shape \(50\)"),
    ({"t_joint": np.zeros((50, 1))}, r"t_joint must have shape \(50\)"),
    ({"n": 0}, "n must be >= 1"),
    ({"n": 2.5}, "n must be an integer"),
    ({"period": 0.0}, "period must be > 0"),
    ({"period": np.nan}, "period must be finite"),
])
def test_robot_vibration_bad_input_names_the_argument(change, match):
    t, qdot = _pass()
    args = {"t_joint": t, "qdot": qdot, "n": 100, "period": 2e-4}
    args.update(change)
    with pytest.raises(ValueError, match=match):
        robot_vibration(DatasetConfig.small(), rng=np.random.default_rng(0), **args)


@pytest.mark.parametrize("change, match", [
    ({"texture": np.ones(10)}, "texture must have 2 dimension"),
    ({"hum": np.ones((2, 9))}, r"hum must have the shape of texture \(2, 10\)"),
    ({"noise": np.ones((3, 10))}, r"noise must have the shape of texture \(2, 10\)"),
    ({"noise": np.full((2, 10), np.inf)}, "noise contains NaN"),
    ({"hum_power_share": 1.5}, "hum_power_share must be <= 1"),
    ({"hum_power_share": -0.1}, "hum_power_share must be >= 0"),
])
def test_robot_scales_bad_input_names_the_argument(change, match):
    args = {"texture": np.ones((2, 10)), "hum": np.ones((2, 10)), "noise": np.ones((2, 10)),
            "hum_power_share": 0.5}
    args.update(change)
    with pytest.raises(ValueError, match=match):
        robot_scales(**args)


def test_robot_scales_are_zero_for_a_silent_input():
    h, n, tr = robot_scales(np.ones((2, 10)), np.zeros((2, 10)), np.full((2, 10), 2.0), 0.5)
    assert (h, n, tr) == pytest.approx((0.0, np.sqrt(0.5) / 2, 1.0))


def test_robot_motion_vibration_fades_in_as_the_data_set():
    """The in-loop model's fade-in speed is the data set's, and MotionVibration accepts it."""
    meta = {"robot_level_rule": {"hum_scale": 0.02, "noise_scale": 0.01}}
    robot = motion_vibration(DatasetConfig.small(), np.random.default_rng(0), meta)
    assert robot["fade_speed"] == FADE_SPEED
    MotionVibration(rate_hz=5000.0, window_seconds=0.05, **robot)


def test_the_full_protocol_meets_its_rules():
    """The rules of the data-set plan's docstring, on the full configuration."""
    config = DatasetConfig()
    n = protocol_numbers(config)
    assert n["median_period"] == pytest.approx(3e-3)
    assert n["median_fundamental_hz"] >= 80.0  # 4 bins of a 50 ms segment
    assert n["worst_follow_force_n"] <= 0.5 * n["preload_n"]
    assert n["travel_margin"] > 0
    assert n["segments_per_region"] == 88 and n["seconds_per_region"] > 3.6
    starts = pass_starts(config)
    assert len(starts) == config.n_regions and all(len(r) == config.n_passes for r in starts)
    ys = np.array([[y for _, y in r] for r in starts])
    assert_array_equal(np.diff(ys, axis=1) > 0, True)
    assert (ys[1:, 0] - ys[:-1, -1]).min() > 2.5e-3  # regions are separate patches


def test_config_checks_its_arguments():
    with pytest.raises(ValueError, match="materials must be names"):
        DatasetConfig(materials=("velvet",))
    with pytest.raises(ValueError, match="does not fit across the plate"):
        DatasetConfig(n_regions=9)
    with pytest.raises(ValueError, match="passes"):
        DatasetConfig(n_passes=20, pass_spacing=1e-3)
    with pytest.raises(ValueError, match="n_passes must be an integer >= 1"):
        DatasetConfig(n_passes=0)
    with pytest.raises(ValueError, match="second_instances must be among materials"):
        DatasetConfig(materials=("ridges_2mm",), second_instances=("studs",))
    assert DatasetConfig().key() == DatasetConfig(processes=1).key()
    assert DatasetConfig().key() != DatasetConfig(seed=1).key()
    full = DatasetConfig()
    assert len(full.materials) >= 17
    assert len(full.materials) + len(full.second_instances) == 26


def test_dataset_passes_cuts_every_region_into_its_passes():
    from diagrams.tactile import dataset_passes

    arrays = {"tactile_pass_samples": np.array(3), "stroke_material": np.array([4, 7]),
              "stroke_region": np.array([0, 1]),
              "tactile_signals": np.arange(12, dtype=np.float32).reshape(2, 6)}
    X, materials, regions = dataset_passes(arrays)
    np.testing.assert_array_equal(X, [[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11]])
    np.testing.assert_array_equal(materials, [4, 4, 7, 7])
    np.testing.assert_array_equal(regions, [0, 0, 1, 1])
    with pytest.raises(ValueError, match="tactile_signals"):
        dataset_passes({**arrays, "tactile_pass_samples": np.array(4)})
