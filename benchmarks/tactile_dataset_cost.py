"""Cost of the simulated materials data set: where a tactile stroke's time goes.

All variants are measured side by side in one run (CPU seconds of this process, which a loaded
machine distorts less than wall time; wall time and the load average are reported too):

- the per-step cost of the ``tactile_bench`` station at the sensor rate (5 kHz) in free space (the
  approach) and with the pin in contact (the stroke), for: the data-set setup (the pin joint's
  generalized contact force read in C++, the Python ``VibrationSensor`` in the loop); the pin force
  summed from the contact results by the Python ``PinContactForce`` (the plant then builds its
  full contact results every step); no vibration sensor (no Python system at 5 kHz: its share);
  a 0.5 mm plate grid instead of 0.25 mm; the pin's hydroelastic
  ``mesh_resolution_hint`` at 2 mm instead of 1 mm (a modified copy of ``hand_sprung_pin.sdf``);
  with the contact polygon count at the end of the stroke;
- a whole stroke: the old way (``run_stroke``, a station built per stroke, the 1.15 s default
  stroke) against the data set's way (``StrokeRig``: one build per plate, 0.56 s strokes from a
  fresh Context);
- the data set's generation cost, read from the full data set's metadata when it exists
  (``.cache/tactile/full.npz``, made by ``python -m diagrams.tactile --out ...``).

Usage: ``python benchmarks/tactile_dataset_cost.py [--quick] [--output-dir DIR]
[--report-only | --update-generation [--load-note TEXT]]``; writes
``tactile_dataset_cost{_quick}.{md,json}`` to ``benchmarks/results`` (or ``DIR``).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

import diagrams.station  # noqa: F401  (pydrake import order)
from diagrams.scenario import PlateConfig, load_scenario
from diagrams.tactile import (
    DatasetConfig,
    StrokeConfig,
    StrokeRig,
    load_tactile_dataset,
    run_stroke,
)

ROOT = Path(__file__).resolve().parent.parent

RESULTS = Path(__file__).resolve().parent / "results"


def _scenario(resolution: float = 2.5e-4, sensor: bool = True, hand_model: str | None = None,
              contact_results: bool = False):
    sc = load_scenario("tactile_bench")
    if contact_results:  # the pin force summed from the contact results in Python
        sc.vibration = dc.replace(sc.vibration, sensing_joint="")
    sc.plates = [PlateConfig(name="surface", kind="mosaic", params={"tile_size": 5e-3}, seed=1,
                             size=list(DatasetConfig().plate_size), xyz=list(sc.plates[0].xyz),
                             resolution=resolution)]  # the data set's plate: its stroke fits
    sc.contact_pairs = []
    if not sensor:
        sc.vibration = None
    if hand_model is not None:
        arm = dc.replace(sc.arms[0], hand_model=hand_model)
        sc.arms = [arm]
    return sc


def _coarse_pin_hand(hint: float = 2e-3) -> str:
    """A copy of ``hand_sprung_pin.sdf`` whose pin geometries have resolution hint ``hint``."""
    import sdf

    text = sdf.model_path("hand_sprung_pin.sdf").read_text()
    lines, out, in_pin = text.splitlines(), [], False
    for line in lines:
        if "<collision name=\"pin_" in line:
            in_pin = True
        if in_pin and "mesh_resolution_hint" in line:
            line = f"          <drake:mesh_resolution_hint>{hint:g}</drake:mesh_resolution_hint>"
            in_pin = False
        out.append(line)
    path = sdf.cache_dir() / f"hand_sprung_pin_hint{hint * 1e3:g}mm.sdf"
    path.write_text("\n".join(out) + "\n")
    return str(path)


def _contact_faces(rig: StrokeRig, context) -> int:
    station_context = rig.station.GetMyContextFromRoot(context)
    results = rig.station.GetOutputPort("contact_results").Eval(station_context)
    return int(sum(results.hydroelastic_contact_info(i).contact_surface().num_faces()
                   for i in range(results.num_hydroelastic_contacts())))


def timed_stroke(rig: StrokeRig, config: StrokeConfig, time_step: float) -> dict:
    """CPU microseconds per plant step in the approach (free) and the stroke (contact)."""
    from pydrake.systems.analysis import Simulator

    context = rig.prepare(config)
    sim = Simulator(rig.diagram, context)
    out = {}
    t2, t3 = config.stroke_window
    for name, (a, b) in {"free": (0.0, 0.6 * config.press_time), "settle": (
            0.6 * config.press_time, t2), "contact": (t2, t3)}.items():
        sim.AdvanceTo(a)
        c, w = time.process_time(), time.perf_counter()
        sim.AdvanceTo(b)
        steps = (b - a) / time_step
        out[f"{name}_cpu_us_per_step"] = (time.process_time() - c) / steps * 1e6
        out[f"{name}_wall_us_per_step"] = (time.perf_counter() - w) / steps * 1e6
    out["contact_faces_end"] = _contact_faces(rig, context)
    return out


def _rig_stroke(quick: bool) -> StrokeConfig:
    """The data set's stroke (shorter with ``quick``) from the plate's centre line."""
    ds = DatasetConfig()
    length = 0.012 if quick else ds.stroke_length
    return StrokeConfig(plate="surface", start=(-0.5 * length, 0.0), length=length,
                        speed=ds.stroke_speed, press_depth=ds.press_depth,
                        press_time=ds.press_time, settle_time=ds.settle_time, lift_time=0.0,
                        approach_height=ds.approach_height)


def _old_stroke(quick: bool) -> StrokeConfig:
    """``run_stroke``'s default stroke (shorter with ``quick``)."""
    return StrokeConfig(plate="ridges_2mm", length=0.02 if quick else 0.05)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="shorter strokes, one repetition")
    parser.add_argument("--update-generation", action="store_true",
                        help="only refresh the full data set's section of the existing results")
    parser.add_argument("--report-only", action="store_true",
                        help="rewrite the markdown from the existing JSON")
    parser.add_argument("--load-note", default="",
                        help="with --update-generation: what else ran on the machine meanwhile")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    args = parser.parse_args()
    out = args.output_dir
    if args.update_generation or args.report_only:
        name = "tactile_dataset_cost" + ("_quick" if args.quick else "")
        result = json.loads((out / f"{name}.json").read_text())
        if args.update_generation:
            result["generation"] = generation_cost()
            if result["generation"] is not None:
                result["generation"]["load_note"] = args.load_note
        result.setdefault("reps", 1 if args.quick else 2)
        result.setdefault("old_stroke", dc.asdict(_old_stroke(args.quick)))
        result.setdefault("rig_stroke", dc.asdict(_rig_stroke(args.quick)))
        write_report(result, out)
        return
    stroke = _rig_stroke(args.quick)
    length = stroke.length
    reps = 1 if args.quick else 2
    dt = load_scenario("tactile_bench").plant_config.time_step
    variants = {
        "data set setup (0.25 mm plate; pin-joint force in C++, Python sensor)": {},
        "pin force from the contact results (Python PinContactForce)": {"contact_results": True},
        "no vibration sensor (no Python system at 5 kHz)": {"sensor": False},
        "plate grid 0.5 mm": {"resolution": 5e-4},
        "pin resolution hint 2 mm": {"hand_model": _coarse_pin_hand(2e-3)},
    }
    rows = {name: [] for name in variants}
    builds = {}
    for _rep in tqdm(range(reps), desc="repetitions"):
        for name, kw in variants.items():
            c = time.process_time()
            rig = StrokeRig("surface", _scenario(**kw), first=stroke)
            builds.setdefault(name, []).append(time.process_time() - c)
            rows[name].append(timed_stroke(rig, stroke, dt))
    per_step = {name: {k: float(np.median([r[k] for r in rs])) for k in rs[0]}
                for name, rs in rows.items()}
    for name in per_step:
        per_step[name]["build_cpu_s"] = float(np.median(builds[name]))

    # a whole stroke: station per stroke (the old default) vs the rig (one build per plate)
    old = _old_stroke(args.quick)
    c, w = time.process_time(), time.perf_counter()
    run_stroke(old)
    old_cost = {"simulated_s": old.duration, "cpu_s": time.process_time() - c,
                "wall_s": time.perf_counter() - w}
    c = time.process_time()
    rig = StrokeRig("surface", _scenario(), first=stroke)
    build_cpu = time.process_time() - c
    runs = []
    for y in (-7e-3, 0.0, 7e-3):
        cfg = dc.replace(stroke, start=(-0.5 * length, y))
        c, w = time.process_time(), time.perf_counter()
        rig.run(cfg)
        runs.append((time.process_time() - c, time.perf_counter() - w))
    rig_cost = {"simulated_s": stroke.duration, "build_cpu_s": build_cpu,
                "cpu_s_per_stroke": float(np.median([r[0] for r in runs])),
                "wall_s_per_stroke": float(np.median([r[1] for r in runs]))}
    rig_cost["cpu_s_per_simulated_s"] = rig_cost["cpu_s_per_stroke"] / stroke.duration
    rig_cost["real_time_factor_cpu"] = stroke.duration / rig_cost["cpu_s_per_stroke"]
    rig_cost["real_time_factor_wall"] = stroke.duration / rig_cost["wall_s_per_stroke"]
    old_cost["cpu_s_per_simulated_s"] = old_cost["cpu_s"] / old.duration

    load = os.getloadavg()
    result = {"per_step": per_step, "stroke_old": old_cost, "stroke_rig": rig_cost,
              "generation": generation_cost(), "time_step": dt, "quick": args.quick,
              "load_average": load, "machine": platform.platform(), "cpus": os.cpu_count(),
              "reps": reps, "old_stroke": dc.asdict(old), "rig_stroke": dc.asdict(stroke)}
    write_report(result, out)


def generation_cost() -> dict | None:
    """The full data set's generation cost from its metadata (None if it was not made)."""
    full = ROOT / ".cache" / "tactile" / "full.npz"
    if not full.exists():
        return None
    arrays, meta = load_tactile_dataset(full)
    ds = DatasetConfig(**{k: tuple(v) if isinstance(v, list) else v
                          for k, v in meta["config"].items()})
    generation = dict(meta["cost"])
    generation["path"] = str(full.relative_to(ROOT))
    generation["n_images"] = int(arrays["images"].shape[0])
    generation["full_stroke_simulated_s"] = StrokeConfig(
        length=ds.stroke_length, speed=ds.stroke_speed, press_time=ds.press_time,
        settle_time=ds.settle_time, lift_time=0.0, accel_time=ds.accel_time).duration
    generation.setdefault("n_passes", generation["n_strokes"])
    generation["n_passes_per_region"] = ds.n_passes
    generation["kept_seconds_per_region"] = ds.n_region_samples / 5000.0
    generation["stroke"] = (f"{ds.stroke_length * 100:g} cm at {ds.stroke_speed * 100:g} cm/s, "
                            f"{ds.press_depth * 1e3:g} mm press = "
                            f"{500 * ds.press_depth:g} N preload")
    generation["contact_loss"] = meta.get("contact_loss")
    return generation


def write_report(result: dict, out: Path = RESULTS) -> None:
    """Write ``tactile_dataset_cost{_quick}.{md,json}`` to ``out``."""
    per_step, old_cost, rig_cost = result["per_step"], result["stroke_old"], result["stroke_rig"]
    old, stroke = StrokeConfig(**result["old_stroke"]), StrokeConfig(**result["rig_stroke"])
    generation, load, dt, reps = (result["generation"], result["load_average"],
                                  result["time_step"], result["reps"])
    length, build_cpu, quick = stroke.length, rig_cost["build_cpu_s"], result["quick"]
    name = "tactile_dataset_cost" + ("_quick" if quick else "")
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(result, indent=2))
    md = [f"# Tactile data-set cost{' (quick)' if quick else ''}", "",
          f"Command: `python benchmarks/tactile_dataset_cost.py{' --quick' if quick else ''}`"
          f"; {result['cpus']} cores, load average {load[0]:.1f} / {load[1]:.1f} during the "
          "run (the machine is shared: wall time is inflated by the load; CPU time of this "
          f"process is the comparable number). Plant at dt = {dt:g} s = the sensor's 5 kHz; "
          f"medians of {reps} repetition(s), variants measured side by side.", "",
          "## One stroke", "",
          "| way | simulated s | CPU s | CPU s per simulated s | wall s |", "|---|---|---|---|---|",
          f"| `run_stroke` (station built per stroke, {old.length * 100:g} cm at "
          f"{old.speed * 100:g} cm/s, 1 mm approach, lift) | {old_cost['simulated_s']:.2f} | "
          f"{old_cost['cpu_s']:.1f} | {old_cost['cpu_s_per_simulated_s']:.1f} | "
          f"{old_cost['wall_s']:.1f} |",
          f"| `StrokeRig.run` (data set: {length * 100:g} cm at {stroke.speed * 100:g} cm/s, "
          f"0.3 mm approach, no lift; build {build_cpu:.1f} CPU s once per plate) | "
          f"{rig_cost['simulated_s']:.2f} | {rig_cost['cpu_s_per_stroke']:.1f} | "
          f"{rig_cost['cpu_s_per_simulated_s']:.1f} | {rig_cost['wall_s_per_stroke']:.1f} |", "",
          f"tactile_bench stroke cost per simulated second at the sensor rate (5 kHz): "
          f"{rig_cost['cpu_s_per_simulated_s']:.1f} CPU s (real-time factor "
          f"{rig_cost['real_time_factor_cpu']:.2f} on CPU time, "
          f"{rig_cost['real_time_factor_wall']:.2f} on wall time under this load)."]
    if generation:
        g = generation
        md += ["", "## Full data set", "",
               f"`{g['path']}`: {g['n_strokes']} regions x {g.get('n_passes_per_region', 1)} "
               f"passes = {g['n_passes']} strokes ({g.get('stroke', '')}; "
               f"{g['full_stroke_simulated_s']:.2f} s simulated each, "
               f"{g.get('kept_seconds_per_region', float('nan')):.2f} s kept per region), "
               f"{g['n_images']} images; generated in {g['wall_seconds']:.0f} s "
               f"wall ({g['wall_seconds'] / 60:.1f} min) with {g['processes']} processes "
               f"(shared machine{'; ' + g['load_note'] if g.get('load_note') else ''}); "
               f"{g['cpu_seconds']:.0f} CPU s in all = {g['cpu_seconds'] / g['n_strokes']:.1f} "
               f"CPU s per region including builds and images, "
               f"{g['cpu_per_simulated_second']:.1f} CPU s per simulated second "
               f"({g['cpu_seconds'] / 2 / 60:.1f} min of wall on 2 unshared cores)."]
        if g.get("contact_loss"):
            c = g["contact_loss"]
            md += ["", f"Loss of contact: {100 * c['mean']:.2f} % of the kept samples; worst "
                   f"pass {100 * c['max_pass']:.1f} %; {c['passes_over_5pct']} of "
                   f"{c['n_passes']} passes above 5 %. Per material (%): " + ", ".join(
                       f"{m} {100 * v:.1f}" for m, v in c["per_material"].items()) + "."]
    md += ["", "## Details", "", "### Per plant step (CPU microseconds)", "",
           "| variant | free space | settling (in contact) | stroke (contact) | "
           "contact polygons | build (CPU s) |", "|---|---|---|---|---|---|"]
    for vname, r in per_step.items():
        md.append(f"| {vname} | {r['free_cpu_us_per_step']:.0f} | "
                  f"{r['settle_cpu_us_per_step']:.0f} | {r['contact_cpu_us_per_step']:.0f} | "
                  f"{r['contact_faces_end']} | {r['build_cpu_s']:.2f} |")
    base = per_step[next(iter(per_step))]["contact_cpu_us_per_step"]
    md += ["", "Ratios to the data-set setup in contact: " + ", ".join(
        f"{v}: {r['contact_cpu_us_per_step'] / base:.2f}" for v, r in per_step.items())]
    (out / f"{name}.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
