"""The simulated materials data set of [1]_: strokes and images of textured plates.

What is made (materials, surfaces, lines, noise and image parameters) is planned by
:class:`diagrams.tactile.DatasetConfig` and :func:`diagrams.tactile.plan_surfaces`; this module
simulates and caches it.

Touch (:class:`diagrams.tactile.StrokeRig` on the ``tactile_bench`` station, plant at the
sensor's 5 kHz): each surface is a ``plate_size`` plate; ``n_regions`` regions ``region_spacing``
apart, each of ``n_passes`` parallel passes ``pass_spacing`` apart, all with the same task-space
motion (the pin starts ``approach_height`` above its line, presses ``press_depth`` in
``press_time``, settles, speeds up in ``accel_time`` and strokes ``stroke_length`` at
``stroke_speed``; no lift is simulated). The signal kept per pass is the vibration sensor's
output during the constant-speed part; a region's passes are concatenated (the features segment
them apart and pool them, ``tactile_pass_samples``). The robot's own vibrations
(:func:`robot_vibration`: a hum per joint tied to the simulated joint speeds and joint noise, the
protocol's rule 4) reach the tactile signal through the same sensor chain: the sensor
(``systems.tactile``) is linear, so they are filtered offline with ``simulate_sensor`` and added
to the station's noise-free signal, exactly what an in-loop source would give, without
rebuilding the station per stroke. The file stores the noise-free signal (``tactile_texture``),
the robot's vibration at level 1 of the level rule (``tactile_robot``, :func:`robot_scales`) and
their sum (``tactile_signals``).

Vision (:func:`diagrams.tactile.render_plate_images`): ``n_images`` grayscale images per surface
from ``RgbdSensor`` cameras (VTK, headless) with different in-plane rotations and light
intensities, under a raking light; the robot's vibrations do not reach them.

Output: one npz in the layout of ``models.tactile.DATASET_LAYOUT`` (``synthetic`` =
False, plus the arrays above) and JSON metadata (``models.persistence.save_model``, kind
``TactileMaterialsDataset``): material names and specs, surfaces (each its own object: relief,
scale, colour, seeds), the bench scenario (:meth:`diagrams.scenario.Scenario.to_dict`), per pass
its robot-vibration draws, mean force and loss of contact, the level rule's scales, the loss of
contact summed up (``contact_loss``), per-image rotation and light, and the generation cost.
Cached under ``sdf.cache_dir() / "tactile_datasets"`` by a hash of the :class:`DatasetConfig` and
of the bench; generated one work unit per surface (seeded by the surface's own seed, so the data
are the same on any number of workers) with a progress bar, serially, on local worker processes
or on a Dask cluster (:mod:`diagrams.executors`); the file is written only once every surface
has succeeded.

CLI: ``python -m diagrams.tactile --out PATH [--small] [--workers N | --scheduler ADDRESS]
[--figure PNG]``.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Section 6.4.1.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import hashlib
import json
import shutil
import time
from pathlib import Path

import numpy as np

from diagrams.tactile._dataset_plan import (
    DATASET_KIND,
    DATASET_MATERIALS,
    SCHEMA_VERSION,
    DatasetConfig,
    pass_starts,
    plan_surfaces,
)
from diagrams.tactile._robot_vibration import robot_scales, robot_vibration
from models.persistence import load_model, save_model

__all__ = [
    "build_dataset",
    "dataset_passes",
    "default_path",
    "load_tactile_dataset",
    "plot_dataset",
    "simulate_surface",
]


# --------------------------------------------------------------------------- one surface
def simulate_surface(config: DatasetConfig, surface: dict, scenario=None) -> dict:
    """Strokes and images of one planned surface (see :func:`plan_surfaces`).

    Simulated on ``scenario`` (default: ``tactile_bench`` as loaded now), whose plates and contact
    pairs are replaced by the surface's plate. Every region is ``n_passes`` strokes
    (:func:`diagrams.tactile.pass_starts`), their constant-speed parts concatenated.

    Returns
    -------
    dict
        ``texture``, ``hum`` and ``noise`` (n_regions, n_region_samples) float32: the noise-free
        sensor signal and the robot's hum and joint noise through the sensor (unit levels),
        ``images`` (n_images, P, P) uint8, ``strokes`` (one dict per region, with its passes) /
        ``images_meta`` (lists of dicts), ``cpu_seconds``, ``sim_seconds`` (simulated time) and
        ``wall_seconds``.
    """
    from diagrams.scenario import PlateConfig, load_scenario
    from diagrams.tactile._stroke import StrokeConfig, StrokeRig
    from diagrams.tactile._surface_camera import CameraConfig, render_plate_images
    from sdf.surfaces import SurfaceSpec, write_surface_sdf
    from systems.tactile import simulate_sensor

    wall0, cpu0 = time.perf_counter(), time.process_time()
    rng = np.random.default_rng(surface["seed"])
    scenario = dc.replace(scenario or load_scenario("tactile_bench"))
    plate = PlateConfig(
        name="surface", kind=surface["kind"], params=dict(surface["params"]),
        seed=surface["relief_seed"], size=list(config.plate_size),
        xyz=list(scenario.plates[0].xyz), resolution=config.plate_resolution,
    )
    scenario.plates = [plate]
    scenario.contact_pairs = []
    vib = dc.replace(scenario.vibration, robot_hum_amplitudes=[], robot_broadband_std=0.0)
    scenario.vibration = vib  # noise-free in the loop; the robot's vibrations are added below
    period = 1.0 / vib.rate_hz

    def stroke(start):
        return StrokeConfig(plate="surface", start=start, angle_deg=0.0,
                            length=config.stroke_length, speed=config.stroke_speed,
                            press_depth=config.press_depth, press_time=config.press_time,
                            settle_time=config.settle_time, lift_time=0.0,
                            approach_height=config.approach_height,
                            accel_time=config.accel_time)

    regions = pass_starts(config)
    rig = StrokeRig("surface", scenario, first=stroke(regions[0][0]))
    n_keep = config.n_stroke_samples
    out = {"texture": [], "hum": [], "noise": []}
    meta, sim_seconds = [], 0.0
    for r, starts in enumerate(regions):
        parts = {k: [] for k in out}
        passes = []
        for p, start in enumerate(starts):
            st = stroke(start)
            result = rig.run(st)
            sim_seconds += st.duration
            first = int(np.searchsorted(result.t_sensor, st.stroke_window[0] - 1e-9))
            window = slice(first, first + n_keep)
            force = result.force[window]
            hum, noise, noise_meta = robot_vibration(
                config, result.t, result.joint_velocity, len(result.vibration), period, rng)
            # the station's logged signal lags its input by one sample: so do the added ones
            for key, sig in (("texture", result.vibration),
                             ("hum", np.r_[0.0, simulate_sensor(hum, period)[:-1]]),
                             ("noise", np.r_[0.0, simulate_sensor(noise, period)[:-1]])):
                seg = sig[window]
                if len(seg) != n_keep:
                    raise RuntimeError(f"region {r} pass {p} logged {len(seg)} samples, "
                                       f"expected {n_keep}")
                parts[key].append(seg)
            passes.append({"start": list(start), **noise_meta,
                           "mean_force_n": float(force[:, 2].mean()),
                           "contact_loss": float(np.mean(np.linalg.norm(force, axis=1) < 1e-6))})
        for key in out:
            out[key].append(np.concatenate(parts[key]).astype(np.float32))
        meta.append({"region": r, "passes": passes,
                     "contact_loss": float(np.mean([q["contact_loss"] for q in passes]))})
    # images: the same relief (same grid), dense visual mesh, colour + albedo map
    spec = SurfaceSpec(surface["kind"], dict(surface["params"]), seed=surface["relief_seed"])
    sdf_path = write_surface_sdf(
        spec, size=config.plate_size, resolution=config.plate_resolution,
        visual_max_triangles=400_000, color=tuple(surface["color"]), texture=True,
        albedo_variation=surface["albedo_variation"], texture_seed=surface["texture_seed"],
        max_triangles=400_000,
    )
    k = np.arange(config.n_images)
    yaws = (rng.uniform(0, 360) + k * 360.0 / config.n_images + rng.uniform(-20, 20, len(k)))
    yaws = yaws % 360.0
    intensities = rng.uniform(*config.light_intensity_range, len(k))
    camera = CameraConfig(pixels=config.image_pixels, view_size=config.image_view_size)
    images = render_plate_images(sdf_path.with_name(sdf_path.stem + "_visual.obj"), yaws,
                                 intensities, camera)
    return {
        **{key: np.stack(v) for key, v in out.items()},
        "images": images,
        "strokes": meta,
        "images_meta": [{"yaw_deg": float(a), "light_intensity": float(b)}
                        for a, b in zip(yaws, intensities, strict=True)],
        "cpu_seconds": time.process_time() - cpu0,
        "wall_seconds": time.perf_counter() - wall0,
        "sim_seconds": sim_seconds,
    }


def _surface_unit(surface: dict, config: DatasetConfig, scenario) -> dict:
    """One work unit: :func:`simulate_surface` of one planned surface (plain arguments)."""
    return simulate_surface(config, surface, scenario)


# --------------------------------------------------------------------------- assemble
# plant settings that the scenario once held as top-level fields: the bench key keeps them there
# (and leaves out the Drake config fields at their defaults), so data sets cached for a bench
# keep their keys while its physics stays the same
_TOP_LEVEL_PLANT_FIELDS = (
    "time_step", "discrete_contact_approximation", "contact_model",
    "contact_surface_representation",
)


def _bench_key(scenario) -> str:
    """An 8-hex-digit hash of everything in ``scenario`` that changes the simulated data.

    With it the plates' mesh format (``sdf.surfaces.FORMAT_VERSION``) from format 2 on: the
    same plate on another mesh simulates the same contact up to rounding, which contact with
    studs or ridges can amplify into different samples after a while.
    """
    from pydrake.multibody.plant import MultibodyPlantConfig
    from pydrake.systems.analysis import SimulatorConfig

    from sdf.surfaces import FORMAT_VERSION

    bench = scenario.to_dict()
    if FORMAT_VERSION != 1:
        bench["plate_mesh_format"] = FORMAT_VERSION
    plant, simulator = bench.pop("plant_config"), bench.pop("simulator_config")
    bench.update({k: plant.pop(k) for k in _TOP_LEVEL_PLANT_FIELDS})
    for key, fields, default in (("plant_config", plant, MultibodyPlantConfig()),
                                 ("simulator_config", simulator, SimulatorConfig())):
        changed = {k: v for k, v in fields.items() if v != getattr(default, k)}
        if changed:
            bench[key] = changed
    text = json.dumps(bench, sort_keys=True, default=float)
    return hashlib.sha1(text.encode()).hexdigest()[:8]


def default_path(config: DatasetConfig, scenario=None) -> Path:
    """Where :func:`build_dataset` caches ``config``'s data set on ``scenario``.

    ``scenario`` defaults to the ``tactile_bench`` as it is now; a bench that simulates
    differently is a new data set.
    """
    import sdf
    from diagrams.scenario import load_scenario

    bench = _bench_key(scenario or load_scenario("tactile_bench"))
    return sdf.cache_dir() / "tactile_datasets" / f"dataset_{config.key()}_{bench}.npz"


def build_dataset(
    config: DatasetConfig | None = None, path: str | Path | None = None, progress: bool = True,
    force: bool = False, *, workers: int | None = None, scheduler: str | None = None,
    executor=None,
) -> Path:
    """Generate (or reuse from the cache) a data set; return the npz path.

    Parameters
    ----------
    config : DatasetConfig, optional
        What to make (default: the full data set).
    path : str or Path, optional
        Also copy the data set there.
    progress : bool
        Show a ``tqdm`` bar over surfaces.
    force : bool
        Regenerate even if cached.
    workers, scheduler, executor
        Where the surfaces are simulated (:func:`diagrams.executors.make_executor`): ``workers``
        local processes (0: serial), a Dask ``scheduler`` address or an open ``executor``.
        Without any of them, ``config.processes`` local processes (1: serial). The data (and
        the cache key) do not depend on it.

    Returns
    -------
    Path
        ``path`` if given, else the cache file.
    """
    from diagrams.executors import describe_executor, map_units, use_executor, worker_count
    from diagrams.scenario import load_scenario

    config = config or DatasetConfig()
    if executor is None and workers is None and scheduler is None:
        workers = config.processes if config.processes > 1 else None
    scenario = load_scenario("tactile_bench")  # once: every worker simulates the same bench
    cached = default_path(config, scenario)
    if force or not cached.exists():
        surfaces = plan_surfaces(config)
        wall = time.perf_counter()
        with use_executor(executor, workers, scheduler) as ex:
            where = (describe_executor(ex), worker_count(ex))
            done = map_units(
                _surface_unit, surfaces, executor=ex,
                shared={"config": config, "scenario": scenario},
                desc="tactile data set (surfaces)", progress=progress,
                describe=lambda s: (f"surface {s['surface']} ({s['material_name']}, instance "
                                    f"{s['instance']}, seed {s['seed']})"))
        results = {s["surface"]: res for s, res in zip(surfaces, done, strict=True)}
        wall = time.perf_counter() - wall
        _write(cached, config, surfaces, results, wall, scenario, where)
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.resolve() != cached.resolve():
            shutil.copyfile(cached, path)
        return path
    return cached


def _write(path: Path, config: DatasetConfig, surfaces: list[dict], results: dict,
           wall: float, scenario, where: tuple[str, int] = ("serial", 1)) -> None:
    parts = {"texture": [], "hum": [], "noise": []}
    s_mat, s_surf, s_reg, images, i_surf, strokes, imeta = [], [], [], [], [], [], []
    for s in surfaces:
        res = results[s["surface"]]
        for key in parts:
            parts[key] += list(res[key])
        for m in res["strokes"]:
            s_mat.append(s["material"])
            s_surf.append(s["surface"])
            s_reg.append(m["region"])
        for img in res["images"]:
            images.append(img)
            i_surf.append(s["surface"])
        strokes += [{"surface": s["surface"], **m} for m in res["strokes"]]
        imeta += [{"surface": s["surface"], **m} for m in res["images_meta"]]
    texture, hum, noise = (np.stack(parts[k]) for k in ("texture", "hum", "noise"))
    hum_scale, noise_scale, texture_rms = robot_scales(texture, hum, noise,
                                                       config.hum_power_share)
    robot = (hum_scale * hum.astype(float) + noise_scale * noise.astype(float)).astype(np.float32)
    signals = (texture.astype(float) + robot).astype(np.float32)
    surface_material = np.array([s["material"] for s in surfaces])
    i_surf = np.array(i_surf)
    arrays = {
        "tactile_signals": signals,
        "tactile_texture": texture.astype(np.float32),
        "tactile_robot": robot,
        "tactile_pass_samples": np.array(config.n_stroke_samples),
        "tactile_fs": np.array(5000.0),
        "stroke_material": np.array(s_mat),
        "stroke_surface": np.array(s_surf),
        "stroke_region": np.array(s_reg),
        "images": np.stack(images).astype(np.uint8),
        "image_surface": i_surf,
        "image_material": surface_material[i_surf],
        "synthetic": np.array(False),
    }
    loss = np.array([q["contact_loss"] for m in strokes for q in m["passes"]])
    cpu = sum(r["cpu_seconds"] for r in results.values())
    sim = sum(r["sim_seconds"] for r in results.values())
    n_strokes = len(signals)
    metadata = {
        "robot_level_rule": {
            "texture_rms_median": texture_rms, "hum_scale": hum_scale,
            "noise_scale": noise_scale, "hum_power_share": config.hum_power_share,
            "robot_rms": float(np.sqrt(np.mean(np.square(robot, dtype=float))))},
        "contact_loss": {"mean": float(loss.mean()), "max_pass": float(loss.max()),
                         "passes_over_5pct": int(np.sum(loss > 0.05)), "n_passes": len(loss),
                         "per_material": {
                             config.materials[m]: float(np.mean(
                                 [q["contact_loss"] for st, mm in zip(strokes, s_mat, strict=True)
                                  if mm == m for q in st["passes"]]))
                             for m in sorted(set(s_mat))}},
        "config": config.to_dict(),
        "config_key": config.key(),
        "bench": scenario.to_dict(),
        "material_names": list(config.materials),
        "material_specs": {m: list(DATASET_MATERIALS[m]) for m in config.materials},
        "surfaces": surfaces,
        "strokes": strokes,
        "images": imeta,
        "cost": {"wall_seconds": wall, "processes": where[1], "executor": where[0],
                 "cpu_seconds": cpu,
                 "simulated_seconds": sim, "n_strokes": n_strokes, "n_regions": n_strokes,
                 "n_passes": int(len(loss)),
                 "cpu_seconds_per_stroke": cpu / n_strokes,
                 "cpu_per_simulated_second": cpu / sim},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.npz")
    save_model(tmp, DATASET_KIND, SCHEMA_VERSION, arrays, metadata)
    tmp.replace(path)


def load_tactile_dataset(path: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """Arrays (``DATASET_LAYOUT``) and metadata of a data set written by :func:`build_dataset`."""
    return load_model(path, DATASET_KIND, SCHEMA_VERSION)



def dataset_passes(arrays: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pass of a data set as a stroke of its own.

    A region's row of ``tactile_signals`` holds its passes concatenated
    (``tactile_pass_samples`` samples each); this cuts them apart.

    Parameters
    ----------
    arrays : dict
        The arrays of :func:`load_tactile_dataset`.

    Returns
    -------
    signals : numpy.ndarray, shape (n_regions * n_passes, n_pass_samples)
        One pass per row (N), the passes of a region consecutive.
    materials, regions : numpy.ndarray, shape (n_regions * n_passes,)
        Each pass's material label and region index on its surface.

    Raises
    ------
    ValueError
        When a region's samples are not a whole number of passes.
    """
    n = int(arrays["tactile_pass_samples"])
    signals = np.asarray(arrays["tactile_signals"], float)
    n_regions = len(arrays["stroke_material"])
    if signals.ndim != 2 or signals.shape[0] != n_regions or n < 1 or signals.shape[1] % n:
        raise ValueError(f"arrays['tactile_signals'] must have shape (n_regions={n_regions}, "
                         f"k * tactile_pass_samples={n}), got {signals.shape}")
    k = signals.shape[1] // n
    return (signals.reshape(-1, n), np.repeat(arrays["stroke_material"], k),
            np.repeat(arrays["stroke_region"], k))


def plot_dataset(arrays: dict, meta: dict, path: str | Path) -> Path:
    """Figure: the first image and the mean log spectrum (Welch) of every material's strokes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.signal import welch

    names = meta["material_names"]
    n = len(names)
    cols = min(n, 6)
    rows = int(np.ceil(n / cols))
    fig = plt.figure(figsize=(2.2 * cols, 2.3 * rows + 3.2))
    grid = fig.add_gridspec(rows + 1, cols, height_ratios=[1.0] * rows + [1.4])
    fs = float(arrays["tactile_fs"])
    spec_ax = fig.add_subplot(grid[rows, :])
    for m, name in enumerate(names):
        ax = fig.add_subplot(grid[m // cols, m % cols])
        ax.imshow(arrays["images"][np.flatnonzero(arrays["image_material"] == m)[0]],
                  cmap="gray", vmin=0, vmax=255)
        ax.set_title(name, fontsize=7)
        ax.axis("off")
        f, p = welch(arrays["tactile_signals"][arrays["stroke_material"] == m], fs=fs,
                     nperseg=512)
        band = (f > 5) & (f < 1500)
        spec_ax.semilogy(f[band], p[:, band].mean(0), lw=0.8, label=name)
    spec_ax.set_xlabel("frequency (Hz)")
    spec_ax.set_ylabel("PSD (N$^2$/Hz)")
    spec_ax.legend(fontsize=5, ncol=6)
    fig.suptitle(f"Simulated materials: {n} materials, {len(arrays['tactile_signals'])} strokes, "
                 f"{len(arrays['images'])} images", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    """The command line ``python -m diagrams.tactile`` (see the module docstring)."""
    from diagrams.executors import add_executor_arguments, executor_from_args

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True, help="npz path to write")
    parser.add_argument("--small", action="store_true", help="the small test data set")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--force", action="store_true", help="regenerate even if cached")
    parser.add_argument("--figure", help="also write a figure (PNG) of images and spectra")
    add_executor_arguments(parser, default_workers=2)
    args = parser.parse_args(argv)
    config = DatasetConfig.small(args.seed) if args.small else DatasetConfig(seed=args.seed)
    t = time.perf_counter()
    with executor_from_args(args) as ex:
        out = build_dataset(config, args.out, force=args.force, executor=ex)
    arrays, meta = load_tactile_dataset(out)
    print(f"{out}: {arrays['tactile_signals'].shape[0]} strokes x "
          f"{arrays['tactile_signals'].shape[1]} samples, {arrays['images'].shape[0]} images "
          f"{arrays['images'].shape[1:]}, {len(meta['material_names'])} materials; "
          f"generation {meta['cost']['wall_seconds']:.0f} s wall "
          f"({meta['cost'].get('executor', meta['cost']['processes'])}), "
          f"this call {time.perf_counter() - t:.0f} s")
    if args.figure:
        print(f"figure: {plot_dataset(arrays, meta, args.figure)}")


if __name__ == "__main__":
    main()
