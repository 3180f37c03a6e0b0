"""Where the sensed-state phase estimators err, and why the STARHMM and the ARHMM tie (issue #16).

Usage::

    python benchmarks/phase_sensing_errors.py [--quick] [--seed N] [--data DIR] [--splits N]
        [--window N] [--out DIR]

The cells of ``benchmarks/phase_sensing.py`` (split x sensor noise 1x / 3x, held-out
demonstrations) rebuilt with that script's own pieces: its data (``cached_demonstrations(30,
seed=0)`` unless ``--data``), its sensing (``SensorModel`` and ``sensed_sequence`` with the same
generator seeding), its model settings (``make_models``, with the persistence ridge its table
chose for the cell, read from its JSON), fitting, Hungarian matching and the
grid-searched threshold rule, so the accuracies are those of its table (checked against
``benchmarks/results/phase_sensing.json`` in the report). Per cell and estimator (threshold rule;
STARHMM and ARHMM, Viterbi and causal filter, labels matched to the true phases):

- the detection offset in steps of every held-out true transition (``detection_delays``:
  positive late, negative early), grouped by kind (count, mean, min, max, missed);
- the share of the per-step errors within ``--window`` steps of each kind of true transition;
- STARHMM vs ARHMM: steps where their matched labels disagree (Viterbi, filter); the median and
  5th percentile of the per-step emission log-likelihood gap between the best and the
  second-best phase; the median and maximum of ``|log p_STAR(z_t -> z_t+1) - log p_AR(...)|``
  along the STARHMM's Viterbi path. The models have no public per-step emission or transition
  log-likelihood method, so these read the private ``PhaseModelBase._terms`` (log start,
  log transitions and log emissions of one sequence, the terms ``predict`` and ``filter`` use);
- ``box_lift``'s change point between the STARHMM's learned both-hands and lifted levels
  (public ``c_``: the step after which the summed log-likelihood ratio of the two levels is
  best split; a single noisy spike or a dip after the rise does not move it, as it would move
  a first or last midpoint crossing), against the STARHMM's both -> lifted switch.

Ground truth only scores. Writes ``benchmarks/results/phase_sensing_errors.{md,json,png}``
(the figure: ``box_lift`` and the labels around the lift of one held-out demonstration at 3x).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import phase_sensing as ps  # noqa: E402  (this script's folder)
from tqdm import tqdm  # noqa: E402

from models.phase import SENSED_STATE_NAMES, detection_delays, load_demonstrations  # noqa: E402

RESULTS = ps.RESULTS
LIFT = SENSED_STATE_NAMES.index("box_lift")
SHORT = ("none", "left", "right", "both", "lifted")  # ps.PHASE_NAMES, shortened
BOTH, LIFTED = 3, 4
HMMS = ("STARHMM", "ARHMM")
ESTIMATORS = ("threshold rule", "STARHMM, Viterbi", "STARHMM, filter", "ARHMM, Viterbi",
              "ARHMM, filter")


def kind(a: int, b: int) -> str:
    return f"{SHORT[a]}->{SHORT[b]}"


def sensed_cell(demos: list, noise: float, seed: int) -> tuple[list, list]:
    """Sensed sequences and true phases of every demonstration, as ``ps.evaluate_split``."""
    sensors = ps.SensorModel(noise)
    sense_rng = np.random.default_rng([seed, int(round(10 * noise))])
    seqs = [ps.sensed_sequence(d, sensors, sense_rng) for d in demos]
    phases = [np.asarray(d["phase"], int)[ps.FIRST_SAMPLE:] for d in demos]
    return seqs, phases


def offsets_by_kind(truths: list, labels: list) -> dict:
    """Detection offsets (steps) per transition kind over held-out sequences."""
    out: dict[str, list[float]] = {}
    for z, e in zip(truths, labels, strict=True):
        ch = np.flatnonzero(np.diff(z)) + 1
        for t, d in zip(ch, detection_delays(z, e), strict=True):
            out.setdefault(kind(z[t - 1], z[t]), []).append(float(d))
    stats = {}
    for k in sorted(out, key=lambda k: [SHORT.index(p) for p in k.split("->")]):
        o = np.asarray(out[k])
        fin = o[np.isfinite(o)]
        stats[k] = {"offsets": [int(x) if np.isfinite(x) else None for x in o], "n": len(o),
                    "missed": int(len(o) - fin.size), **dict.fromkeys(("mean", "min", "max"))}
        if fin.size:
            stats[k].update(mean=float(fin.mean()), min=int(fin.min()), max=int(fin.max()))
    return stats


def error_shares(truths: list, labels: list, window: int) -> dict:
    """Errors attributed to the nearest true transition within ``window`` steps, by kind."""
    counts: dict[str, int] = {}
    n_err = 0
    for z, e in zip(truths, labels, strict=True):
        ch = np.flatnonzero(np.diff(z)) + 1
        for t in np.flatnonzero(z != e):
            n_err += 1
            k = int(np.argmin(np.abs(ch - t))) if ch.size else -1
            key = kind(z[ch[k] - 1], z[ch[k]]) if k >= 0 and abs(ch[k] - t) <= window \
                else "elsewhere"
            counts[key] = counts.get(key, 0) + 1
    return {"errors": n_err, "shares": {k: c / max(n_err, 1) for k, c in counts.items()}}


def model_terms(model, mapping: np.ndarray, test: list) -> dict:
    """Per-step emission gaps (best - second phase) and log transition matrices in true-phase
    order, via the private ``_terms`` (there is no public per-step API)."""
    inv = np.argsort(mapping)  # learned index of each true phase
    gaps, trans = [], []
    for s, a in test:
        _, log_trans, log_emit = model._terms(s, a, None)
        top = np.sort(log_emit[0], axis=1)
        gaps.append(top[:, -1] - top[:, -2])
        trans.append(log_trans[0][:, inv][:, :, inv])
    return {"gaps": np.concatenate(gaps), "log_trans": trans}


def transition_differences(star: list, ar: list, paths: list) -> dict:
    """|log p_STAR - log p_AR| of the transitions along ``paths`` (all steps, the switches)
    and over every entry both allow."""
    on, switch, every = [], [], []
    for ls, la, z in zip(star, ar, paths, strict=True):
        idx = (np.arange(len(z) - 1), z[:-1], z[1:])
        with np.errstate(invalid="ignore"):
            d = np.abs(ls[idx] - la[idx])
            every.append(np.abs(ls - la)[np.isfinite(ls) & np.isfinite(la)])
        on.append(d)
        switch.append(d[z[:-1] != z[1:]])

    def stats(x):
        x = np.concatenate(x)
        x = x[np.isfinite(x)]
        return {"median": float(np.median(x)), "max": float(x.max()), "n": int(x.size)}
    return {"path": stats(on), "switches": stats(switch), "allowed": stats(every)}


def lift_crossings(model, mapping: np.ndarray, test: list, truths: list, labels: list) -> dict:
    """Steps from the true lift to the estimate's last switch to lifted and to box_lift's own
    change point: the step after which the summed ``log N(box_lift; lifted level) - log
    N(box_lift; both-hands level)`` (the model's levels ``c_`` and variances) is largest, from
    the entry into both hands to the end of the lifted segment (with equal variances, the
    midpoint crossing that best separates the values below and above the midpoint)."""
    inv = np.argsort(mapping)
    k = inv[[BOTH, LIFTED]]
    levels, var = model.c_[k, LIFT], model.covariances_[k, LIFT, LIFT]
    cross, switch = [], []
    for (s, _), z, e in zip(test, truths, labels, strict=True):
        t0 = int(np.flatnonzero((z[1:] == LIFTED) & (z[:-1] == BOTH))[0]) + 1
        lo = int(np.flatnonzero(z[:t0] != BOTH)[-1] + 1)
        end = t0 + int(np.argmax(np.append(z[t0:] != LIFTED, True)))
        x = s[lo:end, LIFT, None]
        ll = -0.5 * ((x - levels) ** 2 / var + np.log(2 * np.pi * var))
        gain = np.cumsum((ll[:, 1] - ll[:, 0])[::-1])[::-1]  # sum from each step to the end
        cross.append(int(lo + np.argmax(gain) - t0))
        other = np.flatnonzero(e[:end] != LIFTED)  # the estimate stays lifted after this
        switch.append(int(other[-1] + 1 - t0) if other.size else -t0)
    same = sum(abs(c - w) <= 1 for c, w in zip(cross, switch, strict=True))
    return {"levels_both_lifted": levels.tolist(), "std_both_lifted": np.sqrt(var).tolist(),
            "midpoint": float(levels.mean()), "change_point": cross, "switch": switch,
            "n_within_1_step": int(same), "n": len(cross)}


def evaluate_cell(demos, train_idx, test_idx, noise, args, dynamics_reg: float = 0.0
                  ) -> tuple[dict, dict]:
    seqs, phases = sensed_cell(demos, noise, args.seed)
    train, test = [seqs[i] for i in train_idx], [seqs[i] for i in test_idx]
    z_train, z_test = [phases[i] for i in train_idx], [phases[i] for i in test_idx]
    true = np.concatenate(z_test)
    rule = ps.ThresholdPhaseRule().fit([s for s, _ in train], z_train)
    labels = {"threshold rule": [rule.predict(s) for s, _ in test]}
    fitted, cpu = {}, {}
    models = ps.make_models(args.quick, args.seed, len(train), dynamics_reg)
    for name in HMMS:
        t0 = time.process_time()
        model = models[name]().fit(train)
        cpu[name] = time.process_time() - t0
        vit = [model.predict(s, a) for s, a in test]
        causal = [np.argmax(model.filter(s, a), axis=1) for s, a in test]
        mapping = ps.match_phases(true, np.concatenate(vit), ps.N_PHASES, ps.N_PHASES)
        labels[f"{name}, Viterbi"] = [mapping[v] for v in vit]
        labels[f"{name}, filter"] = [mapping[c] for c in causal]
        fitted[name] = (model, mapping)
    out = {"fit_cpu_s": cpu, "test_demos": list(test_idx), "dynamics_reg": float(dynamics_reg),
           "estimators": {}}
    for name in ESTIMATORS:
        lab = labels[name]
        out["estimators"][name] = {
            "accuracy": float(np.mean(np.concatenate(lab) == true)),
            "offsets": offsets_by_kind(z_test, lab),
            **error_shares(z_test, lab, args.window)}
    out["disagreement"] = {
        k: int(np.sum(np.concatenate(labels[f"STARHMM, {k}"])
                      != np.concatenate(labels[f"ARHMM, {k}"]))) for k in ("Viterbi", "filter")}
    out["n_steps"] = int(len(true))
    terms = {n: model_terms(m, mp, test) for n, (m, mp) in fitted.items()}
    out["terms"] = {
        **{f"emission_gap_{n}": {"median": float(np.median(t["gaps"])), "min": float(
            t["gaps"].min()), "p5": float(np.percentile(t["gaps"], 5))} for n, t in terms.items()},
        "abs_log_trans_diff": transition_differences(
            terms["STARHMM"]["log_trans"], terms["ARHMM"]["log_trans"],
            labels["STARHMM, Viterbi"])}
    out["lift_crossing"] = lift_crossings(*fitted["STARHMM"], test, z_test,
                                          labels["STARHMM, Viterbi"])
    trace = {"states": test[0][0][:, LIFT], "true": z_test[0], "midpoint":
             out["lift_crossing"]["midpoint"], "labels": {n: labels[n][0] for n in ESTIMATORS},
             "change_point": out["lift_crossing"]["change_point"][0],
             "demo": int(test_idx[0])}
    return out, trace


def reference_results(path: Path) -> dict:
    """The cells of the phase_sensing table (its JSON's ``results``; empty if not run)."""
    return json.loads(path.read_text())["results"] if path.exists() else {}


def reference_accuracies(res: dict) -> dict:
    """Viterbi / filter accuracies of the phase_sensing table, per (cell, estimator)."""
    return {(cell, name): rows[name.split(",")[0]][
        "accuracy_filter" if name.endswith("filter") else "accuracy_viterbi"]
        for cell, rows in res.items() for name in ESTIMATORS if name.split(",")[0] in rows}


def reference_dynamics_reg(res: dict) -> dict:
    """The persistence ridge the phase_sensing table chose per cell (its ``STARHMM`` row)."""
    return {cell: float(rows["STARHMM"]["dynamics_reg"]) for cell, rows in res.items()
            if "dynamics_reg" in rows.get("STARHMM", {})}


def plot(trace: dict, key: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    z = trace["true"]
    t0 = int(np.flatnonzero((z[1:] == LIFTED) & (z[:-1] == BOTH))[0]) + 1
    lo, hi = max(0, t0 - 40), min(len(z), t0 + 40)
    steps = np.arange(lo, hi) - t0
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    ax = axes[0]
    ax.plot(steps, trace["states"][lo:hi], ".-", label="sensed box_lift")
    ax.axhline(trace["midpoint"], color="k", ls="--", lw=1,
               label="midpoint of the STARHMM's both / lifted levels")
    ax.axvline(0, color="grey", lw=1)
    ax.axvline(trace["change_point"], color="k", ls=":", lw=1, label="box_lift's change point")
    ax.set_ylabel("box_lift")
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"{key}, held-out demonstration {trace['demo']}: around the true lift")
    ax = axes[1]
    ax.step(steps, z[lo:hi], where="post", lw=4, alpha=0.3, label="true")
    for k, name in enumerate(("threshold rule", "STARHMM, Viterbi", "ARHMM, Viterbi")):
        ax.step(steps, trace["labels"][name][lo:hi] - 0.08 * (k + 1), where="post", label=name)
    ax.axvline(0, color="grey", lw=1)
    ax.set_yticks([BOTH, LIFTED], [SHORT[BOTH], SHORT[LIFTED]])
    ax.set_xlabel("steps from the true both -> lifted transition (10 ms; labels offset to be "
                  "seen)")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(s: dict) -> str:
    if s["mean"] is None:
        return f"missed {s['missed']}/{s['n']}"
    text = f"{s['mean']:+.1f} [{s['min']:+d}, {s['max']:+d}] (n {s['n']})"
    return text + (f", missed {s['missed']}" if s["missed"] else "")


def _span(values: list, fmt: str = ".0f") -> str:
    lo, hi = min(values), max(values)
    return f"{lo:{fmt}}" if f"{lo:{fmt}}" == f"{hi:{fmt}}" else f"{lo:{fmt}} to {hi:{fmt}}"


def findings(summary: dict) -> list[str]:
    cells, lk, w = summary["results"], kind(BOTH, LIFTED), summary["window_steps"]
    rows = [(n, r) for v in cells.values() for n, r in v["estimators"].items()]
    hmm = [r for n, r in rows if n != "threshold rule"]
    near = [100 * r["shares"].get(lk, 0.0) for r in hmm]
    hand = [abs(x) for r in hmm for k, s in r["offsets"].items() if k != lk
            for x in s["offsets"] if x is not None]
    lift = [x for r in hmm for x in r["offsets"][lk]["offsets"] if x is not None]
    star = [x for n, r in rows if n == "STARHMM, Viterbi" for x in r["offsets"][lk]["offsets"]]
    rule = [r for n, r in rows if n == "threshold rule"]
    rule_lift = [x for r in rule for x in r["offsets"][lk]["offsets"] if x is not None]
    worst_cell = min(cells, key=lambda c: cells[c]["estimators"]["threshold rule"]["accuracy"])
    worst = cells[worst_cell]["estimators"]["threshold rule"]
    dis = {k: sum(v["disagreement"][k] for v in cells.values()) for k in ("Viterbi", "filter")}
    gaps = [v["terms"][f"emission_gap_{n}"]["median"] for v in cells.values() for n in HMMS]
    dtr = {k: [v["terms"]["abs_log_trans_diff"][k]["median"] for v in cells.values()]
           for k in ("path", "switches", "allowed")}
    same = sum(v["lift_crossing"]["n_within_1_step"] for v in cells.values())
    hand_text = ("exactly at the true step" if max(hand, default=0) == 0
                 else f"at most {max(hand):.0f} steps off")
    return [
        f"{_span(near)} % of the HMM errors (per cell, Viterbi and filter) lie within {w} steps "
        f"of the both -> lifted transition; the HMMs detect the hand-contact transitions "
        f"{hand_text}.",
        f"The HMMs switch to lifted {_span(lift, '+.0f')} steps from the true lift (mean "
        f"{np.mean(lift):+.1f}); the STARHMM's Viterbi is late in "
        f"{sum(x is not None and x > 0 for x in star)} of {len(star)} held-out demonstrations.",
        f"The threshold rule switches to lifted {_span(rule_lift, '+.0f')} steps from the true "
        f"lift (mean {np.mean(rule_lift):+.1f}; {sum(x < 0 for x in rule_lift)} of "
        f"{len(rule_lift)} early, {sum(r['offsets'][lk]['missed'] for r in rule)} missed); in its "
        f"worst cell ({worst_cell}, {100 * worst['accuracy']:.1f} %) "
        f"{100 * worst['shares'].get('elsewhere', 0.0):.0f} % of its {worst['errors']} errors "
        f"are farther than {w} steps from any true transition.",
        f"STARHMM and ARHMM labels differ at {dis['Viterbi']} (Viterbi) and {dis['filter']} "
        f"(filter) of {sum(v['n_steps'] for v in cells.values())} held-out steps: the median "
        f"emission gap between the best and the second phase is {_span(gaps)} nats per step, "
        "the median |log transition probability difference| between the models "
        f"{_span(dtr['path'], '.2f')} nats along the decoded path, {_span(dtr['switches'], '.1f')}"
        f" at its switches and {_span(dtr['allowed'], '.1f')} over all allowed transitions.",
        f"The STARHMM's Viterbi switch to lifted is within 1 step of box_lift's own change point "
        f"between the learned both / lifted levels in {same} of "
        f"{sum(v['lift_crossing']['n'] for v in cells.values())} held-out demonstrations.",
    ]


def write_markdown(summary: dict, path: Path) -> None:
    cells = summary["results"]
    kinds = list(next(iter(cells.values()))["estimators"]["threshold rule"]["offsets"])
    w = summary["window_steps"]
    lines = ["# Where the sensed-state phase estimators err (issue #16)", "",
             f"Command: `{summary['command']}` (one core). Data: {summary['data']}; "
             f"{summary['n_test']} held-out demonstrations per cell; dt = 10 ms; "
             f"{summary['cpu_s']:.0f} CPU s in all. Cells, models and accuracies are those of "
             "`benchmarks/phase_sensing.py` (reference column: its JSON).", "", "Findings:", "",
             *[f"- {f}" for f in summary["findings"]], "",
             "Detection offset of each held-out true transition [steps; + late, - early]: "
             "mean [min, max] (count).", "",
             "| cell | estimator | accuracy | phase_sensing.json | " + " | ".join(kinds) + " |",
             "|---|---|---|---|" + "---|" * len(kinds)]
    for cell, v in cells.items():
        for name, r in v["estimators"].items():
            ref = r.get("reference_accuracy")
            ref = "n/a" if ref is None else f"{100 * ref:.2f} %" + (
                "" if r["matches_reference"] else " (differs)")
            lines.append(f"| {cell} | {name} | {100 * r['accuracy']:.2f} % | {ref} | "
                         + " | ".join(_fmt(r["offsets"][k]) for k in kinds) + " |")
    lines += ["", f"Share of the per-step errors within {w} steps of each kind of true "
              "transition (nearest one):", "",
              "| cell | estimator | errors | " + " | ".join(kinds) + " | elsewhere |",
              "|---|---|---|" + "---|" * (len(kinds) + 1)]
    for cell, v in cells.items():
        for name, r in v["estimators"].items():
            lines.append(f"| {cell} | {name} | {r['errors']} | " + " | ".join(
                f"{100 * r['shares'].get(k, 0.0):.0f} %" for k in [*kinds, "elsewhere"]) + " |")
    lines += ["", "STARHMM vs ARHMM: label disagreement, emission gap (best - second phase, "
              "nats per step), median |log transition probability difference| (nats) along "
              "the STARHMM's Viterbi path, at its switches and over all allowed transitions "
              "(max over them), and box_lift's change point vs the STARHMM's switch:", "",
              "| cell | steps | disagree Viterbi | disagree filter | gap STARHMM median / "
              "5th pct | gap ARHMM median / 5th pct | trans. diff. path / switches / allowed "
              "(max) | box_lift levels both / lifted (std) | change point = switch (+-1 step) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for cell, v in cells.items():
        t, c = v["terms"], v["lift_crossing"]
        gs, ga = t["emission_gap_STARHMM"], t["emission_gap_ARHMM"]
        d = t["abs_log_trans_diff"]
        lv, sd = c["levels_both_lifted"], c["std_both_lifted"]
        lines.append(
            f"| {cell} | {v['n_steps']} | {v['disagreement']['Viterbi']} | "
            f"{v['disagreement']['filter']} | {gs['median']:.0f} / {gs['p5']:.0f} | "
            f"{ga['median']:.0f} / {ga['p5']:.0f} | {d['path']['median']:.2f} / "
            f"{d['switches']['median']:.1f} / {d['allowed']['median']:.1f} "
            f"({d['allowed']['max']:.0f}) | {lv[0]:+.3f} / {lv[1]:+.3f} "
            f"({sd[0]:.3f} / {sd[1]:.3f}) | "
            f"{c['n_within_1_step']}/{c['n']} |")
    lines += ["", "![box_lift and the labels around the lift](phase_sensing_errors.png)", "",
              "## Details", "", "Per held-out demonstration, steps from the true lift: "
              "box_lift's change point, and the STARHMM's Viterbi switch to lifted.", "",
              "| cell | demonstrations | change point | switch |", "|---|---|---|---|"]
    for cell, v in cells.items():
        c = v["lift_crossing"]
        lines.append(f"| {cell} | {', '.join(map(str, v['test_demos']))} | "
                     f"{', '.join(f'{x:+d}' for x in c['change_point'])} | "
                     f"{', '.join(f'{x:+d}' for x in c['switch'])} |")
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="fewer EM iterations, one cell (hold out last 6, 3x noise)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data", type=Path, default=None, help="directory of demo .npz files")
    parser.add_argument("--splits", type=int, default=2, choices=(1, 2))
    parser.add_argument("--window", type=int, default=20,
                        help="steps around a true transition its errors are attributed to")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--reference", type=Path, default=RESULTS / "phase_sensing.json")
    args = parser.parse_args(argv)
    if args.data is None:
        from diagrams.bimanual import cached_demonstrations

        args.data = cached_demonstrations(30, seed=0)
    demos = load_demonstrations(args.data)
    n = len(demos)
    splits = [("hold out last 6", list(range(n - ps.N_TEST)), list(range(n - ps.N_TEST, n)))]
    if args.splits == 2 and not args.quick:
        splits.append(("hold out first 6", list(range(ps.N_TEST, n)), list(range(ps.N_TEST))))
    noises = ps.NOISE_SCALES[-1:] if args.quick else ps.NOISE_SCALES
    jobs = [(s, noise) for s in splits for noise in noises]
    table = reference_results(args.reference)
    ref, ridges = reference_accuracies(table), reference_dynamics_reg(table)
    results, trace, t_start = {}, None, time.process_time()
    for (label, tr, te), noise in tqdm(jobs, desc="splits x noise", unit="cell"):
        key = f"{label}, noise {noise:g}x"
        if key not in ridges:
            parser.error(f"{args.reference} has no persistence ridge for '{key}': run "
                         "benchmarks/phase_sensing.py (same --seed and --splits) first")
        results[key], cell_trace = evaluate_cell(demos, tr, te, noise, args, ridges[key])
        for name, r in results[key]["estimators"].items():
            r["reference_accuracy"] = ref.get((key, name))
            r["matches_reference"] = (r["reference_accuracy"] is not None
                                      and abs(r["accuracy"] - r["reference_accuracy"]) < 1e-12)
        if trace is None and noise == ps.NOISE_SCALES[-1]:
            trace = (key, cell_trace)
    args.out.mkdir(parents=True, exist_ok=True)
    plot(trace[1], trace[0], args.out / "phase_sensing_errors.png")
    summary = {
        "command": "python benchmarks/phase_sensing_errors.py" + (" --quick" if args.quick else "")
        + f" --seed {args.seed}" + (" --splits 1" if args.splits == 1 else ""),
        "data": ps._shown(Path(args.data)), "n_test": ps.N_TEST, "window_steps": args.window,
        "cpu_s": time.process_time() - t_start, "results": results}
    summary["findings"] = findings(summary)
    summary["headline"] = summary["findings"][0]
    (args.out / "phase_sensing_errors.json").write_text(json.dumps(summary, indent=2))
    write_markdown(summary, args.out / "phase_sensing_errors.md")
    print((args.out / "phase_sensing_errors.md").read_text())
    return summary


if __name__ == "__main__":
    main()
