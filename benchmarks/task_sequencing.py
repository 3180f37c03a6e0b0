"""Bimanual task sequencing end to end: learn the task system, run both tasks in the closed loop.

1. Demonstrations: ``diagrams.bimanual.cached_demonstrations(n, seed=0)`` (simulated on the
   first use, then read from the cache; the simulation is not part of the learning time).
2. Learning: ``models.sequencing.learn_task_bundle`` on them (phase model, phase names,
   primitive library, one NPDP policy per task), in this process with one BLAS/OpenMP thread;
   timed by process CPU time and wall time. Target: <= 60 CPU s for 30 demonstrations.
3. Evaluation: the trials of ``diagrams.bimanual.evaluate`` (``evaluation_configs``: half the
   boxes on the left of the table centre, half on the right) of ``"lift"`` and ``"push-left"``,
   each one closed-loop Drake simulation (``run_trial``: phase estimator -> NPDP sequencer ->
   DMP source -> station). Per task: successes, the first hand against the box's side, the
   primitive sequences, where the box ended, trial time, the phase estimator's agreement with
   the ground-truth phase in the loop and the real-time factor.
4. Speed: the first ``--speed-trials`` boxes of each task again, one after the other in this
   process with nothing else of the benchmark running: the closed loop's real-time factor
   (simulated s / wall s of ``AdvanceTo``, target >= 1.2x) and its CPU real-time factor
   (simulated s / CPU s of this process, which other processes on the machine do not change).

``--state sensed`` learns and plans on the sensed state instead of the phase state
(``models.sequencing.STATE_SPACES``: sensor models with noise, bias and bandwidth, phases named
from the learned tactile-area and lift levels, no contact threshold in the loop) and writes
``task_sequencing_sensed.*``.

The thesis' results (section 5.5.2) are the reference: lift 20/20 with the first hand on the
box's side 10/10 and 9/10, push-left 20/20.

Usage: ``python benchmarks/task_sequencing.py [--trials 20] [--seed 0] [--demonstrations 30]
[--output-dir DIR] [--quick]``; writes ``task_sequencing{_quick}.{json,md,png}`` to
``benchmarks/results`` (or ``DIR``). ``--quick``: 2 trials per task, 16 demonstrations.
"""

from __future__ import annotations

import os

# before numpy: the learning runs on one core
os.environ["OPENBLAS_NUM_THREADS"] = "1"
os.environ["OMP_NUM_THREADS"] = "1"
os.environ["MKL_NUM_THREADS"] = "1"

import argparse
import json
import sys
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np
from tqdm import tqdm

from diagrams.bimanual import (
    cached_demonstrations,
    evaluate,
    evaluation_configs,
    load_demonstration_arrays,
    run_trial,
)
from diagrams.executors import add_executor_arguments, describe_executor, executor_from_args
from models.sequencing import TaskBundle, learn_task_bundle

RESULTS = Path(__file__).resolve().parent / "results"
TITLE = "# Bimanual task sequencing (end to end)"
TASKS = ("lift", "push-left")
LEARNING_TARGET_S = 60.0  # CPU s for 30 demonstrations
RTF_TARGET = 1.2
#: the thesis' results (section 5.5.2)
THESIS = {"lift": {"successes": "20/20", "first_hand": "10/10 + 9/10"},
          "push-left": {"successes": "20/20"}}


def policy_comparison(bundle: TaskBundle, demos: Path, executor=None) -> dict:
    """Policies planned on simulated transitions against those planned on the phase model.

    :func:`diagrams.bimanual.compare_with_simulation`: every applicable primitive is simulated
    from every prototype (reached by replaying its primitive sequence in the station), and each
    task is planned again on those transitions. Returns flat ``key: value`` entries for the
    report: the share of prototypes where both policies choose the same primitive, the greedy
    sequences from the start states under each, and the cost of either sampler.
    """
    from diagrams.bimanual import Demonstration, compare_with_simulation
    from models.sequencing import training_sequences

    loaded = [Demonstration.load(f) for f in sorted(Path(demos).glob("*.npz"))]
    # the bundle's own first states: its state, with its training sensor noise
    sequences = training_sequences([d.arrays for d in loaded], bundle.state, bundle.noise_scale,
                                   int(bundle.settings["random_state"]))
    first = np.array([states[0] for states, _ in sequences])
    res = compare_with_simulation(bundle, [d.meta for d in loaded], first, executor=executor)
    out = {"prototypes": res["prototypes"], "simulated (prototype, primitive) pairs":
           res["pairs"], "simulation sampler": f"{res['simulated_s']:.0f} s simulated in "
           f"{res['wall_s']:.0f} s wall", "model sampler": f"{res['model_sampling_s']:.1f} CPU s"}
    for task, r in res["tasks"].items():
        out[f"{task}: same primitive at"] = f"{100 * r['agreement']:.0f} % of prototypes"
        out[f"{task}: model sequences"] = r["model_sequences"]
        out[f"{task}: simulation sequences"] = r["simulation_sequences"]
    return out


# --------------------------------------------------------------------------- measurements
def learn(directory: Path, random_state: int = 0, state: str = "phase"
          ) -> tuple[TaskBundle, dict]:
    """The bundle learned on ``state`` from the demonstrations in ``directory`` and what
    learning cost."""
    wall = time.perf_counter()
    arrays = load_demonstration_arrays(directory)
    load_wall = time.perf_counter() - wall
    wall, cpu = time.perf_counter(), time.process_time()
    bundle = learn_task_bundle(arrays, random_state=random_state, progress=True, state=state)
    cost = {"cpu_s": time.process_time() - cpu, "wall_s": time.perf_counter() - wall,
            "load_wall_s": load_wall, "n_demonstrations": len(arrays),
            "random_state": int(random_state), "state": state}
    return bundle, cost


def run_trials(bundle: TaskBundle, task: str, trials: int, seed: int,
               executor=None) -> list[dict]:
    """The records of ``evaluate``'s trials of ``task``; a trial that raises is a failure.

    Serially in this process by default (each trial's real-time factor then has the core to
    itself); with ``executor`` (``--workers`` / ``--scheduler``) the trials run as its work
    units (:func:`diagrams.bimanual.evaluate`) and a trial that fails twice stops the run.
    """
    configs = evaluation_configs(task, trials, seed)
    done = None
    if executor is not None:
        done = iter(evaluate(bundle, task, trials, seed, executor=executor))
    records = []
    bar = tqdm(configs, desc=f"{task} trials", disable=done is not None)
    for k, config in enumerate(bar):
        side = "left" if config.box_y > 0 else "right"
        try:
            result = next(done) if done is not None else run_trial(bundle, config)
            rec = result.record()
            text = result.summary()
        except Exception as exc:  # a crashed trial is a failed trial, the others still run
            rec = {"task": task, "primitives": [], "success": False,
                   "error": f"{type(exc).__name__}: {exc}"}
            text = f"{task}: box at y = {config.box_y:+.3f} m -> ERROR\n" + traceback.format_exc()
        rec.update(trial=k, side=side, config={"box_y": config.box_y, "box_x": config.box_x,
                                               "box_yaw_deg": config.box_yaw_deg})
        if "box_final" in rec:
            rec["closer_to_centre"] = abs(rec["box_final"][1]) < abs(rec["box_start"][1])
        records.append(rec)
        if not rec["success"]:
            tqdm.write(f"FAILED trial {k}: {text}")
        bar.set_postfix(ok=f"{sum(r['success'] for r in records)}/{len(records)}")
    return records


def summarise(records: list[dict]) -> dict:
    """Per-task figures of a list of trial records (one task)."""
    ran = [r for r in records if "box_final" in r]
    out: dict = {"trials": len(records), "successes": int(sum(r["success"] for r in records)),
                 "failed_trials": [r["trial"] for r in records if not r["success"]],
                 "errors": [r["trial"] for r in records if "error" in r]}
    sides = {}
    for side in ("left", "right"):
        sel = [r for r in ran if r["side"] == side]
        hands = Counter(r["first_hand"] for r in sel)
        sides[side] = {"trials": len([r for r in records if r["side"] == side]),
                       "first_hand": dict(hands), "matched": int(hands.get(side, 0))}
    out["first_hand_by_side"] = sides
    seqs = Counter(" -> ".join(r["primitives"]) for r in records)
    out["sequences"] = [{"sequence": s, "count": c} for s, c in seqs.most_common()]
    if not ran:
        return out
    y0 = np.array([r["box_start"][1] for r in ran])
    y1 = np.array([r["box_final"][1] for r in ran])
    times = np.array([r["trial_time"] for r in ran])
    agree = np.array([r["phase_agreement"] for r in ran])
    rtf = np.array([r["real_time_factor"] for r in ran])
    cpu_rtf = np.array([r.get("cpu_real_time_factor", np.nan) for r in ran])
    out.update(
        final_y={"mean": float(y1.mean()), "min": float(y1.min()), "max": float(y1.max())},
        displacement_y={"mean": float((y1 - y0).mean()), "min": float((y1 - y0).min()),
                        "max": float((y1 - y0).max())},
        closer_to_centre=int(sum(r["closer_to_centre"] for r in ran)),
        finished=int(sum(bool(r.get("finished")) for r in ran)),
        lift={"mean": float(np.mean([r["lift"] for r in ran])),
              "max_height_max": float(np.max([r["max_height"] for r in ran]))},
        trial_time={"mean": float(times.mean()), "min": float(times.min()),
                    "max": float(times.max())},
        phase_agreement={"mean": float(agree.mean()), "min": float(agree.min())},
        real_time_factor={"median": float(np.median(rtf)), "min": float(rtf.min())},
        cpu_real_time_factor={"median": float(np.median(cpu_rtf))},
    )
    return out


def speed(bundle: TaskBundle, trials: int, seed: int) -> dict:
    """Serial closed-loop real-time factors of the first ``trials`` boxes of each task."""
    out = {}
    for task in TASKS:
        configs = evaluation_configs(task, max(trials, 1), seed)
        runs = [run_trial(bundle, c).meta for c in tqdm(configs, desc=f"{task} speed")]
        wall = [m["real_time_factor"] for m in runs]
        cpu = [m["cpu_real_time_factor"] for m in runs]
        out[task] = {"trials": len(runs), "wall": wall, "cpu": cpu,
                     "wall_median": float(np.median(wall)), "cpu_median": float(np.median(cpu))}
    return out


# --------------------------------------------------------------------------- report
def _cm(v: float) -> str:
    return f"{100 * v:+.1f}"


def _trials(n: int) -> str:
    return f"{n} trial" + ("" if n == 1 else "s")


def _side_text(s: dict) -> str:
    """``matched/trials`` for the left and the right boxes."""
    return f"{s['left']['matched']}/{s['left']['trials']} + {s['right']['matched']}/" \
           f"{s['right']['trials']}"


def _task_lines(task: str, s: dict) -> list[str]:
    lines = [f"### {task}", "",
             f"- Successes: {s['successes']}/{s['trials']}"
             + (f"; **FAILED trials: {', '.join(map(str, s['failed_trials']))}**"
                if s["failed_trials"] else "")
             + (f" (raised an error: {', '.join(map(str, s['errors']))})"
                if s["errors"] else "") + "."]
    if "finished" in s:
        lines.append(f"- The sequencer chose a task primitive and it finished in {s['finished']}/"
                     f"{s['trials']} trials"
                     + (" (the others ran to the time limit)." if s["finished"] < s["trials"]
                        else "."))
    for side in ("left", "right"):
        d = s["first_hand_by_side"][side]
        hands = ", ".join(f"{h} {n}" for h, n in sorted(d["first_hand"].items())) or "-"
        lines.append(f"- Box on the {side} ({_trials(d['trials'])}): first hand {hands}; "
                     f"{d['matched']} on the box's side.")
    lines.append("- Primitive sequences: " + "; ".join(
        f"`{q['sequence'] or '(none)'}` x {q['count']}" for q in s["sequences"]) + ".")
    if "final_y" not in s:
        return lines + [""]
    fy, dy = s["final_y"], s["displacement_y"]
    text = (f"- Final box y: mean {_cm(fy['mean'])} cm, range {_cm(fy['min'])} to "
            f"{_cm(fy['max'])} cm; moved by {_cm(dy['mean'])} cm on average (range "
            f"{_cm(dy['min'])} to {_cm(dy['max'])} cm)")
    if task == "lift":
        text += (f"; {s['closer_to_centre']}/{s['trials']} ended closer to the table centre "
                 f"than they started; final lift {100 * s['lift']['mean']:.1f} cm on average")
    else:
        text += f"; highest lift of any trial {100 * s['lift']['max_height_max']:.1f} cm"
    tt, pa, rt = s["trial_time"], s["phase_agreement"], s["real_time_factor"]
    lines += [text + ".",
              f"- Trial time (simulated): mean {tt['mean']:.1f} s, range {tt['min']:.1f}-"
              f"{tt['max']:.1f} s.",
              f"- Phase estimator in the loop, agreement with the ground-truth phase: mean "
              f"{100 * pa['mean']:.1f} %, min {100 * pa['min']:.1f} %.",
              f"- Closed-loop real-time factor while the evaluation ran (simulated s / wall s; "
              f"the trials share the machine): median {rt['median']:.2f}x, min "
              f"{rt['min']:.2f}x; CPU real-time factor median "
              f"{s.get('cpu_real_time_factor', {}).get('median', float('nan')):.2f}x "
              "(the serial measurement is in the table above).", ""]
    return lines


def write_report(data: dict, path: Path, figure: str) -> str:
    """The markdown report of one run."""
    s, cost = data["summary"], data["summary"]["learning"]
    tasks = s["tasks"]
    n = cost["n_demonstrations"]
    if n == 30:
        verdict = "met" if cost["cpu_s"] <= LEARNING_TARGET_S else "NOT met"
    else:
        verdict = "the target is for 30"
    load = data["load_average"]
    state = cost.get("state", "phase")
    title = TITLE if state == "phase" else (
        "# Bimanual task sequencing on the sensed state (end to end)")
    lines = [title, "",
             f"Command: `{data['command']}` ({data['wall_seconds']:.0f} s wall; 1-minute load "
             f"average {load[0]:.1f} at the start and {load[1]:.1f} at the end, on "
             f"{data['cpus']} cores: wall times and real-time factors are slowed by other "
             "processes). Demonstrations: "
             f"{n} scripted runs (`cached_demonstrations({n}, seed=0)`, `{data['demonstrations']}`"
             f"); evaluation boxes: `evaluation_configs(task, {data['trials_per_task']}, "
             f"seed={data['seed']})`, half left of the centre, half right."
             + ("" if state == "phase" else
                " Learned and planned on the sensed state (22 numbers from sensor models with "
                "noise, bias and bandwidth at their datasheet figures; no column computed with a "
                "contact threshold; phases named from the learned tactile-area and lift levels); "
                "in the loop a `SensedPhaseState` feeds the estimator and the sequencer, seeded "
                "per trial."), "",
             "| | thesis (5.5.2) | this run |", "|---|---|---|"]
    if "lift" in tasks:
        t = tasks["lift"]
        lines += [f"| lift: successes | {THESIS['lift']['successes']} | "
                  f"{t['successes']}/{t['trials']} |",
                  f"| lift: first hand on the box's side (left boxes + right boxes) | "
                  f"{THESIS['lift']['first_hand']} | {_side_text(t['first_hand_by_side'])} |"]
    if "push-left" in tasks:
        t = tasks["push-left"]
        lines.append(f"| push-left: successes | {THESIS['push-left']['successes']} | "
                     f"{t['successes']}/{t['trials']} |")
    fast = s.get("speed")
    lines += [f"| learning ({n} demonstrations, one core) | - (target <= "
              f"{LEARNING_TARGET_S:.0f} CPU s for 30) | {cost['cpu_s']:.1f} CPU s, "
              f"{cost['wall_s']:.1f} s wall ({verdict}) |"]
    if fast:
        worst = min(v["wall_median"] for v in fast.values())
        lines.append(f"| closed loop, median real-time factor (serial, {fast['lift']['trials']} "
                     f"trials per task) | - (target >= {RTF_TARGET}x) | "
                     + ", ".join(f"{k} {v['wall_median']:.2f}x (CPU {v['cpu_median']:.2f}x)"
                                 for k, v in fast.items())
                     + f" ({'met' if worst >= RTF_TARGET else 'NOT met'}) |")
    lines += ["", "Success: lift, the box at least 5 cm up over the last 0.5 s and held by both "
              "hands off the table at the end; push-left, the box at least 8 cm to the left "
              "(+y) and never more than 2 cm up. The first hand is the first to touch the box "
              "(ground-truth contacts). Learning times are process CPU time of "
              "`learn_task_bundle` (phase model EM, library, both policies); loading the "
              "demonstrations took "
              f"{cost['load_wall_s']:.1f} s wall.", "",
              "## Per task", ""]
    for task, summary in tasks.items():
        lines += _task_lines(task, summary)
    comp = s.get("policy_comparison")
    lines.append("Policies planned on simulated transitions against the model's: "
                 + ("not measured." if comp is None else
                    "; ".join(f"{k}: {v}" for k, v in comp.items()) + "."))
    lines += ["", f"![box start y against final y]({figure})", "", "## Details", "",
              "### Every trial", "",
              "| task | trial | box start y (cm) | final y (cm) | lift (cm) | first hand | "
              "sequence | time (s) | phase agreement (%) | RTF | result |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in data["trials"]:
        if "box_final" not in r:
            lines.append(f"| {r['task']} | {r['trial']} | {_cm(r['config']['box_y'])} | - | - |"
                         f" - | - | - | - | - | **ERROR** {r['error']} |")
            continue
        lines.append(
            f"| {r['task']} | {r['trial']} | {_cm(r['box_start'][1])} | "
            f"{_cm(r['box_final'][1])} | {100 * r['lift']:.1f} | {r['first_hand']} | "
            f"{' -> '.join(r['primitives'])} | {r['trial_time']:.1f} | "
            f"{100 * r['phase_agreement']:.1f} | {r['real_time_factor']:.2f} | "
            f"{'ok' if r['success'] else '**FAILED**'} |")
    lines += ["", "### The learned bundle", "", "```", data["bundle"], "```"]
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    return text


def plot(records: list[dict], path: Path) -> None:
    """Box start y against final y per trial, one panel per task; failures marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(TASKS), figsize=(5 * len(TASKS), 4.2), squeeze=False)
    for ax, task in zip(axes[0], TASKS, strict=True):
        sel = [r for r in records if r["task"] == task and "box_final" in r]
        lim = np.array([-25.0, 25.0])  # cm
        ax.plot(lim, lim, color="0.6", lw=0.8, label="final = start")
        if task == "push-left":
            ax.plot(lim, lim + 8.0, color="0.6", lw=0.8, ls="--", label="start + 8 cm (success)")
        ax.axhline(0.0, color="0.8", lw=0.8)
        ax.axvline(0.0, color="0.8", lw=0.8)
        for ok, style in ((True, dict(marker="o", color="tab:blue", label="success")),
                          (False, dict(marker="x", color="tab:red", s=60, label="FAILED"))):
            pts = np.array([[r["box_start"][1], r["box_final"][1]] for r in sel
                            if r["success"] == ok]).reshape(-1, 2)
            if len(pts):
                ax.scatter(100 * pts[:, 0], 100 * pts[:, 1], **style)
        ok = sum(r["success"] for r in records if r["task"] == task)
        n = sum(r["task"] == task for r in records)
        ax.set_title(f"{task}: {ok}/{n} successes")
        ax.set_xlabel("box start y (cm, left is +)")
        ax.set_ylabel("box final y (cm)")
        ax.set_xlim(-15, 15)
        top = max([15.0] + [100 * r["box_final"][1] + 3 for r in sel])
        bottom = min([-15.0] + [100 * r["box_final"][1] - 3 for r in sel])
        ax.set_ylim(bottom, top)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# --------------------------------------------------------------------------- main
def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=None,
                        help="trials per task, half on each side (default 20; 2 with --quick)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the evaluation boxes")
    parser.add_argument("--demonstrations", type=int, default=None,
                        help="demonstrations learned from (default 30; 16 with --quick)")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    parser.add_argument("--compare-simulation", action="store_true",
                        help="also plan on transitions simulated in the station (slow)")
    parser.add_argument("--speed-trials", type=int, default=3,
                        help="trials per task timed serially for the real-time factor (0: none)")
    parser.add_argument("--quick", action="store_true",
                        help="2 trials per task, 16 demonstrations; writes task_sequencing_quick.*")
    parser.add_argument("--state", choices=["phase", "sensed"], default="phase",
                        help="the state learned and planned on (sensed: task_sequencing_sensed.*)")
    add_executor_arguments(parser, default_workers=0)
    args = parser.parse_args()
    trials = args.trials if args.trials is not None else (2 if args.quick else 20)
    n_demos = args.demonstrations if args.demonstrations is not None else (
        16 if args.quick else 30)
    command = "python benchmarks/task_sequencing.py" + (" --quick" if args.quick else "") + (
        f" --state {args.state}" if args.state != "phase" else "") + (
        " --compare-simulation" if args.compare_simulation else "")
    for flag, value, default in (("--trials", args.trials, None), ("--seed", args.seed, 0),
                                 ("--demonstrations", args.demonstrations, None)):
        if value is not None and value != default:
            command += f" {flag} {value}"
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    stem = ("task_sequencing" + ("_sensed" if args.state == "sensed" else "")
            + ("_quick" if args.quick else ""))
    start, load0 = time.perf_counter(), os.getloadavg()[0]

    with executor_from_args(args) as executor:
        parallel = None if describe_executor(executor) == "serial" else executor
        demos = cached_demonstrations(n_demos, seed=0, executor=parallel)
        bundle, cost = learn(demos, state=args.state)
        print(bundle.describe())
        print(f"learning: {cost['cpu_s']:.1f} CPU s, {cost['wall_s']:.1f} s wall "
              f"({cost['n_demonstrations']} demonstrations)")
        records = []
        for task in TASKS:
            records += run_trials(bundle, task, trials, args.seed, executor=parallel)
        fast = speed(bundle, args.speed_trials, args.seed) if args.speed_trials else None
        summary = {"learning": cost, "speed": fast,
                   "tasks": {t: summarise([r for r in records if r["task"] == t])
                             for t in TASKS},
                   "policy_comparison": (policy_comparison(bundle, demos, executor=parallel)
                                         if args.compare_simulation else None)}
    data = {"command": command, "trials": records, "summary": summary,
            "trials_per_task": trials, "seed": args.seed, "demonstrations": demos.name,
            "bundle": bundle.describe(), "thesis": THESIS,
            "wall_seconds": time.perf_counter() - start, "cpus": os.cpu_count(),
            "load_average": [load0, os.getloadavg()[0]]}
    (out / f"{stem}.json").write_text(json.dumps(data, indent=1))
    plot(records, out / f"{stem}.png")
    print(write_report(data, out / f"{stem}.md", f"{stem}.png"))
    for task in TASKS:
        t = summary["tasks"][task]
        print(f"{task}: {t['successes']}/{t['trials']} successes"
              + (f"; FAILED trials {t['failed_trials']}" if t["failed_trials"] else ""))
    print(f"written to {out}/{stem}.{{json,md,png}}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
