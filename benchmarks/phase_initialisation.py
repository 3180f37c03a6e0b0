"""Phase-model initialisation benchmark: ``init="auto"`` (the default) vs each single kind.

Usage::

    python benchmarks/phase_initialisation.py [--quick] [--data DIR] [--no-station]

On the SYNTHETIC systems of :data:`models.phase.SYNTHETIC_SYSTEMS` (known phases: 2-4 phases,
1-3 D, state-triggered left-to-right transitions, different noise; several data draws each)
and on the station demonstrations (``--data DIR``, default: the first 18 of
``diagrams.bimanual.cached_demonstrations(30, seed=0)``, simulated on first use), it fits the
STARHMM with ``init="auto"`` and with each single kind of initialisation (same EM settings,
same seed), and scores the held-out Viterbi labels against the true phases (per-step accuracy
after the Hungarian matching). The rule-based baseline labels each held-out step by k-means on
the standardised states (fitted on the training states). It also reports how often each kind
wins inside ``init="auto"`` (``init_kind_``) and the per-kind training log-likelihoods.

Writes ``benchmarks/results/phase_initialisation.{json,md}``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.cluster.vq import kmeans2  # noqa: E402

from models.phase import (  # noqa: E402
    AUTO_KINDS,
    FIRST_SAMPLE,
    STARHMM,
    SYNTHETIC_SYSTEMS,
    demonstration_sequence,
    load_demonstrations,
    make_phase_system,
    match_phases,
    matched_accuracy,
    phase_model_params,
    sample_phase_system,
)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
BASELINE = "k-means on states (rule)"


def heldout_accuracy(pred: list, true: list, k: int) -> float:
    """Per-step accuracy after the Hungarian matching of the predicted to the true phases."""
    p, t = np.concatenate(pred), np.concatenate(true)
    return float(matched_accuracy(t, p, match_phases(t, p, k, k)))


def kmeans_rule(train: list, test: list, k: int, seed: int) -> list:
    """The rule-based baseline: k-means on the standardised training states, nearest centre."""
    x = np.vstack([s for s, *_ in train])
    mean, scale = x.mean(axis=0), x.std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        centres, _ = kmeans2((x - mean) / scale, k, minit="++", seed=seed)
    return [np.argmin((((((s - mean) / scale)[:, None] - centres[None]) ** 2)).sum(axis=2),
                      axis=1) for s, *_ in test]


def compare(train: list, test: list, phases: list, k: int, params: dict, seed: int) -> dict:
    """Fit auto and every single kind; held-out accuracy, training log-likelihood, time."""
    kinds = ["auto", *AUTO_KINDS] + (["contacts"] if params.get("contact_columns") else [])
    rows = {}
    for kind in kinds:
        t0 = time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # k-means' empty-cluster warnings
            model = STARHMM(k, **{**params, "init": kind}, random_state=seed).fit(train)
        pred = [model.predict(*q) for q in test]
        rows[kind] = {"accuracy": heldout_accuracy(pred, phases, k),
                      "train_loglik": model.log_likelihood_,
                      "cpu_s": time.process_time() - t0}
        if kind == "auto":
            rows[kind]["winner"] = model.init_kind_
            rows[kind]["per_kind_loglik"] = model.init_log_likelihoods_
    rows[BASELINE] = {"accuracy": heldout_accuracy(kmeans_rule(train, test, k, seed), phases, k)}
    return rows


def synthetic(quick: bool) -> list[dict]:
    draws = 1 if quick else 2
    params = {"n_restarts": 1, "max_iter": 40}
    out = []
    for name, spec in SYNTHETIC_SYSTEMS.items():
        k = spec[0]
        truth = make_phase_system(*spec)
        for draw in range(draws):
            rng = np.random.default_rng(1000 * spec[3] + draw)
            train, _ = sample_phase_system(truth, 8, 50 * k, rng)
            test, phases = sample_phase_system(truth, 4, 50 * k, rng)
            rows = compare(train, test, phases, k, params, seed=draw)
            out.append({"system": name, "draw": draw, "rows": rows})
            print(name, draw, {n: round(r["accuracy"], 3) for n, r in rows.items()},
                  rows["auto"]["winner"], flush=True)
    return out


def station(data: Path, quick: bool) -> dict:
    demos = load_demonstrations(data)
    n_train, n_test = (8, 4) if quick else (12, 6)
    demos = demos[: n_train + n_test]
    seqs = [demonstration_sequence(d) for d in demos]
    phases = [np.asarray(d["phase"], int)[FIRST_SAMPLE:] for d in demos[n_train:]]
    params = {**phase_model_params(), "n_restarts": 1, "max_iter": 60,
              "min_transition_count": max(2, n_train // 5)}
    rows = compare(seqs[:n_train], seqs[n_train:], phases, 5, params, seed=0)
    print("station", {n: round(r["accuracy"], 3) for n, r in rows.items()},
          rows["auto"]["winner"], flush=True)
    return {"data": str(data.relative_to(ROOT) if data.is_relative_to(ROOT) else data),
            "n_train": n_train, "n_test": n_test, "rows": rows}


def default_data() -> Path:
    """The 30 cached station demonstrations (the other phase benchmarks' data)."""
    from diagrams.bimanual import cached_demonstrations

    return cached_demonstrations(30, seed=0)


def likelihood_ranking(rows: dict, kinds: list[str]) -> str:
    """Whether the single kinds' training log-likelihood ranks their held-out accuracy first."""
    by_lik = max(kinds, key=lambda n: rows[n]["train_loglik"])
    by_acc = max(kinds, key=lambda n: rows[n]["accuracy"])
    if rows[by_acc]["accuracy"] > rows[by_lik]["accuracy"]:
        return (f"the training likelihood does not always rank held-out accuracy (here {by_lik}"
                f" has the highest likelihood and {100 * rows[by_lik]['accuracy']:.2f} % held"
                f" out, {by_acc} {100 * rows[by_acc]['accuracy']:.2f} %)")
    return (f"here the highest training likelihood ({by_lik}) is also the best held-out"
            " accuracy")


def write_markdown(summary: dict, path: Path) -> None:
    names = ["auto", *AUTO_KINDS]
    lines = [
        "# Phase-model initialisation: `init=\"auto\"` vs single kinds",
        "",
        f"Command: `{summary['command']}` (one core). Held-out per-step Viterbi accuracy after"
        " the Hungarian matching; every STARHMM fit has the same EM settings and seed"
        " (synthetic: `n_restarts=1, max_iter=40`, so `auto` runs each kind once and keeps the"
        " best training log-likelihood). Rule: k-means on the standardised states.",
        "",
        "## SYNTHETIC systems (known phases)",
        "",
        "| system | draw | " + " | ".join(names) + f" | {BASELINE} | auto's winner |",
        "|---|---|" + "---|" * (len(names) + 2),
    ]
    for case in summary["synthetic"]:
        r = case["rows"]
        lines.append(f"| {case['system']} | {case['draw']} | "
                     + " | ".join(f"{100 * r[n]['accuracy']:.1f} %" for n in names)
                     + f" | {100 * r[BASELINE]['accuracy']:.1f} % | {r['auto']['winner']} |")
    syn = summary["synthetic_summary"]
    lines += [
        "",
        "| | " + " | ".join(names) + f" | {BASELINE} |",
        "|---|" + "---|" * (len(names) + 1),
        "| mean accuracy | " + " | ".join(f"{100 * syn['mean_accuracy'][n]:.1f} %" for n in names)
        + f" | {100 * syn['mean_accuracy'][BASELINE]:.1f} % |",
        "| worst accuracy | " + " | ".join(f"{100 * syn['min_accuracy'][n]:.1f} %"
                                          for n in names)
        + f" | {100 * syn['min_accuracy'][BASELINE]:.1f} % |",
        "| runs >= 95 % | " + " | ".join(f"{syn['n_at_least_95'][n]}/{syn['n_cases']}"
                                        for n in names)
        + f" | {syn['n_at_least_95'][BASELINE]}/{syn['n_cases']} |",
        "| CPU s per fit (mean) | " + " | ".join(f"{syn['mean_cpu_s'][n]:.1f}" for n in names)
        + " | - |",
        "",
        "Wins inside `auto` (kind with the best training log-likelihood): "
        + ", ".join(f"{k} {v}" for k, v in syn["wins"].items()) + ".",
    ]
    st = summary.get("station")
    if st is not None:
        snames = [n for n in st["rows"] if n != BASELINE]
        r = st["rows"]
        lines += [
            "",
            f"## Station demonstrations ({st['data']}: {st['n_train']} train +"
            f" {st['n_test']} held-out)",
            "",
            "`phase_model_params()` (5 phases, flags as level columns, contact columns given, so"
            " `auto` also tries `contacts`), `n_restarts=1, max_iter=60`.",
            "",
            "| init | held-out accuracy | training log-lik | CPU s |",
            "|---|---|---|---|",
        ]
        for n in snames:
            lines.append(f"| {n} | {100 * r[n]['accuracy']:.2f} % | {r[n]['train_loglik']:.0f} |"
                         f" {r[n]['cpu_s']:.1f} |")
        lines.append(f"| {BASELINE} | {100 * r[BASELINE]['accuracy']:.2f} % | - | - |")
        per_kind = ", ".join(f"{k} {v:.0f}" for k, v in r["auto"]["per_kind_loglik"].items())
        lines += ["", f"`auto` chose **{r['auto']['winner']}** (its runs' training"
                  f" log-likelihoods: {per_kind}). The single-kind rows draw their random"
                  " initialisations from `random_state` itself, `auto` from a stream spawned"
                  " per kind, so a stochastic kind (k-means, random) can land elsewhere in the"
                  f" two; {likelihood_ranking(r, [n for n in snames if n != 'auto'])}."]
    else:
        lines += ["", "Station demonstrations: not run (`--no-station`)."]
    path.write_text("\n".join(lines) + "\n")


def summarise(cases: list[dict]) -> dict:
    names = ["auto", *AUTO_KINDS, BASELINE]
    acc = {n: [c["rows"][n]["accuracy"] for c in cases] for n in names}
    wins = {k: 0 for k in AUTO_KINDS}
    for c in cases:
        wins[c["rows"]["auto"]["winner"]] += 1
    return {"n_cases": len(cases), "wins": wins,
            "mean_accuracy": {n: float(np.mean(v)) for n, v in acc.items()},
            "min_accuracy": {n: float(np.min(v)) for n, v in acc.items()},
            "n_at_least_95": {n: int(np.sum(np.array(v) >= 0.95)) for n, v in acc.items()},
            "mean_cpu_s": {n: float(np.mean([c["rows"][n]["cpu_s"] for c in cases]))
                           for n in names[:-1]}}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one data draw, fewer demos")
    parser.add_argument("--data", type=Path, default=None, help="folder of demonstration .npz")
    parser.add_argument("--no-station", action="store_true", help="synthetic systems only")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    cases = synthetic(args.quick)
    data = None if args.no_station else (args.data or default_data())
    summary = {
        "command": "python benchmarks/phase_initialisation.py"
        + (" --quick" if args.quick else "") + (" --no-station" if args.no_station else "")
        + (f" --data {args.data}" if args.data else ""),
        "synthetic": cases, "synthetic_summary": summarise(cases),
        "station": station(data, args.quick) if data is not None else None,
    }
    summary["wall_s"] = time.perf_counter() - t0
    syn = summary["synthetic_summary"]
    summary["headline"] = (
        f"init=auto: mean held-out accuracy {100 * syn['mean_accuracy']['auto']:.1f} % on "
        f"{syn['n_cases']} synthetic runs (k-means init {100 * syn['mean_accuracy']['kmeans']:.1f}"
        f" %, worst {100 * syn['min_accuracy']['auto']:.1f} % vs "
        f"{100 * syn['min_accuracy']['kmeans']:.1f} %)")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "phase_initialisation.json").write_text(json.dumps(summary, indent=2))
    write_markdown(summary, args.out / "phase_initialisation.md")
    print((args.out / "phase_initialisation.md").read_text())
    return summary


if __name__ == "__main__":
    main()
