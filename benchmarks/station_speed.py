"""Real-time factor of the station scenarios (simulated seconds per wall second, one process).

- ``bimanual_box`` at its default 1 ms step: holding posture with the box resting on the table,
  and a full scripted grasp-and-lift demonstration (contacts made, squeezing, lifting);
  median of 5 runs each.
- ``tactile_bench``: one stroke of the pin across a textured plate at the sensor rate; the cost
  per simulated second is reported.

Usage: ``python benchmarks/station_speed.py [--quick]``; writes
``benchmarks/results/station_speed.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

from diagrams.demonstrations import DemonstrationConfig, run_demonstration
from diagrams.scenario import load_scenario
from diagrams.station import make_station

RESULTS = Path(__file__).resolve().parent / "results"


def hold_rtf(duration: float) -> float:
    station = make_station("bimanual_box")
    simulator = Simulator(station)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    return duration / (time.perf_counter() - start)


def demonstration_rtf(seed: int) -> float:
    return run_demonstration(DemonstrationConfig(seed=seed)).meta["real_time_factor"]


def tactile_stroke_cost(duration: float) -> dict[str, float] | None:
    try:
        from diagrams.tactile_stroke import StrokeConfig, run_stroke
    except ImportError:
        return None
    scenario = load_scenario("tactile_bench")
    start = time.perf_counter()
    run_stroke(StrokeConfig(duration=duration), scenario=scenario)
    wall = time.perf_counter() - start
    return {"sim_seconds": duration, "wall_seconds": wall, "wall_per_sim_second": wall / duration,
            "time_step": scenario.time_step}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1 run each, shorter")
    args = parser.parse_args()
    runs = 1 if args.quick else 5
    hold = [hold_rtf(1.0 if args.quick else 3.0) for _ in range(runs)]
    demo = [demonstration_rtf(seed) for seed in range(runs)]
    tactile = tactile_stroke_cost(0.2 if args.quick else 1.0)
    result = {
        "bimanual_box_hold_rtf": hold,
        "bimanual_box_demonstration_rtf": demo,
        "median_hold_rtf": float(np.median(hold)),
        "median_demonstration_rtf": float(np.median(demo)),
        "tactile_bench": tactile,
        "cpu_count": os.cpu_count(),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "station_speed.json").write_text(json.dumps(result, indent=2))
    lines = [
        "## Station speed (`python benchmarks/station_speed.py`)\n",
        "Real-time factor = simulated s / wall s, one process, dt = 1 ms, SAP, "
        "hydroelastic_with_fallback, polygon surfaces. Target: bimanual_box >= 1.3x.\n",
        "| run | median RTF | all runs |",
        "|---|---|---|",
        f"| bimanual_box, holding, box resting | {np.median(hold):.2f} | "
        + ", ".join(f"{x:.2f}" for x in hold) + " |",
        f"| bimanual_box, scripted grasp-and-lift | {np.median(demo):.2f} | "
        + ", ".join(f"{x:.2f}" for x in demo) + " |",
    ]
    if tactile:
        lines += [
            "",
            f"tactile_bench stroke at dt = {tactile['time_step']:.0e} s: "
            f"{tactile['wall_per_sim_second']:.1f} wall s per simulated s.",
        ]
    (RESULTS / "station_speed.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
