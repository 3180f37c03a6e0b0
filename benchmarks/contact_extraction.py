"""Cost of extracting contact distributions per simulation step (``systems.contact``).

Scene (built here, independent of the station): a 1 kg palm with a compliant rubber pad
(0.09 x 0.09 x 0.01 m, modulus 2e6 Pa, resolution 1 cm, as ``sdf/hand.sdf``) on a vertical prismatic
joint rests on a compliant box (0.2 x 0.3 x 0.15 m, 5e6 Pa, resolution min(size)/2, as
``sdf/objects.py``), which rests on a rigid table. Pairs: ``palm.box`` (the "typical hand-box
contact") and ``box.table``. Measured side by side in one run:

- ``ContactDistributions.compute`` (all pairs, no cache) on its two paths, called in a loop on one
  context: bulk (Drake's ``ContactResultsToLcmSystem`` message decoded by one compiled pass, the
  default of ``add_contact_distributions``) and face by face (pybind calls on ``ContactResults``);
- the means alone with a plain per-face Python loop (the baseline);
- ``compute`` timed inside a running simulation, where a logger reads every output each 1 ms step:
  each call then also builds Drake's message (its input is not cached) and runs with caches cooled
  by the plant's step;
- the whole simulation with and without the system, in interleaved chunks.

Usage: ``python benchmarks/contact_extraction.py [--quick] [--output-dir DIR]``; writes
``contact_extraction.{md,json}`` to ``benchmarks/results`` (or ``DIR``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: no spinning BLAS threads

import argparse
import json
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

from systems.contact import (
    ContactPair,
    add_contact_distributions,
    message_surface_rows,
    pool_surface_rows,
)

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


def build(mode: str, update_period: float | None = None):
    """mode: "none" (plant only), "bulk" or "faces" (ContactDistributions path), "measure"
    (all four measurement systems, unconnected to loggers)."""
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
    systems = {}
    if mode == "measure":
        for bulk in (True, False):
            for pairs in (PAIRS[:1], PAIRS):
                d = add_contact_distributions(builder, plant, pairs, bulk=bulk,
                                              name=f"dist_{bulk}_{len(pairs)}")
                systems[(bulk, len(pairs))] = d
    elif mode in ("bulk", "faces"):
        d = add_contact_distributions(builder, plant, PAIRS, update_period, bulk=mode == "bulk")
        for k in range(len(PAIRS)):
            LogVectorOutput(d.get_output_port(k), builder, publish_period=1e-3)
    else:
        LogVectorOutput(plant.get_state_output_port(), builder, publish_period=1e-3)
    return builder.Build(), plant, systems


def loop_extraction(plant, plant_ctx, body_geoms):
    """Baseline: per-face Python loop, moments accumulated in Python."""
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


def time_per_call(fn, repeats: int) -> tuple[float, float]:
    """Median over 5 batches of (wall, process CPU) seconds per call."""
    fn()
    wall, cpu = [], []
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(repeats):
            fn()
        wall.append((time.perf_counter() - t0) / repeats)
        cpu.append((time.process_time() - c0) / repeats)
    return float(np.median(wall)), float(np.median(cpu))


CHUNK_SECONDS = 0.2
SIM_CONFIGS = [
    ("plant only", "none", None),
    ("plant + distributions (bulk), every 1 ms step", "bulk", None),
    ("plant + distributions (face by face), every 1 ms step", "faces", None),
    ("plant + distributions (bulk) sampled every 10 ms (the station's control period)", "bulk",
     0.01),
]


def in_simulation_cost(sim_seconds: float) -> dict[str, float]:
    """Process CPU time of each ``compute`` call while a simulation runs (us, median and mean).

    The bulk system of ``build("bulk")`` is timed at every evaluation by its output logger: the
    LCM input is then recomputed by Drake (the message of the new step), and caches hold the
    plant step's data, not this system's.
    """
    diagram, _, _ = build("bulk")
    dist = diagram.GetSubsystemByName("contact_distributions")
    compute = dist.compute
    times: list[float] = []

    def timed(context):
        c0 = time.process_time()
        out = compute(context)
        times.append(time.process_time() - c0)
        return out

    dist.compute = timed  # instrument this instance only (_calc_all calls self.compute)
    sim = Simulator(diagram)
    sim.AdvanceTo(0.3)  # settle; compile
    times.clear()
    sim.AdvanceTo(0.3 + sim_seconds)
    us = np.array(times) * 1e6
    return {"calls": len(us), "median_us": float(np.median(us)), "mean_us": float(us.mean())}


def interleaved_simulation(sim_seconds: float) -> dict[str, float]:
    """Median process CPU seconds per ``CHUNK_SECONDS`` chunk for each of ``SIM_CONFIGS``.

    The configurations advance in turn, chunk by chunk, so that a change of machine load affects
    them alike.
    """
    sims = {}
    for label, mode, period in SIM_CONFIGS:
        d, _, _ = build(mode, period)
        sims[label] = Simulator(d)
        sims[label].AdvanceTo(0.3)
    chunks: dict[str, list[float]] = {label: [] for label in sims}
    n_chunks = max(3, int(round(5 * sim_seconds / CHUNK_SECONDS)))
    for _ in tqdm(range(n_chunks), desc="simulation chunks"):
        for label, sim in sims.items():
            t = sim.get_context().get_time()
            c0 = time.process_time()
            sim.AdvanceTo(t + CHUNK_SECONDS)
            chunks[label].append(time.process_time() - c0)
    return {label: float(np.median(v)) for label, v in chunks.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    args = parser.parse_args()
    out = args.output_dir
    repeats = 200 if args.quick else 2000
    sim_seconds = 0.3 if args.quick else 1.0

    diagram, plant, systems = build("measure")
    sim = Simulator(diagram)
    sim.AdvanceTo(0.5)  # settle
    root = sim.get_context()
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
            ids = {cr.hydroelastic_contact_info(i).contact_surface().id_M().get_value(),
                   cr.hydroelastic_contact_info(i).contact_surface().id_N().get_value()}
            if ids & ga and ids & gb:
                n += cr.hydroelastic_contact_info(i).contact_surface().num_faces()
        faces[pair.name] = n
    ctxs = {key: d.GetMyContextFromRoot(root) for key, d in systems.items()}
    vectors = systems[(True, 2)].compute(ctxs[(True, 2)])
    agree = float(np.max(np.abs(vectors - systems[(False, 2)].compute(ctxs[(False, 2)]))[:, 3:]))

    cases = [
        ("bulk (LCM message + compiled decoder), palm.box only", (True, 1)),
        ("bulk (LCM message + compiled decoder), both pairs", (True, 2)),
        ("face by face (pybind), palm.box only", (False, 1)),
        ("face by face (pybind), both pairs", (False, 2)),
    ]
    results, results_cpu = {}, {}
    for label, key in tqdm(cases, desc="extraction"):
        d, c = systems[key], ctxs[key]
        wall, cpu = time_per_call(lambda d=d, c=c: d.compute(c), repeats)
        results[label], results_cpu[label] = wall * 1e6, cpu * 1e6
    wall, cpu = time_per_call(lambda: loop_extraction(plant, pctx, geoms), repeats)
    label = "plain per-face loop, means only (Python baseline), both pairs"
    results[label], results_cpu[label] = wall * 1e6, cpu * 1e6

    # where one bulk evaluation of palm.box goes (same context, inputs cached)
    d, c = systems[(True, 1)], ctxs[(True, 1)]
    msg = d.get_contact_results_lcm_input_port().EvalAbstract(c)
    buf = d._serializer.Serialize(msg)
    b = np.frombuffer(buf, np.uint8)
    rows, masks, active, _ = message_surface_rows(b, *d._decode_tables)
    X_WF = d._frames(c, active)
    stages = {
        "serialise the message (C++)": lambda: d._serializer.Serialize(msg),
        "decode and reduce the wanted surfaces (compiled, one call)":
            lambda: message_surface_rows(np.frombuffer(buf, np.uint8), *d._decode_tables),
        "pose of the box frame (SceneGraph query)": lambda: d._frames(c, active),
        "pool per pair, box frame (compiled, one call)":
            lambda: pool_surface_rows(rows, masks, X_WF),
    }
    breakdown = {}
    for label, fn in stages.items():
        breakdown[label] = time_per_call(fn, repeats)[1] * 1e6
    palm_key = "bulk (LCM message + compiled decoder), palm.box only"
    breakdown["rest: input evaluations, Python glue"] = (
        results_cpu[palm_key] - sum(breakdown.values())
    )

    in_sim = in_simulation_cost(sim_seconds)
    sim_cpu = interleaved_simulation(sim_seconds)
    steps_per_chunk = CHUNK_SECONDS / 1e-3
    overhead = {k: (v - sim_cpu["plant only"]) / steps_per_chunk * 1e6 for k, v in sim_cpu.items()
                if k != "plant only"}

    data = {
        "command": "python benchmarks/contact_extraction.py" + (" --quick" if args.quick else ""),
        "drake": getattr(pydrake, "__version__", "1.51"),
        "machine": platform.processor() or platform.machine(),
        "load_average_1min": os.getloadavg()[0],
        "cpus": os.cpu_count(),
        "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "faces": faces,
        "extraction_us": results,
        "extraction_cpu_us": results_cpu,
        "bulk_vs_faces_max_abs_diff_mean_cov": agree,
        "in_simulation_compute": in_sim,
        "chunk_seconds": CHUNK_SECONDS,
        "sim_cpu_s_per_chunk": sim_cpu,
        "overhead_us_per_step": overhead,
        "palm_box": vectors[0].tolist(),
        "bulk_palm_box_breakdown_cpu_us": breakdown,
        "target_us": 50.0,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "contact_extraction.json").write_text(json.dumps(data, indent=2))
    met = results_cpu[palm_key] <= 50
    lines = [
        "# Contact distribution extraction cost",
        "",
        f"Command: `{data['command']}` (median of 5 batches of {repeats} calls; load average "
        f"{data['load_average_1min']:.1f} on {data['cpus']} CPUs at the end, "
        f"OPENBLAS_NUM_THREADS={data['openblas_threads']}: on a loaded machine wall times are "
        "inflated; CPU time and the ratios between rows are the robust numbers).",
        "",
        "Scene: 1 kg palm with a compliant pad (9 x 9 x 1 cm, 2e6 Pa, 1 cm resolution) resting on "
        "a compliant box (5e6 Pa) on a rigid table; dt = 1 ms, SAP, polygon surfaces. Contact "
        "faces: " + ", ".join(f"{k} {v}" for k, v in faces.items()) + ".",
        "",
        "| extraction (one evaluation, all outputs) | wall us | CPU us |",
        "|---|---|---|",
    ]
    lines += [f"| {k} | {v:.1f} | {results_cpu[k]:.1f} |" for k, v in results.items()]
    lines += [
        "",
        f"Target: <= 50 us per step for a typical hand-box contact ({faces['palm.box']} faces): "
        f"one bulk extraction costs {results_cpu[palm_key]:.1f} us CPU "
        f"({'met' if met else 'NOT met'} on this machine at this load); inside a simulation "
        f"that evaluates it every 1 ms step {in_sim['median_us']:.1f} us (median), which at the "
        "station's 10 ms control period (where its consumers sample it) is "
        f"{in_sim['median_us'] / 10:.1f} us per 1 ms step.",
        "",
        f"Bulk and face-by-face paths agree to {agree:.1e} (means and covariances).",
        "",
        "## Details",
        "",
        "### Where one bulk evaluation of palm.box goes (CPU us, same run)",
        "",
        "| stage | CPU us |",
        "|---|---|",
    ]
    lines += [f"| {k} | {v:.1f} |" for k, v in breakdown.items()]
    lines += [
        "",
        "### Inside a running simulation",
        "",
        f"{in_sim['calls']} evaluations, one per 1 ms step, both pairs: each `compute` then also "
        "makes Drake build the contact-results message of the new step and reads the box pose "
        "of the new state, with caches that hold the plant's step: "
        f"median {in_sim['median_us']:.1f} us CPU, mean {in_sim['mean_us']:.1f} us per "
        "evaluation.",
        "",
        f"Whole simulation, interleaved chunks of {CHUNK_SECONDS} s at 1 ms (process CPU time, "
        "median over chunks; overhead over the plant alone, per 1 ms step; includes the plant "
        "building ContactResults, which nothing requests in the plant-only run, and the logger):",
        "",
        "| configuration | CPU s per chunk | overhead us per step |",
        "|---|---|---|",
        f"| plant only | {sim_cpu['plant only']:.3f} | - |",
    ]
    lines += [f"| {k} | {sim_cpu[k]:.3f} | {v:.0f} |" for k, v in overhead.items()]
    lines += [
        "",
        "### Check",
        "",
        f"palm.box distribution: force {vectors[0][1]:.2f} N (palm weight 9.81 N), area "
        f"{vectors[0][2] * 1e4:.1f} cm^2, mean (box frame) "
        f"{np.array2string(vectors[0][3:6], precision=4)} m (box top face at z = 0.075).",
    ]
    (out / "contact_extraction.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
