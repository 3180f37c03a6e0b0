"""Real-time factor of the station scenarios (simulated seconds per wall second, one process).

- ``bimanual_box`` at its scenario's plant step and contact approximation (lagged, solved by SAP;
  hydroelastic_with_fallback, polygon surfaces):
  holding posture with the box resting on the table, and full scripted grasp-and-lift
  demonstrations (contacts made, squeezing, lifting); median of 5 runs each.
- Side by side in the same run, the station as it was before the speed work (``before``):
  compliant hydroelastic pad and fingers (2e6 Pa, as ``sdf/hand.sdf`` had them) and the Python
  ``VibrationSensor`` (``|F|`` sensing). Same seeds, same machine state.
- A profile of one demonstration: CPU cost per step in each ground-truth contact phase and the
  Python callbacks (cProfile), and of the bare plant (fixed inputs, no controllers or sensing).

(The ``tactile_bench`` stroke cost is in ``benchmarks/tactile_dataset_cost.py``.)

Usage: ``python benchmarks/station_speed.py [--quick] [--output-dir DIR]``; writes
``station_speed.md`` and ``.json`` to ``benchmarks/results`` (or ``DIR``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: no spinning BLAS threads

import argparse
import cProfile
import json
import pstats
import re
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus
from tqdm import tqdm

import diagrams.playback as playback
import sdf
from diagrams.bimanual import PHASE_NAMES, DemonstrationConfig, run_demonstration
from diagrams.scenario import Scenario, load_scenario
from diagrams.station import make_station

RESULTS = Path(__file__).resolve().parent / "results"

#: What the profile of the old station showed (measured once, 2026-12-14, pydrake 1.51.1, this
#: machine; ``perf record -e cpu-clock --call-graph dwarf`` of one demonstration, and ablations of
#: the demonstration diagram by process CPU time, min of 3); the numbers above are re-measured.
PROFILE_NOTES = """### Where a step went before the speed work (old station, measured once)

- Old demonstration: ~1000 us CPU per 1 ms step (0.9-1.05x); no-contact phase ~670 us, both
  hands ~1220 us. Inside `AdvanceTo`: the plant's unrestricted update (the SAP step) ~75 %,
  discrete updates of the other systems ~15 %, publish events (loggers) ~5 %.
- The SAP step: contact problem assembly (`SapDriver::CalcContactProblemCache`, one constraint
  with its Jacobian per contact face) ~55 % of it, the SAP solve ~45 %; the hydroelastic
  geometry (`ComputeContactSurfacesWithFallback`) 60-75 us with the box on the table (40 faces)
  and 110-140 us with both fingers on the box (26 + 26 compliant-compliant faces,
  `IntersectCompliantVolumes`); the bare plant 320 us/step resting, 530-660 us in contact.
- Python systems: `VibrationSensor` at 1 kHz ~110 us/step in the station (its body 15 us
  alone; the rest is the per-step Python event dispatch and input evaluation);
  `ContactDistributions` evaluated by the 100 Hz loggers ~300-500 us per evaluation
  (30-50 us/step); `FramePoses`, `HandCommandHold` (100 Hz) a few us/step.
- C++ controllers: `DifferentialInverseKinematicsIntegrator` 74 us per update at 100 Hz per arm
  (15 us/step for two), gravity compensation 7.6 us per arm per step; an empty 1 kHz discrete
  event costs ~25-40 us/step in this diagram (C++ or Python).
- Changes (all physics-preserving, see `sdf/hand.sdf` and
  `systems/tactile/_linear_vibration_sensor.py`):
  rigid hydroelastic pad and fingers (compliant-rigid instead of compliant-compliant hand-box
  surfaces; the 1e6 Pa box keeps ~97 % of the grasp compliance; squeeze forces within 2 % on 8
  seeds), the noiseless sensor as a C++ `LinearSystem` shift register (same numbers to 1e-12;
  the bimanual sensing axis made explicit, the finger force never pulls), and a cheaper bulk
  contact decoder (`benchmarks/contact_extraction.py`)."""
_COMPLIANT = {"pad_collision": 0.01, "finger_left_collision": 0.005,
              "finger_right_collision": 0.005}


def before_scenario(directory: Path) -> Path:
    """``bimanual_box`` as before the speed work: compliant pad/fingers, Python |F| sensor."""
    text = sdf.model_path("hand.sdf").read_text()
    for name, hint in _COMPLIANT.items():
        text = re.sub(
            rf'(<collision name="{name}">.*?)<drake:rigid_hydroelastic/>',
            lambda m, h=hint: m.group(1) + "<drake:compliant_hydroelastic/>\n"
            "          <drake:hydroelastic_modulus>2.0e6</drake:hydroelastic_modulus>\n"
            f"          <drake:mesh_resolution_hint>{h}</drake:mesh_resolution_hint>",
            text, count=1, flags=re.S,
        )
    hand = directory / "hand_compliant_fingers.sdf"
    hand.write_text(text)
    scenario = load_scenario("bimanual_box")
    for arm in scenario.arms:
        arm.hand_model = str(hand)
    scenario.vibration.axis = []  # |F|: the Python VibrationSensor
    path = directory / "bimanual_box_before.yaml"
    path.write_text(yaml_dump_typed(scenario, schema=Scenario))
    return path


def hold_rtf(duration: float, scenario: str | Path = "bimanual_box") -> tuple[float, float]:
    """(wall, CPU) real-time factors of the station holding posture with the box resting."""
    station = make_station(scenario)
    simulator = Simulator(station)
    simulator.Initialize()
    wall, cpu = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(duration)
    return duration / (time.perf_counter() - wall), duration / (time.process_time() - cpu)


def demonstration_rtf(seed: int, scenario: str | Path = "bimanual_box") -> tuple[float, float]:
    """(wall, CPU) real-time factors of one scripted grasp-and-lift (simulation only)."""
    meta = run_demonstration(DemonstrationConfig(seed=seed, scenario=str(scenario))).meta
    return meta["real_time_factor"], meta["cpu_real_time_factor"]


class _MonitoredSimulator(Simulator):
    """A Simulator that records (time, process CPU time) after every step."""

    records: list = []

    def __init__(self, diagram, context=None):
        super().__init__(diagram) if context is None else super().__init__(diagram, context)

        def monitor(ctx):
            _MonitoredSimulator.records.append((ctx.get_time(), time.process_time()))
            return EventStatus.Succeeded()

        self.set_monitor(monitor)


def profile_demonstration(seed: int = 0) -> dict:
    """Per-phase CPU cost per step and the Python callbacks of one demonstration."""
    _MonitoredSimulator.records = []
    original = playback.Simulator
    playback.Simulator = _MonitoredSimulator
    profiler = cProfile.Profile()
    try:
        profiler.enable()
        demo = run_demonstration(DemonstrationConfig(seed=seed))
        profiler.disable()
    finally:
        playback.Simulator = original
    r = np.array(_MonitoredSimulator.records)
    cost, t = np.diff(r[:, 1]), r[1:, 0]
    idx = np.clip(np.searchsorted(demo["t"], t), 0, len(demo["t"]) - 1)
    phase = demo["phase"][idx]
    per_phase = {PHASE_NAMES[p]: (float(1e6 * cost[phase == p].mean()), int((phase == p).sum()))
                 for p in range(len(PHASE_NAMES)) if np.any(phase == p)}
    stats = pstats.Stats(profiler)
    steps = len(cost)
    root = Path(__file__).resolve().parents[1]
    python = {}
    for (file, _, func), (_, ncalls, tottime, _, _) in stats.stats.items():
        path = Path(file).resolve()
        if path.is_relative_to(root) and ".venv" not in path.parts:
            python[f"{path.relative_to(root).as_posix()}:{func}"] = (ncalls, tottime)
    top = sorted(python.items(), key=lambda kv: -kv[1][1])[:10]
    return {
        "seed": seed,
        "steps": steps,
        "mean_us_per_step_profiled": float(1e6 * cost.mean()),
        "per_phase_us_per_step": per_phase,
        "python_self_time_s": {k: [int(n), float(c)] for k, (n, c) in top},
    }


def bare_plant_us_per_step(duration: float = 0.5) -> float:
    """CPU us per step of the plant alone (station inputs fixed to their held values)."""
    station = make_station("bimanual_box")
    context = station.CreateDefaultContext()
    simulator = Simulator(station, context)
    simulator.AdvanceTo(0.05)
    plant = station.GetSubsystemByName("plant")
    # a station of only the plant + scene graph: rebuild and fix the plant's inputs
    from pydrake.multibody.plant import AddMultibodyPlant
    from pydrake.systems.framework import DiagramBuilder

    from diagrams.station import _add_models

    scenario = load_scenario("bimanual_box")
    builder = DiagramBuilder()
    bare, _ = AddMultibodyPlant(scenario.plant_config, builder)
    _add_models(scenario, bare)
    bare.Finalize()
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    src = plant.GetMyContextFromRoot(simulator.get_context())
    dst = bare.GetMyContextFromRoot(ctx)
    bare.SetPositionsAndVelocities(dst, plant.GetPositionsAndVelocities(src))
    for i in range(plant.num_input_ports()):
        port = plant.get_input_port(i)
        if port.HasValue(src) and port.get_data_type().name == "kVectorValued":
            bare.get_input_port(i).FixValue(dst, port.Eval(src))
    sim = Simulator(diagram, ctx)
    sim.Initialize()
    cpu = time.process_time()
    sim.AdvanceTo(ctx.get_time() + duration)
    return 1e6 * (time.process_time() - cpu) / (duration / scenario.plant_config.time_step)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1 run each, shorter")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    args = parser.parse_args()
    out = args.output_dir
    runs = 1 if args.quick else 5
    hold_s = 1.0 if args.quick else 3.0
    with tempfile.TemporaryDirectory() as tmp:
        before = before_scenario(Path(tmp))
        rows = {"hold": [], "hold_before": [], "demo": [], "demo_before": []}
        for i in tqdm(range(runs), desc="station speed (interleaved)"):
            rows["hold"].append(hold_rtf(hold_s))
            rows["hold_before"].append(hold_rtf(hold_s, before))
            rows["demo"].append(demonstration_rtf(i))
            rows["demo_before"].append(demonstration_rtf(i, before))
    profile = profile_demonstration(0)
    bare = bare_plant_us_per_step()
    med = {k: (float(np.median([w for w, _ in v])), float(np.median([c for _, c in v])))
           for k, v in rows.items()}
    plant_config = load_scenario("bimanual_box").plant_config
    result = {
        "command": "python benchmarks/station_speed.py" + (" --quick" if args.quick else ""),
        "runs": runs,
        "rtf_wall_cpu": {k: [list(x) for x in v] for k, v in rows.items()},
        "median_wall_cpu": med,
        "median_hold_rtf": med["hold"][0],
        "median_demonstration_rtf": med["demo"][0],
        "median_demonstration_cpu_rtf": med["demo"][1],
        "profile": profile,
        "bare_plant_hold_us_per_step": bare,
        "load_average": os.getloadavg()[0],
        "cpu_count": os.cpu_count(),
        "time_step_s": float(plant_config.time_step),
        "contact_approximation": str(plant_config.discrete_contact_approximation),
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "station_speed.json").write_text(json.dumps(result, indent=2))
    label = {
        "hold": "bimanual_box, holding, box resting",
        "hold_before": "same, before (compliant pad/fingers, Python sensor)",
        "demo": "bimanual_box, scripted grasp-and-lift",
        "demo_before": "same, before (compliant pad/fingers, Python sensor)",
    }
    lines = [
        "# Station speed\n",
        f"Command: `{result['command']}`.\n",
        "Real-time factor = simulated s / wall s, one process, plant step "
        f"{1e3 * result['time_step_s']:g} ms, "
        f"{result.get('contact_approximation', 'sap')} contact approximation (SAP solver), "
        "hydroelastic_with_fallback, polygon surfaces. Target: bimanual_box >= 1.3x. "
        "CPU RTF = simulated s / process CPU s (robust to other processes on the machine; "
        f"1-minute load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs). "
        f"Current and `before` runs interleaved, {runs} each "
        f"(demonstrations: seeds 0-{runs - 1}).\n",
        "| run | median wall RTF | median CPU RTF | wall RTF of each run |",
        "|---|---|---|---|",
    ]
    for key, text in label.items():
        lines.append(f"| {text} | {med[key][0]:.2f} | {med[key][1]:.2f} | "
                     + ", ".join(f"{w:.2f}" for w, _ in rows[key]) + " |")
    lines += [
        "",
        f"Speed-up of the grasp-and-lift: {med['demo'][1] / med['demo_before'][1]:.2f}x (CPU).",
        "",
        "## Details",
        "",
        f"### Profile of one demonstration (seed 0, under cProfile, {profile['steps']} steps)",
        "",
        "| ground-truth phase | CPU us per step | steps |",
        "|---|---|---|",
    ]
    lines += [f"| {k} | {v:.0f} | {n} |" for k, (v, n) in profile["per_phase_us_per_step"].items()]
    lines += [
        "",
        f"Bare plant (plant + scene graph only, inputs fixed, holding with the box resting): "
        f"{bare:.0f} us per step.",
        "",
        "Python functions of the project by self time (s over the run, under cProfile):",
        "",
        "| function | calls | self s |",
        "|---|---|---|",
    ]
    lines += [f"| `{k}` | {n} | {c:.3f} |"
              for k, (n, c) in profile["python_self_time_s"].items()]
    lines += ["", PROFILE_NOTES, "",
              "The tactile_bench stroke cost: `benchmarks/tactile_dataset_cost.py`."]
    (out / "station_speed.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
