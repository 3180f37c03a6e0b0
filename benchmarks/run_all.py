"""Run every benchmark, then the slow experiment tests, and assemble ``BENCHMARKS.md``.

Each benchmark script writes ``benchmarks/results/<name>.md`` (self-contained, with the command
that produced it) and ``.json``; this script concatenates the markdown files in a fixed order.
Usage: ``python benchmarks/run_all.py [--quick] [--only NAME ...]``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"

SIMULATED_NOTE = (
    "Feature settings: the seed's 1000 words and 12.5 ms overlap leave this set's 0.5 s strokes"
    " (13 segments) with sparse histograms; 100 words and a 45 ms overlap (5 ms hop, 91"
    " segments) were chosen by a quick sweep on this data set (--quick: 5 repetitions, 12 q; 12"
    " settings of n-words 50-300, overlap 12.5-47.5 ms, with and without --log-compress /"
    " --n-coefficients 50; best uMCA exp-1 accuracy 20-48%, PCA 21-44%), so the absolute numbers"
    " carry a small selection bias; in that sweep uMCA was ahead of PCA in 8 of the 12 settings,"
    " not in all."
)

# (script, extra arguments for a full run)
BENCHMARKS = [
    ("station_speed.py", []),
    ("contact_extraction.py", []),
    ("dmp_benchmark.py", []),
    ("phase_estimation.py", []),  # synthetic stand-in
    ("phase_estimation.py", ["--data", ".cache/demos"]),  # station demonstrations (see README)
    ("npdp_table51.py", []),
    ("npdp_scaling.py", []),
    ("tactile_dataset_cost.py", []),
    # synthetic stand-in -> tactile_experiments_synthetic.*
    ("tactile_experiments.py", ["--repetitions", "100"]),
    # simulated materials (built on first use, ~16 min on 2 processes; 500 repetitions as the
    # issue asks, ~40 min) -> tactile_experiments.*
    ("tactile_experiments.py",
     ["--simulated", "--repetitions", "500", "--n-words", "100", "--overlap", "0.045",
      "--note", SIMULATED_NOTE]),
    ("tactile_heldout_diagnosis.py", []),  # the in-diagram acceptance's strokes, offline
]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="pass --quick to every script")
    parser.add_argument("--only", nargs="*", default=None, help="script stems to run")
    parser.add_argument("--no-slow-tests", action="store_true")
    args = parser.parse_args()
    failures = []
    demos = ROOT / ".cache" / "demos"
    if len(list(demos.glob("*.npz"))) < 40 and not args.quick:
        # the station demonstrations the phase benchmark reads (~20 min on 2 processes)
        subprocess.call([sys.executable, "-m", "diagrams.cli", "demonstrations", str(demos),
                         "-n", "40", "--seed", "1000", "--processes", "2"], cwd=ROOT)
    for script, extra in BENCHMARKS:
        stem = Path(script).stem
        if args.only and stem not in args.only:
            continue
        if not (HERE / script).exists():
            print(f"[skip] {script}: not present")
            continue
        cmd = [sys.executable, str(HERE / script), *extra] + (["--quick"] if args.quick else [])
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


def assemble() -> Path:
    """Concatenate ``benchmarks/results/*.md`` into ``BENCHMARKS.md`` at the repository root."""
    order = [Path(s).stem for s, _ in BENCHMARKS]
    order.insert(order.index("phase_estimation") + 1, "phase_estimation_station")
    files = sorted(RESULTS.glob("*.md"), key=lambda p: (order.index(p.stem)
                                                        if p.stem in order else 99, p.stem))
    parts = [
        "# Benchmarks\n",
        "Measured on the project's reference machine (2 cores, no GPU). Regenerate everything with "
        "`make bench` (`python benchmarks/run_all.py`); each section names the command that "
        "produced it. Speed figures are ratios or medians measured side by side in one run.\n",
    ]
    parts += [_as_section(p.read_text()) for p in files]
    out = ROOT / "BENCHMARKS.md"
    out.write_text("\n".join(parts))
    return out


def _as_section(text: str) -> str:
    """A result file as a level-2 section: headings shift down one level if it starts at level 1."""
    text = text.strip()
    if text.startswith("# "):
        text = "\n".join("#" + line if line.startswith("#") else line for line in text.splitlines())
    return text + "\n"


if __name__ == "__main__":
    sys.exit(main())
