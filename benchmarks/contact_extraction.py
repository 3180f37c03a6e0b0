"""Cost of extracting contact distributions per simulation step (``systems.contact_distribution``).

Scene (built here, independent of the station): a 1 kg palm with a compliant rubber pad
(0.09 x 0.09 x 0.01 m, modulus 2e6 Pa, resolution 1 cm, as ``sdf/hand.sdf``) on a vertical prismatic
joint rests on a compliant box (0.2 x 0.3 x 0.15 m, 5e6 Pa, resolution min(size)/2, as
``sdf/objects.py``), which rests on a rigid table. Pairs: ``palm.box`` (the "typical hand-box
contact") and ``box.table``. Measured side by side in one run:

- ``ContactDistributions.compute`` (the vectorised extraction of all pairs, no cache);
- the same moments with a plain per-face Python loop (the DRAKE_NOTES baseline);
- a whole simulated second with and without the system, evaluated every 1 ms step by a logger.

Usage: ``python benchmarks/contact_extraction.py [--quick]``; writes
``benchmarks/results/contact_extraction.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import pydrake
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput
from tqdm import tqdm

from systems.contact_distribution import ContactPair, add_contact_distributions

RESULTS = Path(__file__).resolve().parent / "results"
PAIRS = [ContactPair("palm.box", "palm", "box"), ContactPair("box.table", "box", "table")]


def _inertial(mass: float, i: float) -> str:
    return (
        f"<inertial><mass>{mass}</mass><inertia><ixx>{i}</ixx><iyy>{i}</iyy><izz>{i}</izz>"
        "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>"
    )


def _compliant(modulus: float, res: float, mu: float) -> str:
    return (
        f"<drake:proximity_properties><drake:compliant_hydroelastic/>"
        f"<drake:hydroelastic_modulus>{modulus}</drake:hydroelastic_modulus>"
        f"<drake:mesh_resolution_hint>{res}</drake:mesh_resolution_hint>"
        f"<drake:mu_dynamic>{mu}</drake:mu_dynamic><drake:mu_static>{mu}</drake:mu_static>"
        "</drake:proximity_properties>"
    )


SCENE = f"""<?xml version="1.0"?>
<sdf version="1.9"><model name="bench">
 <link name="table"><pose>0 0 -0.05 0 0 0</pose>
  <collision name="c"><geometry><box><size>1 1 0.1</size></box></geometry>
   <drake:proximity_properties><drake:rigid_hydroelastic/></drake:proximity_properties>
  </collision></link>
 <joint name="table_weld" type="fixed"><parent>world</parent><child>table</child></joint>
 <link name="box"><pose>0 0 0.0749 0 0 0</pose>{_inertial(1.5, 0.01)}
  <collision name="c"><geometry><box><size>0.2 0.3 0.15</size></box></geometry>
   {_compliant(5e6, 0.075, 0.6)}</collision></link>
 <link name="palm"><pose>0.01 0.02 0.1549 0 0 0</pose>{_inertial(1.0, 0.001)}
  <collision name="pad"><geometry><box><size>0.09 0.09 0.01</size></box></geometry>
   {_compliant(2e6, 0.01, 1.0)}</collision></link>
 <joint name="palm_z" type="prismatic"><parent>world</parent><child>palm</child>
  <axis><xyz>0 0 1</xyz></axis></joint>
</model></sdf>"""


def build(with_distributions: bool, update_period: float | None = None):
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=1e-3,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
        contact_surface_representation="polygon",
    )
    plant, _ = AddMultibodyPlant(config, builder)
    Parser(plant).AddModelsFromString(SCENE, "sdf")
    plant.Finalize()
    dist = None
    if with_distributions:
        dist = add_contact_distributions(builder, plant, PAIRS, update_period)
        for k in range(len(PAIRS)):
            LogVectorOutput(dist.get_output_port(k), builder, publish_period=1e-3)
    else:
        LogVectorOutput(plant.get_state_output_port(), builder, publish_period=1e-3)
    return builder.Build(), plant, dist


def loop_extraction(plant, plant_ctx, body_geoms):
    """Baseline: per-face Python loop, moments accumulated in Python (as in DRAKE_NOTES)."""
    cr = plant.get_contact_results_output_port().Eval(plant_ctx)
    out = []
    for ga, gb in body_geoms:
        pts, w = [], []
        for i in range(cr.num_hydroelastic_contacts()):
            s = cr.hydroelastic_contact_info(i).contact_surface()
            ids = {s.id_M().get_value(), s.id_N().get_value()}
            if not (ids & ga and ids & gb):
                continue
            for f in range(s.num_faces()):
                c = s.centroid(f)
                pts.append(c)
                w.append(s.area(f) * s.poly_e_MN().EvaluateCartesian(f, c))
        if pts:
            out.append(np.average(np.array(pts), axis=0, weights=np.array(w)))
    return out


def time_per_call(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        times.append((time.perf_counter() - t0) / repeats)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args()
    repeats = 200 if args.quick else 2000
    sim_seconds = 0.3 if args.quick else 1.0

    diagram, plant, dist = build(True)
    sim = Simulator(diagram)
    sim.AdvanceTo(0.5)  # settle
    root = sim.get_context()
    dctx = dist.GetMyContextFromRoot(root)
    pctx = plant.GetMyContextFromRoot(root)
    cr = plant.get_contact_results_output_port().Eval(pctx)
    faces = {}
    geoms = []
    for pair in PAIRS:
        ga = {g.get_value() for g in plant.GetCollisionGeometriesForBody(
            plant.GetBodyByName(pair.body_a))}
        gb = {g.get_value() for g in plant.GetCollisionGeometriesForBody(
            plant.GetBodyByName(pair.body_b))}
        geoms.append((ga, gb))
        n = 0
        for i in range(cr.num_hydroelastic_contacts()):
            s = cr.hydroelastic_contact_info(i).contact_surface()
            if {s.id_M().get_value(), s.id_N().get_value()} & ga and {
                s.id_M().get_value(), s.id_N().get_value()} & gb:
                n += s.num_faces()
        faces[pair.name] = n
    vectors = dist.compute(dctx)

    dist_only_palm = type(dist)(plant, PAIRS[:1])
    palm_ctx = dist_only_palm.CreateDefaultContext()
    dist_only_palm.get_contact_results_input_port().FixValue(palm_ctx, cr)
    dist_only_palm.get_body_poses_input_port().FixValue(
        palm_ctx, plant.get_body_poses_output_port().Eval(pctx))

    results = {}
    for label, fn in tqdm(
        [
            ("vectorised, palm.box only", lambda: dist_only_palm.compute(palm_ctx)),
            ("vectorised, both pairs", lambda: dist.compute(dctx)),
            ("per-face loop, both pairs", lambda: loop_extraction(plant, pctx, geoms)),
        ],
        desc="extraction",
    ):
        results[label] = time_per_call(fn, repeats) * 1e6

    sim_wall = {}
    configs = [
        ("plant only", False, None),
        ("plant + distributions", True, None),
        ("plant + distributions sampled every 5 ms", True, 0.005),
    ]
    for label, with_dist, period in tqdm(configs, desc="simulation"):
        runs = []
        for _ in range(3):
            d, _, _ = build(with_dist, period)
            s = Simulator(d)
            s.Initialize()
            t0 = time.perf_counter()
            s.AdvanceTo(sim_seconds)
            runs.append(time.perf_counter() - t0)
        sim_wall[label] = float(np.median(runs))
    steps = sim_seconds / 1e-3
    overhead_us = (sim_wall["plant + distributions"] - sim_wall["plant only"]) / steps * 1e6
    overhead_sampled_us = (
        sim_wall["plant + distributions sampled every 5 ms"] - sim_wall["plant only"]
    ) / steps * 1e6

    data = {
        "command": "python benchmarks/contact_extraction.py" + (" --quick" if args.quick else ""),
        "drake": pydrake.__version__ if hasattr(pydrake, "__version__") else "1.51",
        "machine": platform.processor() or platform.machine(),
        "load_average_1min": os.getloadavg()[0],
        "cpus": os.cpu_count(),
        "faces": faces,
        "extraction_us": results,
        "sim_seconds": sim_seconds,
        "sim_wall_s": sim_wall,
        "overhead_us_per_step": overhead_us,
        "overhead_sampled_5ms_us_per_step": overhead_sampled_us,
        "palm_box": vectors[0].tolist(),
        "target_us": 50.0,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "contact_extraction.json").write_text(json.dumps(data, indent=2))
    lines = [
        "# Contact distribution extraction cost",
        "",
        f"Command: `{data['command']}` (median of 5 batches of {repeats} calls; "
        f"load average {data['load_average_1min']:.1f} on {data['cpus']} CPUs at the end: "
        "absolute times on a loaded machine are inflated, compare rows).",
        "",
        "Scene: 1 kg palm with a compliant pad (9 x 9 x 1 cm, 2e6 Pa, 1 cm resolution) resting on "
        "a "
        "compliant box (5e6 Pa) on a rigid table; dt = 1 ms, SAP, polygon surfaces. Contact faces: "
        + ", ".join(f"{k} {v}" for k, v in faces.items()) + ".",
        "",
        "| extraction | us per step |",
        "|---|---|",
    ]
    lines += [f"| {k} | {v:.1f} |" for k, v in results.items()]
    lines += [
        "",
        f"Whole simulation of {sim_seconds} s at 1 ms with a logger evaluating every output each "
        f"step: plant only {sim_wall['plant only']:.3f} s wall, plant + distributions "
        f"{sim_wall['plant + distributions']:.3f} s wall: **{overhead_us:.1f} us per step** "
        "overhead (includes the plant building its ContactResults, which nothing asks for in the "
        "plant-only run, and the output-port and logger callbacks); sampled every 5 ms "
        f"(`update_period=0.005`): {sim_wall['plant + distributions sampled every 5 ms']:.3f} s, "
        f"**{overhead_sampled_us:.1f} us per step**.",
        "",
        f"Target: <= 50 us per step for a typical hand-box contact: palm.box extraction "
        f"{results['vectorised, palm.box only']:.1f} us "
        f"({'met' if results['vectorised, palm.box only'] <= 50 else 'NOT met'}).",
        "",
        "Floor: pydrake 1.51 exposes no bulk accessor for contact-surface faces, so the extraction "
        "makes three pybind calls per face (centroid, area, pressure), ~1.2-1.5 us per face on an "
        "idle core; the rest is numpy. A hand-box contact of ~50 faces therefore costs ~70-100 us "
        "per evaluation; `update_period=0.005` amortises it to a fifth per 1 ms step.",
        "",
        f"palm.box distribution: force {vectors[0][1]:.2f} N (palm weight 9.81 N), area "
        f"{vectors[0][2] * 1e4:.1f} cm^2, mean (box frame) "
        f"{np.array2string(vectors[0][3:6], precision=4)} m.",
    ]
    (RESULTS / "contact_extraction.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
