"""The in-diagram material classifier on all 17 simulated materials: held-out strokes named in
the station diagram (the all-material version of
``tests/diagrams/tactile/test_tactile_classifier_station.py``).

1. The data set: ``diagrams.tactile.heldout_stroke_dataset(3, materials=DATASET_MATERIALS)``
   (one surface per material, no second instances; 3 learned regions of 3 passes per surface,
   0.24 m/s, 11.2 cm strokes), built once by ``build_dataset`` (2 processes) and cached.
2. The classifier's hyper-parameters: ``diagrams.tactile.select_classifier`` (leave-one-region-out
   cross-validation over the learned regions only, grid ``CLASSIFIER_SELECTION_GRID``, ``--seeds``
   codebook seeds; best mean, ties to fewer words then fewer components), then a
   ``MaterialClassifier`` (``random_state=0``) fitted on all learned passes and images and saved.
3. Every surface stroked in a new station diagram on each of the 2 held-out lines halfway between
   the learned ones (``held_out_starts``), with the learned data set's motion-tied robot
   vibration in the loop (``motion_vibration``, one ``numpy.random.default_rng(61)`` drawn stroke
   after stroke, as the test does); the final accumulated label is the answer.
4. The simplest baseline on the same signals: two hand-made features (signal rms and spectral
   centroid, standardised on the learned passes) with 1-NN and with the nearest class mean,
   learned on the learned passes only and applied to the held-out strokes' logged signals
   (``stroke_signal``, the samples the in-loop classifier accumulated).
5. What the signal itself carries: 1-NN on each stroke's whole log power spectrum
   (``models.tactile.LogSpectrumNearestNeighbor``, no codebook, projection or vision), its Welch
   segment length chosen by the same leave-one-region-out cross-validation over the learned
   regions (``SPECTRUM_NPERSEG``, ties to the shorter), learned on the learned passes and applied
   to the same logged held-out signals.

Target: >= 90 % of the held-out strokes over all 17 materials named right in the diagram.

Usage: ``python benchmarks/tactile_in_loop.py [--quick] [--seeds N] [--output-dir DIR]``
(quick, for development only: 3 materials, 1 seed, a 4-setting grid); writes
``tactile_in_loop{_quick}.{md,json,png}`` to ``benchmarks/results`` (or ``DIR``) and the fitted
model to ``sdf.cache_dir() / "tactile_in_loop"``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np

import diagrams.station  # noqa: F401  (pydrake import order)
import sdf
from diagrams.tactile import (
    CLASSIFIER_SELECTION_GRID,
    DATASET_MATERIALS,
    build_dataset,
    classify_held_out_lines,
    dataset_passes,
    dataset_stroke,
    default_path,
    held_out_starts,
    heldout_stroke_dataset,
    load_tactile_dataset,
    select_classifier,
    stroke_signal,
)
from models.tactile import (
    FeatureStandardizer,
    LogSpectrumNearestNeighbor,
    MaterialClassifier,
    leave_one_fold_out_spectrum_accuracy,
    pairwise_sq_dists,
)

RESULTS = Path(__file__).resolve().parent / "results"
TARGET = 0.9
ROBOT_SEED = 61  # the in-diagram test's robot-vibration seed
QUICK_MATERIALS = ("ridges_2mm", "studs", "mosaic")
QUICK_GRID = tuple(p for p in CLASSIFIER_SELECTION_GRID
                   if p["n_words"] in (16, 24) and p["n_components"] == 4)
BASELINES = ("1-NN on rms + spectral centroid", "nearest class mean on rms + spectral centroid")
SPECTRUM_BASELINE = "1-NN on the whole-stroke log power spectrum"
SPECTRUM_NPERSEG = (128, 256, 512, 1024)  # Welch segment lengths tried (samples)


def rms_centroid_features(signals: np.ndarray, fs: float) -> np.ndarray:
    """Signal rms (N) and spectral centroid (Hz) of each row: shape (n_strokes, 2)."""
    x = np.asarray(signals, float)
    x = x - x.mean(axis=1, keepdims=True)
    power = np.abs(np.fft.rfft(x, axis=1)) ** 2
    freqs = np.fft.rfftfreq(x.shape[1], 1.0 / fs)
    centroid = power @ freqs / np.maximum(power.sum(axis=1), 1e-300)
    return np.column_stack([np.sqrt(np.mean(x**2, axis=1)), centroid])


def baseline_predictions(train: np.ndarray, labels: np.ndarray, test: np.ndarray) -> dict:
    """1-NN and nearest-class-mean labels of ``test`` features (standardised on ``train``)."""
    std = FeatureStandardizer().fit(train)
    a, b = std.transform(train), std.transform(test)
    classes = np.unique(labels)
    means = np.array([a[labels == c].mean(0) for c in classes])
    return {BASELINES[0]: labels[np.argmin(pairwise_sq_dists(b, a), axis=1)],
            BASELINES[1]: classes[np.argmin(pairwise_sq_dists(b, means), axis=1)]}


def spectrum_selection(fs: float, signals: np.ndarray, labels: np.ndarray,
                       regions: np.ndarray) -> tuple[int, list[float]]:
    """The Welch segment length of best leave-one-region-out 1-NN accuracy (ties: shorter).

    Returns the chosen ``nperseg`` and the accuracy of every ``SPECTRUM_NPERSEG`` entry.
    """
    cv = [leave_one_fold_out_spectrum_accuracy(fs, signals, labels, regions, nperseg=n)
          for n in SPECTRUM_NPERSEG]
    return SPECTRUM_NPERSEG[int(np.argmax(cv))], cv


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else ``platform``'s processor or machine."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="development only: 3 materials, 1 seed, a 4-setting grid")
    parser.add_argument("--seeds", type=int, default=None,
                        help="codebook seeds of the cross-validation (default 2; quick 1)")
    parser.add_argument("--processes", type=int, default=2,
                        help="worker processes building the data set (does not change it)")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    n_seeds = args.seeds if args.seeds is not None else (1 if args.quick else 2)
    if n_seeds < 1:
        parser.error(f"--seeds must be >= 1, got {n_seeds}")
    materials = QUICK_MATERIALS if args.quick else tuple(DATASET_MATERIALS)
    grid = QUICK_GRID if args.quick else CLASSIFIER_SELECTION_GRID
    name = ("tactile_in_loop" + ("_quick" if args.quick else "")
            + (f"_seeds{args.seeds}" if args.seeds is not None else ""))
    t0, cpu0 = time.perf_counter(), time.process_time()
    load_start = os.getloadavg()

    config = heldout_stroke_dataset(3, processes=args.processes, materials=materials,
                                    second_instances=())
    was_cached = default_path(config).exists()
    path = build_dataset(config, progress=True)
    arrays, meta = load_tactile_dataset(path)
    fs = float(arrays["tactile_fs"])
    names = list(meta["material_names"])
    X, labels, regions = dataset_passes(arrays)
    t_data = time.perf_counter() - t0

    t = time.perf_counter()
    best, means = select_classifier(fs, X, labels, regions, arrays["images"],
                                    arrays["image_material"], grid=grid, seeds=range(n_seeds))
    t_select = time.perf_counter() - t
    t = time.perf_counter()
    clf = MaterialClassifier(fs, random_state=0, **best).fit(
        X, labels, arrays["images"], arrays["image_material"])
    model_path = sdf.cache_dir() / "tactile_in_loop" / f"{name}_model.npz"
    model_path.parent.mkdir(parents=True, exist_ok=True)
    clf.save(model_path)
    t_fit = time.perf_counter() - t

    lines = held_out_starts(config)
    t = time.perf_counter()
    strokes = []
    for surface, start, r in classify_held_out_lines(config, meta, model_path, ROBOT_SEED,
                                                     progress=True):
        x = stroke_signal(r, dataset_stroke(config, start), config.n_stroke_samples)
        strokes.append({"surface": int(surface["surface"]),
                        "material": int(surface["material"]), "line_y_mm": 1e3 * start[1],
                        "named": int(r.material),
                        "offline": int(clf.predict([x])[0]), "signal": x,
                        "wall_s": r.wall_time, "build_s": r.build_time})
    t_strokes = time.perf_counter() - t

    truth = np.array([s["material"] for s in strokes])
    named = {"in-diagram MaterialClassifier": np.array([s["named"] for s in strokes])}
    held_out_signals = np.array([s["signal"] for s in strokes])
    named.update(baseline_predictions(rms_centroid_features(X, fs), labels,
                                      rms_centroid_features(held_out_signals, fs)))
    spectrum_nperseg, spectrum_cv = spectrum_selection(fs, X, labels, regions)
    named[SPECTRUM_BASELINE] = LogSpectrumNearestNeighbor(fs, spectrum_nperseg).fit(
        X, labels).predict(held_out_signals)
    accuracy = {k: float(np.mean(v == truth)) for k, v in named.items()}
    per_material = {k: [int(np.sum((v == truth)[truth == m])) for m in range(len(names))]
                    for k, v in named.items()}
    n_per_material = [int(np.sum(truth == m)) for m in range(len(names))]
    confusion = {k: np.array([[int(np.sum((truth == i) & (v == j))) for j in range(len(names))]
                              for i in range(len(names))]).tolist() for k, v in named.items()}
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    in_diagram = accuracy["in-diagram MaterialClassifier"]
    result = {
        "command": "python benchmarks/tactile_in_loop.py" + (" --quick" if args.quick else "")
                   + (f" --seeds {args.seeds}" if args.seeds is not None else ""),
        "argv": sys.argv[1:], "quick": args.quick, "materials": names,
        "lines_per_surface": len(lines), "dataset_was_cached": was_cached,
        "dataset": {"path": path.name, "n_surfaces": len(meta["surfaces"]),
                    "n_learned_passes": int(X.shape[0]), "n_samples": int(X.shape[1]),
                    "fs_hz": fs, "cost": meta.get("cost")},
        "selection": {"grid": [dict(p) for p in grid], "seeds": list(range(n_seeds)),
                      "cv_mean_accuracy": means.tolist(), "best": best,
                      "best_cv_mean_accuracy": float(means[list(grid).index(best)])},
        "spectrum_selection": {"nperseg": list(SPECTRUM_NPERSEG), "cv_accuracy": spectrum_cv,
                               "best": spectrum_nperseg},
        "robot_seed": ROBOT_SEED,
        "held_out": [{k: v for k, v in s.items() if k != "signal"} for s in strokes],
        "n_held_out": len(strokes), "accuracy": accuracy,
        "per_material_right": per_material, "per_material_strokes": n_per_material,
        "confusion": confusion,
        "offline_agrees_with_diagram": int(sum(s["offline"] == s["named"] for s in strokes)),
        "target": (f">= {100 * TARGET:.0f} % of held-out strokes over all "
                   f"{len(DATASET_MATERIALS)} materials"),
        "target_met": bool(in_diagram >= TARGET and len(names) == len(DATASET_MATERIALS)),
        "seconds": {"dataset": t_data, "selection": t_select, "fit_and_save": t_fit,
                    "held_out_strokes": t_strokes},
        "wall_seconds": time.perf_counter() - t0,
        "cpu_seconds": time.process_time() - cpu0,
        "cpu_seconds_children": children.ru_utime + children.ru_stime,
        "machine": {"node": platform.node(), "cpu": cpu_model(),
                    "cpu_count": os.cpu_count(), "python": platform.python_version()},
        "load_average_start": load_start[0], "load_average": os.getloadavg()[0],
    }
    write(result, name, args.output_dir)
    return result


def write(result: dict, name: str, out: Path = RESULTS) -> None:
    """Markdown, JSON and a figure of the confusion matrices."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(result, indent=1))
    names, n_m = result["materials"], result["per_material_strokes"]
    methods = list(result["accuracy"])
    sel = result["selection"]
    sec = result["seconds"]
    acc = result["accuracy"][methods[0]]
    right = round(acc * result["n_held_out"])
    quick = " (quick run, development only: not the 17-material result)" if result["quick"] else ""
    lines = [
        "# The in-diagram tactile classifier on all simulated materials\n",
        f"Command: `{result['command']}` ({result['wall_seconds']:.0f} s wall, "
        f"{result['cpu_seconds']:.0f} CPU s in the main process + "
        f"{result['cpu_seconds_children']:.0f} in worker processes, on {result['machine']['node']} "
        f"({result['machine']['cpu']}, {result['machine']['cpu_count']} cores), load average "
        f"{result['load_average_start']:.1f} at start, {result['load_average']:.1f} at end). "
        f"{len(names)} materials, one surface each; {result['dataset']['n_learned_passes']} "
        f"learned passes; {result['n_held_out']} held-out strokes ({result['lines_per_surface']} "
        f"lines per surface, halfway "
        f"between the learned ones) named in a new station diagram each, with the motion-tied "
        f"robot vibration in the loop (seed {result['robot_seed']}){quick}.\n",
        f"**Target {result['target']}: {'met' if result['target_met'] else 'not met'}** "
        f"({right} of {result['n_held_out']}, {100 * acc:.1f} %).\n",
        f"Classifier: {sel['best']} (cross-validation over the learned regions, "
        f"{len(sel['seeds'])} codebook seed(s): {100 * sel['best_cv_mean_accuracy']:.1f} %), "
        f"fitted on all learned passes (`random_state=0`). Offline prediction of the logged "
        f"signals agrees with the diagram's label on {result['offline_agrees_with_diagram']} of "
        f"{result['n_held_out']} strokes.\n",
        "## Accuracy on the held-out strokes\n",
        "| material | strokes | " + " | ".join(methods) + " |",
        "|---|---|" + "---|" * len(methods)]
    for i, m in enumerate(names):
        lines.append(f"| {m} | {n_m[i]} | "
                     + " | ".join(str(result["per_material_right"][k][i]) for k in methods) + " |")
    lines.append(f"| **all** | {result['n_held_out']} | "
                 + " | ".join(f"{round(result['accuracy'][k] * result['n_held_out'])} "
                              f"({100 * result['accuracy'][k]:.1f} %)" for k in methods) + " |")
    lines += ["\nThe rule baselines use two hand-made features of the same signals (rms and "
              "spectral centroid, standardised on the learned passes), learned on the learned "
              "passes only.\n"]
    spec = result.get("spectrum_selection")
    if spec:
        lines += [f"{SPECTRUM_BASELINE}: what the stroke's power spectrum alone separates (no "
                  f"codebook, projection or vision); Welch segments of {spec['best']} samples "
                  f"({result['dataset']['fs_hz'] / spec['best']:.1f} Hz lines), chosen by "
                  "leave-one-region-out cross-validation over the learned regions ("
                  + ", ".join(f"{n}: {100 * a:.1f} %" for n, a in
                              zip(spec["nperseg"], spec["cv_accuracy"], strict=True))
                  + "), learned on the learned passes only.\n"]
    lines += [
              f"![confusion matrices]({name}.png)\n",
              "## Cross-validation over the learned regions\n",
              "| method | words | components | mean accuracy |", "|---|---|---|---|"]
    for p, a in zip(sel["grid"], sel["cv_mean_accuracy"], strict=True):
        mark = " **(chosen)**" if p == sel["best"] else ""
        lines.append(f"| {p['method']} | {p['n_words']} | {p['n_components']} | "
                     f"{100 * a:.1f} %{mark} |")
    top = round(sel["best_cv_mean_accuracy"], 6)
    tied = [p for p, a in zip(sel["grid"], sel["cv_mean_accuracy"], strict=True)
            if round(a, 6) == top]
    lines += ["\nRule: the best mean over the seeds, ties to fewer words, then fewer components"
              + (f" ({len(tied)} settings tied at the best mean: "
                 + "; ".join(f"{p['method']} {p['n_words']} words {p['n_components']} components"
                             for p in tied) + ")" if len(tied) > 1 else "") + ".\n",
              "## Details\n",
              f"Seconds: data set {sec['dataset']:.0f} "
              f"({'read from the cache' if result['dataset_was_cached'] else 'built'}), selection "
              f"{sec['selection']:.0f}, fit and save {sec['fit_and_save']:.0f}, held-out strokes "
              f"{sec['held_out_strokes']:.0f}. Data set `{result['dataset']['path']}`; its "
              f"generation cost: {result['dataset']['cost']}.\n",
              "| surface | material | line y (mm) | named | wall s |", "|---|---|---|---|---|"]
    for s in result["held_out"]:
        lines.append(f"| {s['surface']} | {names[s['material']]} | {s['line_y_mm']:.1f} | "
                     f"{names[s['named']] if s['named'] >= 0 else '-'} | {s['wall_s']:.1f} |")
    (out / f"{name}.md").write_text("\n".join(lines) + "\n")

    shown = [methods[0]] + [k for k in (SPECTRUM_BASELINE, BASELINES[0]) if k in methods][:1]
    fig, axes = plt.subplots(1, len(shown), figsize=(5.2 * len(shown), 4.8))
    for ax, k in zip(np.atleast_1d(axes), shown, strict=True):
        c = np.array(result["confusion"][k])
        ax.imshow(c, cmap="Blues", vmin=0, vmax=max(1, c.max()))
        for i, j in zip(*np.nonzero(c), strict=True):
            ax.text(j, i, str(c[i, j]), ha="center", va="center", fontsize=6,
                    color="white" if c[i, j] > 0.5 * c.max() else "black")
        ax.set_xticks(range(len(names)), names, rotation=90, fontsize=6)
        ax.set_yticks(range(len(names)), names, fontsize=6)
        ax.set_xlabel("named")
        ax.set_ylabel("true material")
        ax.set_title(f"{k}: {100 * result['accuracy'][k]:.1f} %", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / f"{name}.png", dpi=120)
    plt.close(fig)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
