"""Real-time factor of the station scenarios (simulated seconds per wall second, one process).

- ``bimanual_box`` at its default 1 ms step: holding posture with the box resting on the table,
  and a full scripted grasp-and-lift demonstration (contacts made, squeezing, lifting);
  median of 5 runs each.
(The ``tactile_bench`` stroke cost is in ``benchmarks/tactile_dataset_cost.py``.)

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
from diagrams.station import make_station

RESULTS = Path(__file__).resolve().parent / "results"


def hold_rtf(duration: float) -> tuple[float, float]:
    """(wall, CPU) real-time factors of the station holding posture with the box resting."""
    station = make_station("bimanual_box")
    simulator = Simulator(station)
    simulator.Initialize()
    wall, cpu = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(duration)
    return duration / (time.perf_counter() - wall), duration / (time.process_time() - cpu)


def demonstration_rtf(seed: int) -> tuple[float, float]:
    """(wall, CPU) real-time factors of one scripted grasp-and-lift (simulation only)."""
    meta = run_demonstration(DemonstrationConfig(seed=seed)).meta
    return meta["real_time_factor"], meta["cpu_real_time_factor"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1 run each, shorter")
    args = parser.parse_args()
    runs = 1 if args.quick else 5
    hold_runs = [hold_rtf(1.0 if args.quick else 3.0) for _ in range(runs)]
    demo_runs = [demonstration_rtf(seed) for seed in range(runs)]
    hold, hold_cpu = (list(x) for x in zip(*hold_runs, strict=True))
    demo, demo_cpu = (list(x) for x in zip(*demo_runs, strict=True))
    result = {
        "bimanual_box_hold_rtf": hold,
        "bimanual_box_demonstration_rtf": demo,
        "bimanual_box_hold_cpu_rtf": hold_cpu,
        "bimanual_box_demonstration_cpu_rtf": demo_cpu,
        "median_hold_rtf": float(np.median(hold)),
        "median_demonstration_rtf": float(np.median(demo)),
        "load_average": os.getloadavg()[0],
        "cpu_count": os.cpu_count(),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "station_speed.json").write_text(json.dumps(result, indent=2))
    lines = [
        "## Station speed (`python benchmarks/station_speed.py`)\n",
        "Real-time factor = simulated s / wall s, one process, dt = 1 ms, SAP, "
        "hydroelastic_with_fallback, polygon surfaces. Target: bimanual_box >= 1.3x. "
        "CPU RTF = simulated s / process CPU s (robust to other processes on the machine; "
        f"1-minute load average at the end: {os.getloadavg()[0]:.1f}).\n",
        "| run | median wall RTF | median CPU RTF | wall RTF of each run |",
        "|---|---|---|---|",
        f"| bimanual_box, holding, box resting | {np.median(hold):.2f} | "
        f"{np.median(hold_cpu):.2f} | " + ", ".join(f"{x:.2f}" for x in hold) + " |",
        f"| bimanual_box, scripted grasp-and-lift | {np.median(demo):.2f} | "
        f"{np.median(demo_cpu):.2f} | " + ", ".join(f"{x:.2f}" for x in demo) + " |",
    ]
    lines += ["", "The tactile_bench stroke cost: `benchmarks/tactile_dataset_cost.py`."]
    (RESULTS / "station_speed.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
