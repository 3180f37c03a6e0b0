"""Held-out strokes of the in-diagram tactile classifier: what limits their accuracy
(``tests/diagrams/tactile/test_tactile_classifier_station.py``).

Everything on the small data set the in-diagram test learns from (``diagrams.tactile.
heldout_stroke_dataset``: 4 materials, 6 surfaces, 3 learned regions of 3 passes per surface,
2 held-out lines halfway between them, 0.24 m/s), measured side by side in one run:

1. The relief under the pin along every learned and held-out line: the height field
   (``sdf.surfaces``, the plates' own seeds) seen by a rigid 2.5 mm-radius sphere (the pin's
   tip, ``hand_sprung_pin.sdf``) dragged along the line (the envelope ``max(h - sag)`` over the
   sphere's footprint); its standard deviation.
2. The test's classifier (``MODEL``): leave-one-region-out cross-validation over the learned
   regions (``fold_accuracy``: learned data only, how it was chosen).
3. The held-out strokes through the data set's own pipeline (``StrokeRig`` on the noise-free
   bench), then with the robot's vibration drawn ``draws`` times per stroke in three ways:
   none; the learned data set's motion-tied model from the stroke's simulated joint velocities
   (``robot_vibration``, what the in-loop ``MotionVibration`` computes); the earlier in-loop
   approximation (``robot_noise``: one hum line at the data set's mean frequency plus white
   noise). The expected held-out accuracy of each (diagnosis only: never used to choose).

Usage: ``python benchmarks/tactile_heldout_diagnosis.py [--quick] [--output-dir DIR]`` (quick: 3
noise draws, one codebook seed); writes ``tactile_heldout_diagnosis{_quick}.{md,json,png}`` to
``benchmarks/results`` (or ``DIR``).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import os
import shlex
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

import diagrams.station  # noqa: F401  (pydrake import order)
from diagrams.scenario import load_scenario
from diagrams.tactile import (
    StrokeRig,
    build_dataset,
    dataset_passes,
    dataset_stroke,
    held_out_starts,
    heldout_stroke_dataset,
    load_tactile_dataset,
    plan_surfaces,
    region_starts,
    robot_noise,
    robot_vibration,
    surface_plate,
)
from models.tactile import MaterialClassifier, fold_accuracy
from sdf.surfaces import SurfaceSpec, height_field, surface_grid
from systems.tactile import simulate_sensor

RESULTS = Path(__file__).resolve().parent / "results"
PIN_RADIUS = 2.5e-3  # the tip sphere of hand_sprung_pin.sdf
RATE = 5000.0
#: the in-diagram test's classifier (its CLASSIFIER)
MODEL = {"method": "wmca", "n_components": 4, "n_words": 24, "overlap": 0.045}
VARIANTS = ("no robot vibration", "motion-tied (in-loop MotionVibration's model)",
            "earlier approximation (one hum line + white noise)")


def relief_under_pin(config, surface: dict, ys: list[float]) -> list[float]:
    """Std (m) of the pin-envelope height along each line ``y`` (plate frame) of a surface."""
    x, y = surface_grid(config.plate_size, config.plate_resolution)
    h = height_field(SurfaceSpec(surface["kind"], dict(surface["params"]),
                                 seed=surface["relief_seed"]), x, y)
    res = config.plate_resolution
    k = int(np.ceil(PIN_RADIUS / res))
    d = np.arange(-k, k + 1) * res
    r2 = d[None, :] ** 2 + d[:, None] ** 2
    inside = r2 < PIN_RADIUS**2
    sag = PIN_RADIUS - np.sqrt(np.maximum(PIN_RADIUS**2 - r2, 0.0))
    xs, yv = x[0], y[:, 0]
    cols = np.flatnonzero(np.abs(xs) <= 0.5 * config.stroke_length)
    out = []
    for yl in ys:
        j = int(np.argmin(np.abs(yv - yl)))
        z = [np.max((h[j - k:j + k + 1, i - k:i + k + 1] - sag)[inside]) for i in cols]
        out.append(float(np.std(z)))
    return out


def clean_held_out_strokes(config) -> list:
    """Noise-free held-out strokes by the data set's rig: per stroke (signal, t, qdot, first)."""
    bench = load_scenario("tactile_bench")
    out = []
    for surface in tqdm(plan_surfaces(config), desc="held-out strokes (surfaces)"):
        sc = dc.replace(bench)
        sc.plates = [surface_plate(config, surface, xyz=bench.plates[0].xyz)]
        sc.contact_pairs = []
        sc.vibration = dc.replace(sc.vibration, robot_hum_amplitudes=[], robot_broadband_std=0.0)
        strokes = [dataset_stroke(config, s) for s in held_out_starts(config)]
        rig = StrokeRig("surface", sc, first=strokes[0])
        for stroke in strokes:
            r = rig.run(stroke)
            first = int(np.searchsorted(r.t_sensor, stroke.stroke_window[0] - 1e-9))
            out.append((r.vibration, r.t, r.joint_velocity, first))
    return out


def with_robot(config, meta: dict, stroke, variant: int, rng: np.random.Generator) -> np.ndarray:
    """One held-out stroke's kept signal with the robot's vibration of ``VARIANTS[variant]``."""
    x, t, qdot, first = stroke
    n, period = len(x), 1.0 / RATE
    if variant == 0:
        total = x
    elif variant == 1:
        rule = meta["robot_level_rule"]
        hum, noise, _ = robot_vibration(config, t, qdot, n, period, rng)
        u = rule["hum_scale"] * hum + rule["noise_scale"] * noise
        total = x + np.r_[0.0, simulate_sensor(u, period)[:-1]]
    else:
        nz = robot_noise(config, rng, meta)
        ts = np.arange(n) * period
        u = sum(a * np.sin(2 * np.pi * nz["robot_hum_hz"] * (k + 1) * ts
                           + rng.uniform(0, 2 * np.pi))
                for k, a in enumerate(nz["robot_hum_amplitudes"]))
        u = u + nz["robot_broadband_std"] * rng.standard_normal(n)
        total = x + np.r_[0.0, simulate_sensor(u, period)[:-1]]
    return total[first:first + config.n_stroke_samples]


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="3 noise draws, one codebook seed")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    draws, seeds = (3, (0,)) if args.quick else (10, (0, 1, 2))
    t0 = time.perf_counter()
    config = heldout_stroke_dataset(n_passes=3)
    surfaces = plan_surfaces(config)
    learned_ys = [y for _, y in region_starts(config)]
    held_ys = [y for _, y in held_out_starts(config)]
    relief = [{"surface": s["surface"], "material": s["material_name"],
               "learned_um": [1e6 * v for v in relief_under_pin(config, s, learned_ys)],
               "held_out_um": [1e6 * v for v in relief_under_pin(config, s, held_ys)]}
              for s in surfaces]
    arrays, meta = load_tactile_dataset(build_dataset(config, progress=True))
    X, labels, regions = dataset_passes(arrays)
    cv = fold_accuracy(RATE, MODEL, X, labels, regions, arrays["images"],
                       arrays["image_material"], seeds=seeds)
    clean = clean_held_out_strokes(config)
    truth = np.repeat([s["material"] for s in surfaces], len(held_ys))
    rng = np.random.default_rng(2024)
    noisy = [[np.array([with_robot(config, meta, st, v, rng) for st in clean])
              for _ in range(draws if v else 1)] for v in range(len(VARIANTS))]
    accuracy, p_right = {}, {}
    for seed in tqdm(seeds, desc="codebook seeds"):
        clf = MaterialClassifier(RATE, random_state=seed, **MODEL).fit(
            X, labels, arrays["images"], arrays["image_material"])
        for v, name in enumerate(VARIANTS):
            right = np.array([clf.predict(d) == truth for d in noisy[v]])
            accuracy.setdefault(name, []).append(float(right.mean()))
            p_right.setdefault(name, []).append(right.mean(0).tolist())
    result = {"command": "python benchmarks/tactile_heldout_diagnosis.py"
              + (" --quick" if args.quick else ""),
              "draws": draws, "seeds": list(seeds), "model": MODEL,
              "learned_lines_y_mm": [1e3 * y for y in learned_ys],
              "held_out_lines_y_mm": [1e3 * y for y in held_ys], "relief": relief,
              "cv_over_regions": cv.tolist(), "held_out_expected_accuracy": accuracy,
              "held_out_p_right": p_right, "wall_seconds": time.perf_counter() - t0,
              "load_average": os.getloadavg()[0]}
    write(result, surfaces, held_ys, "tactile_heldout_diagnosis" + ("_quick" if args.quick
                                                                     else ""), args.output_dir)
    return result


def write(result: dict, surfaces: list[dict], held_ys: list[float], name: str,
          out: Path = RESULTS) -> None:
    """Markdown, JSON and a figure of the per-stroke probability of being named right."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(result, indent=1))
    lines = ["# Held-out strokes of the in-diagram tactile classifier: diagnosis\n",
             f"Command: `{shlex.join(result['command'].split())}` "
             f"({result['wall_seconds']:.0f} s wall, load average {result['load_average']:.1f}); "
             f"{result['draws']} robot-vibration draws per held-out stroke, codebook seeds "
             f"{result['seeds']}; classifier {result['model']}.\n",
             f"Learned lines y = {', '.join(f'{y:g}' for y in result['learned_lines_y_mm'])} mm; "
             f"held-out lines y = {', '.join(f'{y:g}' for y in result['held_out_lines_y_mm'])} "
             "mm (halfway between).\n",
             "## Relief under the pin (std of the 2.5 mm-radius sphere envelope along the line, "
             "um)\n",
             "| surface | material | learned lines | held-out lines |", "|---|---|---|---|"]
    for r in result["relief"]:
        lines.append(f"| {r['surface']} | {r['material']} | "
                     f"{' / '.join(f'{v:.0f}' for v in r['learned_um'])} | "
                     f"{' / '.join(f'{v:.0f}' for v in r['held_out_um'])} |")
    lines += ["\n## Accuracy\n",
              "Cross-validation over the learned regions (per seed): "
              + ", ".join(f"{100 * a:.1f}%" for a in result["cv_over_regions"]) + ".\n",
              "| robot vibration on the held-out strokes | expected held-out accuracy (per seed) |",
              "|---|---|"]
    for vname, acc in result["held_out_expected_accuracy"].items():
        lines.append(f"| {vname} | {', '.join(f'{100 * a:.1f}%' for a in acc)} |")
    (out / f"{name}.md").write_text("\n".join(lines) + "\n")
    fig, ax = plt.subplots(figsize=(9, 3.2))
    names = list(result["held_out_p_right"])
    idx = np.arange(len(result["held_out_p_right"][names[0]][0]))
    n_lines = len(held_ys)
    for j, vname in enumerate(names):
        ax.bar(idx + 0.27 * (j - 1), result["held_out_p_right"][vname][0], 0.27, label=vname)
    ax.set_xticks(idx, [f"{surfaces[i // n_lines]['material_name']}\n{1e3 * held_ys[i % n_lines]:g}"
                        for i in idx], fontsize=6, rotation=90)
    ax.set_ylabel("P(named right)")
    ax.set_title("Held-out strokes: probability of the right material over robot-vibration draws",
                 fontsize=9)
    ax.legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    fig.savefig(out / f"{name}.png", dpi=120)
    plt.close(fig)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
