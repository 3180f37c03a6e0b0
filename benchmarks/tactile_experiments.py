"""The three tactile experiments of Kroemer's thesis, section 6.4.3, plus WMCA/uMCA learning speed.

The protocol (data, features, splits, scores) is ``models.tactile``'s ``load_materials_dataset``,
``compute_features``, ``make_split``, ``run_experiment`` and ``paired_drop``; this script adds
scikit-learn's CCA (on random strong pairings drawn inside each group) as an extra baseline, the
learning-speed measurement, the report and the figure.

1. Performance: a random half of each material's strokes and images is the learning set, weakly
   paired by material; the other half of the strokes is the testing set (leave-one-out 1-NN
   accuracy, k-means clustering entropy).
2. Generalisation: learn on all data of 10 random materials; test on the others' strokes.
3. Robustness: as 1 with every learning sample allocated to a random group (same halves as 1).

Data set (``--dataset PATH``): an npz with the arrays of ``models.tactile.DATASET_LAYOUT``.
Without ``--dataset`` the seeded synthetic generator ``models.tactile.make_materials_dataset`` is
used and every output says so; ``--simulated``: the full Drake data set, built and cached on
first use.

The repetitions are independent work units (each seeded by its index) run by
``diagrams.executors``: ``--workers N`` local processes (default 0: serial, in this process) or
``--scheduler ADDRESS`` (a Dask cluster); the numbers do not depend on it.

Robot vibration level (simulated data sets store the texture and the level-1 robot vibration
apart, ``models.tactile.with_robot_level``): ``--robot-level L`` runs at L times the data set's
level rule (``diagrams.tactile`` protocol rule 4); the file stem gets ``_robot{L}``.

Usage: ``python benchmarks/tactile_experiments.py [--quick] [--dataset PATH | --simulated]
[--robot-level L] [--repetitions N] [--workers N | --scheduler ADDRESS] [--output-dir DIR]
[--report-only --name STEM]``; writes
``tactile_experiments{_synthetic}{_robotL}{_quick}.{md,json,png}`` to ``benchmarks/results`` (or
``DIR``; ``_synthetic`` without ``--dataset``).
"""

from __future__ import annotations

import os

# One BLAS thread: the small SVDs gain nothing from threads and an oversubscribed shared machine
# makes multi-threaded timings meaningless. Set before numpy is imported; override from outside.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shlex  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _tactile_report import dataset_summary, plot, sweep_row, write_markdown  # noqa: E402

from diagrams.executors import add_executor_arguments, executor_from_args, map_units  # noqa: E402
from models.mca import MeanMCA, WeaklyPairedMCA  # noqa: E402
from models.tactile import (  # noqa: E402
    METHODS,
    compute_features,
    load_materials_dataset,
    make_split,
    paired_drop,
    run_experiment,
    segment_signal,
    with_robot_level,
)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
ALL_METHODS = (*METHODS, "cca")
THESIS_NUMBERS = {  # thesis section 6.4.4, experiment 1 (best over q)
    "accuracy": {"umca": 95.15, "wmca": None, "pca": 90.85, "naive": 72.14},
    "entropy": {"umca": 0.262, "wmca": 0.335, "pca": 0.520, "naive": 0.900},
    "exp2_accuracy": {"umca": 96.5, "wmca": 96.5, "pca": 96.5, "naive": 92.0},
    "learning_ms": {"wmca": 1617.0, "umca": 22.0, "pca": 19.0, "naive": 0.0},
}
#: How the simulated data set's feature settings were chosen (``--feature-sweep-note``).
FEATURE_SWEEP_NOTE = (
    "Feature settings: the thesis' 1000 words and 12.5 ms overlap leave this set's 0.5 s strokes"
    " (13 segments) with sparse histograms; 100 words and a 45 ms overlap (5 ms hop, 91"
    " segments) were chosen by a quick sweep on this data set (--quick: 5 repetitions, 12 q; 12"
    " settings of n-words 50-300, overlap 12.5-47.5 ms, with and without --log-compress /"
    " --n-coefficients 50; best uMCA exp-1 accuracy 20-48%, PCA 21-44%), so the absolute numbers"
    " carry a small selection bias; in that sweep uMCA was ahead of PCA in 8 of the 12 settings,"
    " not in all."
)


def repo_path(path: str | Path) -> str:
    """``path`` relative to the repository when inside it, else its file name (no machine paths)."""
    p = Path(path).resolve()
    return p.relative_to(ROOT).as_posix() if p.is_relative_to(ROOT) else p.name


def cca_weights(X: np.ndarray, Y: np.ndarray, gx: np.ndarray, gy: np.ndarray, q: int,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """scikit-learn CCA on strong pairings drawn at random inside each group (nested in q)."""
    from sklearn.cross_decomposition import CCA

    partner = np.array([rng.choice(np.flatnonzero(gy == g)) for g in gx])
    cca = CCA(n_components=q, scale=False, max_iter=200)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cca.fit(X, Y[partner])
    return cca._x_mean, cca.x_rotations_


# --------------------------------------------------------------------------- speed
def time_learning(F: dict, repeats: int, seed: int, anneal_to_zero: bool = False) -> dict:
    """Median learning time of WMCA (q = 16 and q = max) and uMCA on an experiment-1 split."""
    rng = np.random.default_rng([seed, 99])
    split = make_split(1, F, rng)
    x_idx, gx = split["x_idx"], split["gx"]
    target = len(F["X"]) // 2  # exactly half the strokes (the thesis: 65 of 130)
    while len(x_idx) > target:  # drop one stroke from the largest group
        big = np.flatnonzero(gx == np.bincount(gx).argmax())[0]
        x_idx, gx = np.delete(x_idx, big), np.delete(gx, big)
    Xl, Yl = F["X"][x_idx], F["Y"][split["y_idx"]]
    gy = split["gy"]
    g = len(np.unique(gx))
    out = {"x_shape": list(Xl.shape), "y_shape": list(Yl.shape), "groups": g}
    q_hi = min(55, len(Xl), Xl.shape[1], Yl.shape[1])
    q_lo = min(16, q_hi)
    fits = [(f"wmca_q{q_lo}", lambda: WeaklyPairedMCA(q_lo, anneal_to_zero=anneal_to_zero)),
            (f"wmca_q{q_hi}", lambda: WeaklyPairedMCA(q_hi, anneal_to_zero=anneal_to_zero)),
            (f"umca_q{min(16, g)}", lambda: MeanMCA(min(16, g)))]
    for name, make in dict(fits).items():
        ts = []
        for _ in range(repeats):
            est = make()
            t = time.perf_counter()
            est.fit(Xl, Yl, gx, gy)
            ts.append(time.perf_counter() - t)
        out[name + "_ms_median"] = float(np.median(ts) * 1e3)
        out[name + "_ms_all"] = [float(x * 1e3) for x in ts]
    return out


def spectrum_diagnostic(ds: dict, levels: tuple[float, ...] = (0.0, 0.3, 1.0, 3.0)) -> dict:
    """Is the material in the signal? Leave-one-out 1-NN over all regions on whole-region spectra.

    Per region the mean log power spectral density of its passes (Welch, 256-sample = 51 ms
    windows, 20 Hz - 2.4 kHz), each frequency standardised over all regions; leave-one-out 1-NN
    over all regions (not the experiments' splits: a diagnostic of the signal, not a method).
    """
    from scipy.signal import welch

    from models.tactile import loo_nn_accuracy

    n = int(ds["tactile_pass_samples"]) if "tactile_pass_samples" in ds else ds[
        "tactile_signals"].shape[1]
    out = {}
    for level in levels:
        x = with_robot_level(ds, level)["tactile_signals"].astype(float)
        f, p = welch(x.reshape(len(x), -1, n), fs=float(ds["tactile_fs"]), nperseg=256, axis=-1)
        logp = np.log(p.mean(1) + 1e-20)[:, (f > 20) & (f < 2400)]
        z = (logp - logp.mean(0)) / logp.std(0)
        out[f"{level:g}"] = loo_nn_accuracy(z, ds["stroke_material"])
    return out


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", default=None, help="data-set npz (default: synthetic generator)")
    p.add_argument("--simulated", action="store_true",
                   help="the full simulated data set (diagrams.tactile.DatasetConfig()), "
                        "generated on first use (on --workers / --scheduler), then read from "
                        "its cache")
    p.add_argument("--repetitions", type=int, default=None, help="default 500 (--quick: 5)")
    p.add_argument("--q-max", type=int, default=55)
    p.add_argument("--n-words", type=int, default=1000)
    p.add_argument("--log-compress", action="store_true", help="log(1 + cepstrum) features")
    p.add_argument("--overlap", type=float, default=0.0125,
                   help="segment overlap in s (thesis: 0.0125 with 50 ms segments)")
    p.add_argument("--n-coefficients", type=int, default=None,
                   help="cepstrum quefrencies kept (default: all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--robot-level", type=float, default=None,
                   help="simulated data only: robot vibration at this multiple of the data "
                        "set's level rule (default: as stored, level 1)")
    p.add_argument("--hum-level", type=float, default=None,
                   help="synthetic data only: motor hum relative to the texture (default 1)")
    p.add_argument("--quick", action="store_true", help="5 repetitions, 12 values of q")
    p.add_argument("--anneal-to-zero", action="store_true",
                   help="WMCA levels from 1 to 0 inclusive, projections of the hard pairing (not "
                        "the thesis' Algorithm 5, which stops at eta = 0.1); file stem "
                        "*_anneal_to_zero")
    p.add_argument("--small", action="store_true", help="small synthetic set (tests)")
    p.add_argument("--name", default=None, help="output file stem")
    p.add_argument("--speed-repeats", type=int, default=21)
    p.add_argument("--note", default="", help="a paragraph added to the markdown report")
    p.add_argument("--feature-sweep-note", action="store_true",
                   help="add the paragraph on how the simulated set's feature settings were chosen")
    p.add_argument("--output-dir", type=Path, default=RESULTS)
    p.add_argument("--report-only", action="store_true",
                   help="rewrite the markdown and figure of --name from its JSON")
    p.add_argument("--spectrum-diagnostic", action="store_true",
                   help="with --report-only and --dataset / --simulated: add the whole-region "
                        "spectrum 1-NN diagnostic at robot levels 0, 0.3, 1, 3")
    p.add_argument("--sweep", nargs="+", default=None, metavar="STEM",
                   help="with --report-only: add the table of these runs (their JSON in the "
                        "output dir) to --name's report")
    add_executor_arguments(p, default_workers=0)
    args = p.parse_args(argv)
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    if args.report_only:
        name = args.name or "tactile_experiments"
        results = json.loads((out / f"{name}.json").read_text())
        if args.sweep:
            results["sweep"] = [sweep_row(stem, json.loads((out / f"{stem}.json").read_text()))
                                for stem in args.sweep]
        if args.spectrum_diagnostic:
            if args.simulated:
                from diagrams.tactile import DatasetConfig, build_dataset

                args.dataset = str(build_dataset(DatasetConfig()))
            results["spectrum_diagnostic"] = spectrum_diagnostic(
                load_materials_dataset(args.dataset))
        if args.note:
            results["note"] = args.note
        (out / f"{name}.json").write_text(json.dumps(results, indent=1))
        plot(results, out / f"{name}.png")
        write_markdown(results, out / f"{name}.md", results["command"])
        return results
    reps = args.repetitions if args.repetitions is not None else (5 if args.quick else 500)
    qs = list(range(1, args.q_max + 1))
    if args.quick:
        qs = sorted({q for q in (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 45, 55) if q <= args.q_max})
    with executor_from_args(args) as executor:
        return _run(args, argv, reps, qs, executor)


def _segments_per_sample(ds: dict, overlap: float) -> int:
    """50 ms segments of one stroke (region: all its passes) at ``overlap``."""
    x = ds["tactile_signals"][0]
    if "tactile_pass_samples" in ds:
        n = int(ds["tactile_pass_samples"])
        return len(x) // n * len(segment_signal(x[:n], float(ds["tactile_fs"]), 0.05, overlap))
    return len(segment_signal(x, float(ds["tactile_fs"]), 0.05, overlap))


def _repetitions(fn, reps, executor, exp: int, seed: int) -> list:
    """``run_experiment``'s map: the repetitions as work units on ``executor``."""
    return map_units(fn, list(reps), executor=executor, desc=f"experiment {exp}",
                     describe=lambda r: f"experiment {exp} repetition {r} (seed {seed})")


def _run(args, argv, reps: int, qs: list[int], executor) -> dict:
    out = args.output_dir
    if args.simulated:
        if args.dataset is not None:
            raise ValueError("give --dataset or --simulated, not both")
        from diagrams.tactile import DatasetConfig, build_dataset

        args.dataset = str(build_dataset(DatasetConfig(), executor=executor))
    t = time.perf_counter()
    synthetic_kw = {} if args.hum_level is None else {"hum_level": args.hum_level}
    ds = load_materials_dataset(args.dataset, seed=args.seed, small=args.small, **synthetic_kw)
    if args.robot_level is not None:
        ds = with_robot_level(ds, args.robot_level)
    ds_seconds = time.perf_counter() - t
    synthetic = bool(ds.get("synthetic", False))
    dataset = None if args.dataset is None else repo_path(args.dataset)
    # simulated results are the main report; synthetic ones go to *_synthetic
    name = args.name or ("tactile_experiments" + ("_synthetic" if synthetic else "")
                         + (f"_robot{args.robot_level:g}" if args.robot_level is not None
                            else "")
                         + ("_anneal_to_zero" if args.anneal_to_zero else "")
                         + ("_quick" if args.quick else ""))
    label = ("SYNTHETIC data (models.tactile, not the Drake simulation"
             + (f", hum_level={args.hum_level})" if args.hum_level is not None else ")")
             if synthetic else
             f"SIMULATED data (Drake tactile_bench, diagrams.tactile): {dataset}"
             + (f", robot vibration {args.robot_level:g}x the level rule"
                if args.robot_level is not None else ""))
    print(label, flush=True)
    F = compute_features(ds, n_words=args.n_words, seed=args.seed, log_compress=args.log_compress,
                         overlap=args.overlap, n_coefficients=args.n_coefficients)
    q_cap = min(len(F["X"]) // 2, F["X"].shape[1], F["Y"].shape[1])
    qs = [q for q in qs if q <= q_cap]
    command = "python benchmarks/tactile_experiments.py " + shlex.join(
        sys.argv[1:] if argv is None else argv)
    results = {"command": command.strip(), "dataset_label": label, "synthetic": synthetic,
               "dataset": dataset,
               "n_strokes": int(len(F["X"])), "n_strips": int(len(F["Y"])),
               "n_words": int(F["X"].shape[1]), "dataset_seconds": ds_seconds,
               "segments_per_stroke": _segments_per_sample(ds, args.overlap),
               "robot_level": args.robot_level,
               "feature_seconds": {"tactile": F["tactile_seconds"], "visual": F["visual_seconds"]},
               "thesis_numbers": THESIS_NUMBERS,
               "machine": f"{platform.processor() or platform.machine()}, Python "
                          f"{platform.python_version()}, numpy {np.__version__}"}
    results["wmca_schedule"] = (
        "WMCA annealing: eta = 1, 0.889, ..., 0 (ten levels, 0 included), projections of the hard "
        "pairing (--anneal-to-zero; not the thesis' Algorithm 5)" if args.anneal_to_zero else
        "WMCA annealing as Algorithm 5 ('while eta > 0'): eta = 1, 0.9, ..., 0.1, projections of "
        "the last level (0.1 Pi_bar + 0.9 Pi_a)")
    note = FEATURE_SWEEP_NOTE if args.feature_sweep_note else ""
    results["dataset_summary"] = " ".join(x for x in (dataset_summary(ds), note, args.note) if x)
    for exp in (1, 2, 3):
        results[f"experiment_{exp}"] = run_experiment(
            exp, F, qs, reps, args.seed, methods=ALL_METHODS,
            anneal_to_zero=args.anneal_to_zero, projections={"cca": cca_weights},
            map_fn=functools.partial(_repetitions, executor=executor, exp=exp, seed=args.seed))
    results["paired_exp3_minus_exp1"] = paired_drop(results)
    for exp in (1, 2, 3):
        for entry in results[f"experiment_{exp}"]["methods"].values():
            entry.pop("_accuracy_runs", None)
    results["speed"] = time_learning(F, args.speed_repeats, args.seed, args.anneal_to_zero)
    fig = out / f"{name}.png"
    results["figure"] = f"benchmarks/results/{fig.name}"
    plot(results, fig)
    (out / f"{name}.json").write_text(json.dumps(results, indent=1))
    write_markdown(results, out / f"{name}.md", results["command"])
    print((out / f"{name}.md").read_text())
    return results


if __name__ == "__main__":
    main()
