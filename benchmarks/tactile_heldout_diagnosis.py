"""Held-out strokes of the in-diagram tactile classifier: why its accuracy sat below the offline
estimate, and what more learned data changed (``tests/diagrams/tactile/
test_tactile_classifier_station.py``).

Everything on the small data set the in-diagram test learns from (``diagrams.tactile.
heldout_stroke_dataset``: 4 materials, 6 surfaces, 5 learned lines per surface, 4 held-out lines
halfway between them), measured side by side in one run:

1. The relief under the pin along every learned and held-out line: the height field
   (``sdf.surfaces``, the plates' own seeds) seen by a rigid 2.5 mm-radius sphere (the pin's
   tip) dragged along the line (the envelope ``max(h - sag)`` over the sphere's footprint); its
   standard deviation.
2. The held-out strokes through the data set's own pipeline (``StrokeRig`` on the noise-free
   bench, then the robot's vibrations drawn as the data set draws them and filtered by the
   sensor offline), ``draws`` noise draws per stroke.
3. How much the words of a stroke change when its segments move by one sensor sample (the
   diagram's windows were one sample late before the fix): per held-out stroke, the number of
   its 91 segments whose word changes.
4. For the previous model (one stroke per learned line; uMCA, 4 components, 32 words) and the
   current one (3 strokes per learned line; uMCA, 2 components, 32 words), 3 codebook seeds:
   the 5-fold cross-validation over learned lines (``fold_accuracy``: learned data only, how the
   models were chosen) and the expected held-out accuracy over the noise draws, with each
   held-out stroke's probability of being named right (diagnosis only: never used to choose).

Usage: ``python benchmarks/tactile_heldout_diagnosis.py [--quick] [--output-dir DIR]`` (quick: 5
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
    dataset_stroke,
    held_out_starts,
    heldout_stroke_dataset,
    load_tactile_dataset,
    plan_surfaces,
    region_starts,
    robot_vibration,
    surface_plate,
)
from models.tactile import MaterialClassifier, fold_accuracy
from sdf.surfaces import SurfaceSpec, height_field, surface_grid
from systems.tactile import simulate_sensor

RESULTS = Path(__file__).resolve().parent / "results"
PIN_RADIUS = 2.5e-3  # the tip sphere of hand_sprung_pin.sdf
MODELS = {
    "previous (1 stroke per learned line)": (1, {"method": "umca", "n_components": 4,
                                                 "n_words": 32, "overlap": 0.045}),
    "current (3 strokes per learned line)": (3, {"method": "umca", "n_components": 2,
                                                "n_words": 32, "overlap": 0.045}),
}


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


def clean_held_out_strokes(config) -> np.ndarray:
    """Noise-free held-out strokes (n_surfaces * n_lines, n_samples) by the data set's rig."""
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
            out.append(r.vibration[first:first + config.n_stroke_samples])
    return np.array(out)


def noise_draws(config, clean: np.ndarray, draws: int, seed: int) -> np.ndarray:
    """``draws`` noisy copies of every clean stroke, shape (draws, n, n_samples)."""
    rate = 5000.0
    stroke = dataset_stroke(config, (0.0, 0.0))
    n_log = len(np.arange(0.0, stroke.duration + 0.5 / rate, 1.0 / rate))
    first = int(round(stroke.stroke_window[0] * rate))
    rng = np.random.default_rng(seed)
    out = np.empty((draws,) + clean.shape)
    for d in range(draws):
        for i, x in enumerate(clean):
            force, _ = robot_vibration(config, n_log, 1.0 / rate, rng)
            noise = np.r_[0.0, simulate_sensor(force, 1.0 / rate)[:-1]]
            out[d, i] = x + noise[first:first + len(x)]
    return out


def shifted_words(clf: MaterialClassifier, x: np.ndarray) -> int:
    """Segments of ``x`` whose word changes when the segments start one sample later."""
    a = clf.bag_.segment_features(x[:-1])
    b = clf.bag_.segment_features(x[1:])
    book = clf.bag_.codebook_
    wa = ((a[:, None, :] - book[None]) ** 2).sum(-1).argmin(1)
    wb = ((b[:, None, :] - book[None]) ** 2).sum(-1).argmin(1)
    return int(np.sum(wa != wb))


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="5 noise draws, one codebook seed")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    draws, seeds = (5, (0,)) if args.quick else (20, (0, 1, 2))
    t0 = time.perf_counter()
    config = heldout_stroke_dataset(n_repeats=1)
    surfaces = plan_surfaces(config)
    learned_ys = [y for _, y in region_starts(config)]
    held_ys = [y for _, y in held_out_starts(config)]
    relief = [{"surface": s["surface"], "material": s["material_name"],
               "learned_um": [1e6 * v for v in relief_under_pin(config, s, learned_ys)],
               "held_out_um": [1e6 * v for v in relief_under_pin(config, s, held_ys)]}
              for s in surfaces]
    clean = clean_held_out_strokes(config)
    truth = np.repeat([s["material"] for s in surfaces], len(held_ys))
    noisy = noise_draws(config, clean, draws, seed=2024)
    models = {}
    for name, (n_repeats, params) in MODELS.items():
        cfg = heldout_stroke_dataset(n_repeats=n_repeats)
        arrays, _ = load_tactile_dataset(build_dataset(cfg, progress=True))
        X = arrays["tactile_signals"].astype(float)
        cv = fold_accuracy(5000.0, params, X, arrays["stroke_material"], arrays["stroke_region"],
                           arrays["images"], arrays["image_material"], seeds=seeds)
        per_seed, per_stroke = [], []
        for seed in tqdm(seeds, desc=name):
            clf = MaterialClassifier(5000.0, random_state=seed, **params).fit(
                X, arrays["stroke_material"], arrays["images"], arrays["image_material"])
            right = np.array([clf.predict(d) == truth for d in noisy])
            per_seed.append(float(right.mean()))
            per_stroke.append(right.mean(0).tolist())
        shifts = [shifted_words(clf, x) for x in noisy[0]]
        models[name] = {"n_repeats": n_repeats, "params": params, "cv_over_lines": cv.tolist(),
                        "held_out_expected_accuracy": per_seed,
                        "held_out_p_right": per_stroke,
                        "segments_changing_word_on_one_sample_shift": shifts}
    result = {"command": "python benchmarks/tactile_heldout_diagnosis.py"
              + (" --quick" if args.quick else ""),
              "draws": draws, "seeds": list(seeds), "learned_lines_y_mm": [1e3 * y for y in
                                                                          learned_ys],
              "held_out_lines_y_mm": [1e3 * y for y in held_ys], "relief": relief,
              "models": models, "wall_seconds": time.perf_counter() - t0,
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
             f"{result['draws']} robot-noise draws per held-out stroke, codebook seeds "
             f"{result['seeds']}.\n",
             f"Learned lines y = {', '.join(f'{y:g}' for y in result['learned_lines_y_mm'])} mm; "
             f"held-out lines y = {', '.join(f'{y:g}' for y in result['held_out_lines_y_mm'])} "
             "mm (halfway between).\n",
             "## Relief under the pin (std of the 2.5 mm-sphere envelope along the line, um)\n",
             "| surface | material | learned lines | held-out lines |", "|---|---|---|---|"]
    for r in result["relief"]:
        lines.append(f"| {r['surface']} | {r['material']} | "
                     f"{' / '.join(f'{v:.0f}' for v in r['learned_um'])} | "
                     f"{' / '.join(f'{v:.0f}' for v in r['held_out_um'])} |")
    lines += ["\n## Models\n",
              "| model | CV over learned lines (per seed) | expected held-out accuracy over noise "
              "draws (per seed) | segments changing word on a 1-sample shift (of 90; last seed) |",
              "|---|---|---|---|"]
    for mname, m in result["models"].items():
        s = m["segments_changing_word_on_one_sample_shift"]
        lines.append(f"| {mname}: {m['params']} | "
                     f"{', '.join(f'{100 * a:.1f}%' for a in m['cv_over_lines'])} | "
                     f"{', '.join(f'{100 * a:.1f}%' for a in m['held_out_expected_accuracy'])} | "
                     f"median {np.median(s):.0f} (range {min(s)}-{max(s)}) |")
    lines += ["\n## Held-out strokes named right least often (probability over noise draws, "
              "first seed)\n", "| surface | material | line y (mm) | previous | current |",
              "|---|---|---|---|---|"]
    names = list(result["models"])
    p0 = np.array(result["models"][names[0]]["held_out_p_right"][0])
    p1 = np.array(result["models"][names[1]]["held_out_p_right"][0])
    n_lines = len(held_ys)
    for i in np.argsort(np.minimum(p0, p1))[:6]:
        s = surfaces[i // n_lines]
        lines.append(f"| {s['surface']} | {s['material_name']} | {1e3 * held_ys[i % n_lines]:g} "
                     f"| {p0[i]:.2f} | {p1[i]:.2f} |")
    (out / f"{name}.md").write_text("\n".join(lines) + "\n")
    fig, ax = plt.subplots(figsize=(9, 3.2))
    idx = np.arange(len(p0))
    ax.bar(idx - 0.2, p0, 0.4, label=names[0])
    ax.bar(idx + 0.2, p1, 0.4, label=names[1])
    ax.set_xticks(idx, [f"{surfaces[i // n_lines]['material_name']}\n{1e3 * held_ys[i % n_lines]:g}"
                        for i in idx], fontsize=5, rotation=90)
    ax.set_ylabel("P(named right)")
    ax.set_title("Held-out strokes: probability of the right material over robot-noise draws",
                 fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(out / f"{name}.png", dpi=120)
    plt.close(fig)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
