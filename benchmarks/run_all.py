"""Run every benchmark, then the slow experiment tests, and assemble ``BENCHMARKS.md``.

Each benchmark script writes ``benchmarks/results/<name>.md`` (self-contained: a ``# title``, the
command that produced it and the headline measurements, then an optional ``## Details`` section
with diagnostics and history) and ``.json``. ``BENCHMARKS.md`` is assembled from them: a summary
table (headline figure per benchmark, read from its JSON, beside its target or the thesis'
number, the command and a link to the full report), then one section per benchmark holding the
part of its report above ``## Details``; details and variants are linked, not copied.

The jobs that run as work units (the demonstrations, ``npdp_table51``, ``tactile_experiments``)
get ``--workers N`` (default 2) or ``--scheduler ADDRESS`` (a Dask cluster, see the README);
``scale_out`` measures each job at 1 and 2 workers.

Usage: ``python benchmarks/run_all.py [--quick] [--only NAME ...] [--workers N | --scheduler
ADDRESS] [--assemble-only]``.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
DETAILS = "## Details"

# (script, extra arguments for a full run)
BENCHMARKS = [
    ("station_speed.py", []),
    ("contact_extraction.py", []),
    ("dmp_benchmark.py", []),
    ("phase_estimation.py", []),  # synthetic stand-in
    ("phase_estimation.py", ["--station"]),  # the 30 cached station demonstrations
    ("phase_initialisation.py", []),  # STARHMM init="auto" against single kinds
    ("phase_sensing.py", ["--splits", "2"]),  # the sensed state, no ground-truth columns
    ("phase_sensing_errors.py", []),  # where those estimators err (reads phase_sensing.json)
    ("npdp_table51.py", []),
    ("npdp_scaling.py", []),
    ("vibration_spectra.py", []),
    ("tactile_dataset_cost.py", []),
    # synthetic stand-in -> tactile_experiments_synthetic.*
    ("tactile_experiments.py", ["--repetitions", "100"]),
    # simulated materials (built on first use, ~16 min on 2 workers): the thesis' features at
    # robot level 1x, 0.3x and 3x of the level rule, the earlier settings (100 words, 45 ms
    # overlap) as second rows, level 0 and the two factors apart as diagnostics
    # -> tactile_experiments*.*
    *[("tactile_experiments.py",
       ["--simulated", "--quick", "--repetitions", "100", "--robot-level", level, *extra,
        "--name", f"tactile_experiments{stem}"])
      for level, extra, stem in (
          ("1", [], ""), ("0.3", [], "_robot0.3"), ("3", [], "_robot3"),
          ("1", ["--n-words", "100", "--overlap", "0.045"], "_earlier_robot1"),
          ("0.3", ["--n-words", "100", "--overlap", "0.045"], "_earlier_robot0.3"),
          ("3", ["--n-words", "100", "--overlap", "0.045"], "_earlier_robot3"),
          ("0", ["--speed-repeats", "3"], "_robot0"),
          # diagnostic: the two factors of the feature settings apart (words, segment overlap)
          ("1", ["--n-words", "1000", "--overlap", "0.045"], "_1000w_45ms_robot1"),
          ("1", ["--n-words", "100", "--overlap", "0.0125"], "_100w_12ms_robot1"))],
    # the sweep table and the whole-region spectrum diagnostic in tactile_experiments.md
    ("tactile_experiments.py",
     ["--simulated", "--report-only", "--spectrum-diagnostic", "--name", "tactile_experiments",
      "--sweep", "tactile_experiments", "tactile_experiments_robot0.3",
      "tactile_experiments_robot3", "tactile_experiments_earlier_robot1",
      "tactile_experiments_earlier_robot0.3", "tactile_experiments_earlier_robot3",
      "tactile_experiments_robot0", "tactile_experiments_1000w_45ms_robot1",
      "tactile_experiments_100w_12ms_robot1"]),
    ("tactile_heldout_diagnosis.py", []),  # the in-diagram classifier's held-out strokes
    # the in-diagram classifier on all 17 materials (data set built on first use, ~7 min)
    ("tactile_in_loop.py", []),
    # 30 cached demonstrations (simulated on first use), learning, 20 + 20 closed-loop trials
    ("task_sequencing.py", ["--compare-simulation"]),  # the simulation sampler: ~15 min more
    # the same system on the sensed state, with its simulation-sampler comparison (~6 min more)
    ("task_sequencing.py", ["--state", "sensed", "--compare-simulation"]),
    ("scale_out.py", []),  # every job serially, on 1 and on 2 Dask workers
]
#: scripts that read the 30 cached station demonstrations: they are simulated once, on the
#: executor, before the first of them runs (each script alone would simulate them serially)
DEMONSTRATION_SCRIPTS = {"phase_estimation.py", "phase_initialisation.py", "phase_sensing.py",
                         "phase_sensing_errors.py", "task_sequencing.py"}
#: scripts whose work units take the executor options (diagrams.executors)
EXECUTOR_SCRIPTS = {"npdp_table51.py", "tactile_experiments.py"}


# --------------------------------------------------------------------------- headline figures
def _station(r: dict) -> str:
    return (f"grasp-and-lift {r['median_demonstration_rtf']:.2f}x real time (wall, median of "
            f"{r['runs']}); holding {r['median_hold_rtf']:.2f}x")


def _contact(r: dict) -> str:
    key = next(k for k in r["extraction_cpu_us"] if k.startswith("bulk") and "palm.box" in k)
    per_step = r["in_simulation_compute"]["median_us"] / 10
    return (f"{r['extraction_cpu_us'][key]:.1f} us CPU per evaluation "
            f"({r['faces']['palm.box']} faces); {per_step:.1f} us per 1 ms step at the station's "
            "10 ms control period")


def _dmp(r: dict) -> str:
    sp = r["speed"]
    return (f"1000 rollouts x 7 dims x 1000 steps in {sp['batch_s_median']:.3f} s, "
            f"{sp['ratio']:.0f}x faster than movement_primitives; imitation error "
            f"{r['imitation']['ours_rms_rel']:.1e} of the amplitude")


def _phase(r: dict) -> str:
    m = r["models"]
    star, gauss, ar = (100 * m[n]["accuracy_viterbi"] for n in ("STARHMM", "GaussianHMM", "ARHMM"))
    met = star - gauss >= 10 and star - ar >= 10
    return (f"STARHMM {star:.1f} % per step on held-out station demonstrations, every transition "
            f"within {m['STARHMM']['delay_max_ms']:.0f} ms; GaussianHMM {gauss:.1f} %, ARHMM "
            f"{ar:.1f} % (target {'met' if met else 'not met'})")


def _initialisation(r: dict) -> str:
    return str(r["headline"])


def _sensing(r: dict) -> str:
    parts = []
    for split, models in r["results"].items():
        star, rule = models["STARHMM"], models["threshold rule"]
        arhmm = models.get("ARHMM", {})
        parts.append(f"{split}: STARHMM {100 * star['accuracy_viterbi']:.1f} %, rule "
                     f"{100 * rule['accuracy_viterbi']:.1f} %, ARHMM "
                     f"{100 * arhmm.get('accuracy_viterbi', float('nan')):.1f} %; rollouts in"
                     f" order STARHMM {100 * star.get('rollout_order', float('nan')):.1f} %,"
                     f" ARHMM {100 * arhmm.get('rollout_order', float('nan')):.1f} %")
    return "; ".join(parts)


def _npdp(r: dict) -> str:
    s = r["summary_mc"]
    main = [n for n in s if n in r["thesis_table"]]
    best_all = all(min(main, key=lambda n, k=k: s[n][k][0]) == "NPDP"
                   for k in ("E_unif", "E_samp", "E_max"))
    return (f"NPDP E_unif {s['NPDP']['E_unif'][0]:.3f} ± {s['NPDP']['E_unif'][1]:.3f}"
            + ("; lowest mean of the four methods on all three errors" if best_all else ""))


def _scaling(r: dict) -> str:
    rows = r["rows"]
    small = next(x for x in rows if x["n"] == 500 and x["solver"] == "sparse"
                 and x["p_method"] == "grid")
    big = next(x for x in rows if x["n"] == 20_000 and x["p_method"] == "grid")
    mem = max(big["tracemalloc_peak_mb"], big["rss_increase_mb"])
    return (f"n = 500: {1e3 * small['median_s']:.1f} ms median; n = 20 000: "
            f"{big['median_s']:.1f} s, {mem:.0f} MB")


def _spectra(r: dict) -> str:
    err = max(abs(x["error_pct"]) for x in r["rows"] if x["error_pct"] is not None)
    return (f"ridge peaks within {err:.2f} % of speed / period; largest spectral correlation "
            f"between textures {r['max_correlation_between_clean_textures']:.2f}")


def _dataset_cost(r: dict) -> str:
    rig, g = r["stroke_rig"], r.get("generation")
    text = f"{rig['cpu_s_per_simulated_s']:.1f} CPU s per simulated second of stroke"
    if g:
        text += (f"; the full set ({g['n_strokes']} regions of pooled passes) in "
                 f"{g['wall_seconds'] / 60:.0f} min wall on {g['processes']} processes")
    return text


def _scale_out(r: dict) -> str:
    jobs = r["jobs"]
    parts = [f"{name} {e['speedup_2_over_1']:.2f}x" for name, e in jobs.items()]
    same = all(e["identical_1"] and e["identical_2"] for e in jobs.values())
    return (f"speed-up at 2 workers over 1: {', '.join(parts)}; results "
            f"{'bit-identical' if same else 'NOT identical'}; engine round trip "
            f"{1e3 * r['overhead']['single_unit_round_trip_s']:.0f} ms per unit")


def _sequencing(r: dict) -> str:
    tasks, learning = r["summary"]["tasks"], r["summary"]["learning"]
    parts = []
    for name, s in tasks.items():
        text = f"{name} {s['successes']}/{s['trials']}"
        if name == "lift":
            side = s["first_hand_by_side"]
            text += (f" (first hand on the box's side {side['left']['matched']}/"
                     f"{side['left']['trials']} + {side['right']['matched']}/"
                     f"{side['right']['trials']})")
        parts.append(text)
    parts.append(f"learning {learning['cpu_s']:.0f} CPU s from {learning['n_demonstrations']} "
                 "demonstrations")
    speed = r["summary"].get("speed")
    if speed:  # the serial measurement; the evaluation's own trials share the machine
        slow = min(speed, key=lambda k: speed[k]["wall_median"])
        parts.append(f"closed loop {speed[slow]['wall_median']:.2f}x real time (serial median, "
                     f"slower task: {slow})")
    return "; ".join(parts)


def _tactile(r: dict) -> str:
    e1 = r["experiment_1"]["methods"]
    acc = {m: 100 * max(e1[m]["accuracy"]["mean"]) for m in ("umca", "wmca", "pca", "naive")}
    wmca = next(v for k, v in r["speed"].items() if k.startswith("wmca") and k.endswith("median"))
    return (f"exp. 1 accuracy uMCA {acc['umca']:.1f} / WMCA {acc['wmca']:.1f} / PCA "
            f"{acc['pca']:.1f} / naive {acc['naive']:.1f} %; WMCA fit {wmca:.0f} ms")


def _in_loop(r: dict) -> str:
    acc = r["accuracy"]
    ours = acc["in-diagram MaterialClassifier"]
    base = max(v for k, v in acc.items() if "rms + spectral centroid" in k)
    spectrum = next((v for k, v in acc.items() if "log power spectrum" in k), None)
    sel = r["selection"]
    b = sel["best"]
    met = "met" if r["target_met"] else "not met"
    return (f"{100 * ours:.1f} % of {r['n_held_out']} held-out strokes of {len(r['materials'])} "
            f"materials named right in the diagram (target {met}); best rms + centroid baseline "
            f"{100 * base:.1f} %"
            + (f"; 1-NN on the whole-stroke log power spectrum {100 * spectrum:.1f} %"
               if spectrum is not None else "")
            + f"; cross-validation {100 * sel['best_cv_mean_accuracy']:.1f} % ({b['method']}, "
            f"{b['n_words']} words, {b['n_components']} components)")


# --------------------------------------------------------------------------- the document
@dataclass
class Section:
    """One benchmark: its section title, results stem, summary-table cells and variants."""

    title: str
    stem: str
    command: str
    target: str
    headline: Callable[[dict], str] | None = None
    #: further reports linked from the section: (stem, what it is)
    related: list[tuple[str, str]] = field(default_factory=list)
    placeholder: str = ""


SECTIONS = [
    Section("Bimanual task sequencing (end to end)", "task_sequencing",
            "python benchmarks/task_sequencing.py",
            "thesis: lift 20/20, first hand on the box's side 10/10 + 9/10; push-left 20/20; "
            "learning <= 60 CPU s (30 demonstrations); >= 1.2x real time", _sequencing),
    Section("Bimanual task sequencing on the sensed state", "task_sequencing_sensed",
            "python benchmarks/task_sequencing.py --state sensed --compare-simulation",
            "as above, with no ground-truth-derived column in the state", _sequencing),
    Section("Station speed", "station_speed", "python benchmarks/station_speed.py",
            "bimanual_box >= 1.3x real time", _station),
    Section("Contact distribution extraction", "contact_extraction",
            "python benchmarks/contact_extraction.py", "<= 50 us per step (55-face contact)",
            _contact),
    Section("DMPs: imitation, rollout speed, DMP source, policy search, retiming",
            "dmp_benchmark", "python benchmarks/dmp_benchmark.py",
            "1000 rollouts <= 0.5 s; >= 10x faster than movement_primitives", _dmp),
    Section("Phase estimation: STARHMM vs ARHMM vs GaussianHMM", "phase_estimation_station",
            "python benchmarks/phase_estimation.py --station",
            "STARHMM 10 points above GaussianHMM and the plain ARHMM", _phase,
            related=[("phase_estimation", "the same comparison on the synthetic kinematic "
                                          "stand-in (`python benchmarks/phase_estimation.py`)")]),
    Section("Phase-model initialisation", "phase_initialisation",
            "python benchmarks/phase_initialisation.py",
            "the default fit >= 95 % held-out on systems with known phases", _initialisation),
    Section("Phase estimation from the sensed state", "phase_sensing",
            "python benchmarks/phase_sensing.py --splits 2",
            "STARHMM >= 95 % held-out, >= 3 points above the best threshold rule at 3x noise, "
            "above every HMM baseline; rollouts in the demonstrated order >= 95 %", _sensing,
            related=[("phase_sensing_errors", "where the estimators err and why the STARHMM "
                      "and the ARHMM tie (`python benchmarks/phase_sensing_errors.py`)")]),
    Section("NPDP policy evaluation (thesis Table 5.1)", "npdp_table51",
            "python benchmarks/npdp_table51.py",
            "thesis: NPDP 0.581 ± 0.033, the lowest of the four on all three errors", _npdp),
    Section("NPDP fit cost", "npdp_scaling", "python benchmarks/npdp_scaling.py",
            "n = 500 <= 10 ms; n = 20 000 <= 20 s and <= 2 GB", _scaling),
    Section("Vibration sensor spectra", "vibration_spectra",
            "python benchmarks/vibration_spectra.py",
            "peak at speed / period; correlation between textures < 0.8", _spectra),
    Section("Tactile data-set cost", "tactile_dataset_cost",
            "python benchmarks/tactile_dataset_cost.py", "- (cost report)", _dataset_cost),
    Section("Scale-out on Dask", "scale_out", "python benchmarks/scale_out.py",
            ">= 1.7x at 2 workers for the demonstrations and the data set (2 cores); "
            "identical results", _scale_out),
    Section("Tactile material experiments (thesis 6.4.3)", "tactile_experiments",
            "python benchmarks/tactile_experiments.py --simulated",
            "thesis: 95.2 / - / 90.9 / 72.1 %; WMCA fit <= 100 ms (thesis 1617 ms)", _tactile,
            related=[
                ("tactile_experiments_anneal_to_zero", "the same with WMCA annealed to a hard "
                                                       "pairing (`--anneal-to-zero`)"),
                ("tactile_experiments_synthetic", "the synthetic stand-in data set "
                                                  "(`models.tactile.make_materials_dataset`)"),
                ("tactile_experiments_hum0.0", "the synthetic set without motor hum"),
                ("tactile_heldout_diagnosis", "why the in-diagram classifier's held-out strokes "
                                              "score as they do"),
            ]),
    Section("Tactile classification in the diagram, all 17 materials", "tactile_in_loop",
            "python benchmarks/tactile_in_loop.py",
            ">= 90 % of held-out strokes over all 17 materials", _in_loop,
            related=[("tactile_in_loop_seeds4", "the same with 4 codebook seeds in the selection "
                                                "(`--seeds 4`)")]),
]

INTRO = """# Benchmarks

What each part of the toolkit reaches, measured on the project's reference machine (2 cores, no
GPU, shared with other jobs: each report states the load it ran under; speed figures are ratios or
medians measured side by side in one run). The summary table gives each headline figure beside
its target or the thesis' number; every section below repeats the headline part of one report in
`benchmarks/results/`, whose details (diagnostics, per-run numbers, history) stay in that file.

Regenerate everything with `make bench` (`python benchmarks/run_all.py`, several hours), one
benchmark with the command in its row, and this file alone, from the reports, with
`python benchmarks/run_all.py --assemble-only`.
"""


def _link(stem: str) -> str:
    return f"[`benchmarks/results/{stem}.md`](benchmarks/results/{stem}.md)"


def _anchor(title: str) -> str:
    """GitHub's anchor of a heading."""
    text = re.sub(r"[^\w\- ]", "", title.strip().lower())
    return "#" + text.replace(" ", "-")


def _read_json(stem: str) -> dict | None:
    path = RESULTS / f"{stem}.json"
    return json.loads(path.read_text()) if path.exists() else None


def _headline(section: Section) -> str:
    data = _read_json(section.stem)
    if not (RESULTS / f"{section.stem}.md").exists():
        return "*placeholder, to be filled*" if section.placeholder else "not measured yet"
    if section.headline is not None and data is not None:
        return section.headline(data)
    return (data or {}).get("headline", f"see [{section.title}]({_anchor(section.title)})")


def _body(text: str) -> str:
    """The headline part of a report: no title, headings one level down, links from the root."""
    lines = text.strip("\n").splitlines()
    if lines and lines[0].startswith("# "):
        lines = lines[1:]
    if DETAILS in lines:
        lines = lines[:lines.index(DETAILS)]
    out = []
    for line in lines:
        if line.startswith("#"):
            line = "#" + line
        out.append(re.sub(r"\]\((?!https?:|/|#|benchmarks/)([^)]+)\)",
                          r"](benchmarks/results/\1)", line))
    return "\n".join(out).strip("\n")


def assemble() -> Path:
    """Write ``BENCHMARKS.md`` at the repository root from ``benchmarks/results/*``."""
    parts = [INTRO, "## Summary", "",
             "| benchmark | headline figure | target / thesis | command | report |",
             "|---|---|---|---|---|"]
    for s in SECTIONS:
        present = (RESULTS / f"{s.stem}.md").exists()
        command = (_read_json(s.stem) or {}).get("command", s.command) if present else s.command
        command = f"`{command}`" if command.startswith("python") else command
        parts.append(f"| [{s.title}]({_anchor(s.title)}) | {_headline(s)} | {s.target} | "
                     f"{command} | {_link(s.stem) if present else '*to be filled*'} |")
    for s in SECTIONS:
        path = RESULTS / f"{s.stem}.md"
        parts += ["", f"## {s.title}", ""]
        if not path.exists():
            parts.append(f"*{s.placeholder or 'Not measured yet.'}*")
            continue
        text = path.read_text()
        parts.append(_body(text))
        details = " (with its details: diagnostics, per-run numbers)" if DETAILS in text else ""
        parts += ["", f"Full report{details}: {_link(s.stem)}."]
        related = [f"- {what}: {_link(stem)}" for stem, what in s.related
                   if (RESULTS / f"{stem}.md").exists()]
        if related:
            parts += ["", "Related reports:", "", *related]
    out = ROOT / "BENCHMARKS.md"
    out.write_text("\n".join(parts) + "\n")
    return out


def build_demonstrations(workers: int, scheduler: str | None) -> int:
    """``cached_demonstrations(30, seed=0)`` on the executor, in a subprocess; its exit code."""
    call = (f"cached_demonstrations(30, seed=0, scheduler={scheduler!r})" if scheduler
            else f"cached_demonstrations(30, seed=0, workers={int(workers)})")
    cmd = [sys.executable, "-c", f"from diagrams.bimanual import cached_demonstrations; {call}"]
    print(f"[run] {call}", flush=True)
    return subprocess.call(cmd, cwd=ROOT)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="pass --quick to every script")
    parser.add_argument("--only", nargs="*", default=None, help="script stems to run")
    parser.add_argument("--no-slow-tests", action="store_true")
    parser.add_argument("--assemble-only", action="store_true",
                        help="only rebuild BENCHMARKS.md from benchmarks/results")
    parser.add_argument("--workers", type=int, default=2, metavar="N",
                        help="local worker processes of the jobs (0: serial; default 2)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="a running Dask scheduler for the jobs; replaces --workers")
    args = parser.parse_args()
    where = (["--scheduler", args.scheduler] if args.scheduler
             else ["--workers", str(args.workers)])
    if args.assemble_only:
        print(assemble())
        return 0
    failures = []
    selected = [(script, extra) for script, extra in BENCHMARKS
                if not args.only or Path(script).stem in args.only]
    if any(script in DEMONSTRATION_SCRIPTS for script, _ in selected) and build_demonstrations(
            args.workers, args.scheduler):
        failures.append("cached_demonstrations(30, seed=0)")
    for script, extra in selected:
        if not (HERE / script).exists():
            print(f"[skip] {script}: not present")
            continue
        cmd = [sys.executable, f"benchmarks/{script}", *extra] + (["--quick"] if args.quick
                                                                  else [])
        if script in EXECUTOR_SCRIPTS:
            cmd += where
        print(f"[run] {' '.join(cmd)}", flush=True)
        start = time.perf_counter()
        code = subprocess.call(cmd, cwd=ROOT)
        print(f"[done] {script}: exit {code} in {time.perf_counter() - start:.0f} s", flush=True)
        if code:
            failures.append(script)
    if not args.no_slow_tests and not args.only:
        code = subprocess.call(
            [sys.executable, "-m", "pytest", "-q", "-m", "slow", "tests"], cwd=ROOT
        )
        if code not in (0, 5):
            failures.append("pytest -m slow")
    assemble()
    if failures:
        print("failed:", ", ".join(failures))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
