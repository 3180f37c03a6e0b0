"""Phase estimation benchmark: STARHMM vs the plain ARHMM vs hmmlearn's GaussianHMM.

Usage::

    python benchmarks/phase_estimation.py [--quick] [--data DIR | --station] [--seed N]

Without ``--data`` it runs on SYNTHETIC stand-in demonstrations (kinematic simulation of
``models/phase/_demonstration_data.py``); with ``--data DIR`` it loads the station's
``*.npz`` demonstrations, with ``--station`` the 30 cached station demonstrations
(``diagrams.bimanual.cached_demonstrations(30, seed=0)``, simulated on first use). Every
model gets the same states (16 numbers per step, see ``models.phase.STATE_NAMES``) and the
same number of phases (5). Ground-truth phases are used only to score: per-step accuracy
after Hungarian matching (Viterbi and causal filter), transition detection delay of the causal
filter, held-out log-likelihood, fit time (one core: ``OPENBLAS_NUM_THREADS=1``), the final
phase reached by rolling the learned model with the demonstrated actions, and the
``PhaseEstimator`` update time.

Writes ``benchmarks/results/phase_estimation.{md,json,png}`` (synthetic) or
``benchmarks/results/phase_estimation_station.{md,json,png}`` (``--data`` or ``--station``).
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
from tqdm import tqdm  # noqa: E402

from models.phase import (  # noqa: E402
    ARHMM,
    FIRST_SAMPLE,
    PHASE_NAMES,
    STARHMM,
    STATE_NAMES,
    demonstration_sequence,
    detection_delays,
    load_demonstrations,
    make_synthetic_demonstrations,
    match_phases,
    matched_accuracy,
    phase_model_params,
)

RESULTS = Path(__file__).resolve().parent / "results"
ROOT = RESULTS.parent.parent
N_PHASES = 5
N_SAMPLES = 3  # model rollouts per held-out demonstration


def make_models(quick: bool, seed: int, n_train: int) -> dict[str, object]:
    """The compared models (same data, same number of phases, same hyper-parameters)."""
    restarts = 1 if quick else 3
    # pruning: a move is kept if the training Viterbi paths make it >= n_train / 5 times (on a
    # 24 + 6 validation split of the station demonstrations: 3 -> 93 %, 6 -> 100 % of rollouts
    # reach the demonstrated final phase, accuracy 99.4 % either way)
    run = dict(n_restarts=restarts, max_iter=60, tol=1e-6, reg=1e-6, random_state=seed,
               min_transition_count=max(2, n_train // 5))
    star = phase_model_params()
    # the plain ARHMM: the same emission model, state-independent transitions
    plain = {k: v for k, v in star.items() if k not in ("transition_actions", "feature_map")}

    def kmeans(params: dict) -> dict:
        return {**{k: v for k, v in params.items() if k != "contact_columns"}, "init": "kmeans"}

    return {
        "STARHMM": STARHMM(N_PHASES, **star, **run),
        "STARHMM (flags not level columns)": STARHMM(
            N_PHASES, **{**star, "level_columns": None, "level_variance": None}, **run),
        "STARHMM (k-means init)": STARHMM(N_PHASES, **kmeans(star), **run),
        "ARHMM": ARHMM(N_PHASES, **plain, **run),
        "ARHMM (k-means init)": ARHMM(N_PHASES, **kmeans(plain), **run),
        "GaussianHMM": "hmmlearn",
    }


def fit_gaussian_hmm(train: list, seed: int):
    from hmmlearn.hmm import GaussianHMM

    x = np.vstack([s for s, _ in train])
    model = GaussianHMM(N_PHASES, covariance_type="full", n_iter=100, tol=1e-3,
                        random_state=seed, min_covar=1e-4)
    return model.fit(x, lengths=[len(s) for s, _ in train])


def causal_gaussian_hmm(model, states: np.ndarray) -> np.ndarray:
    """hmmlearn's forward pass (log space), arg-max per step: the causal estimate."""
    from hmmlearn import _hmmc

    log_frame = model._compute_log_likelihood(states)
    _, fwd = _hmmc.forward_log(model.startprob_, model.transmat_, log_frame)
    return np.argmax(fwd, axis=1)


def evaluate(name, model, test, phases, dt, rng) -> dict:
    """Score one fitted model on the held-out demonstrations."""
    true = np.concatenate(phases)
    if name == "GaussianHMM":
        viterbi = [model.predict(s) for s, _ in test]
        causal = [causal_gaussian_hmm(model, s) for s, _ in test]
        log_lik = [model.score(s) for s, _ in test]
    else:
        viterbi = [model.predict(s, a) for s, a in test]
        causal = [np.argmax(model.filter(s, a), axis=1) for s, a in test]
        log_lik = [model.score(s, a) for s, a in test]
    mapping = match_phases(true, np.concatenate(viterbi), N_PHASES, N_PHASES)
    per_demo = [detection_delays(z, mapping[c]) for z, c in zip(phases, causal, strict=True)]
    delays = np.concatenate(per_demo)
    finite = delays[np.isfinite(delays)]
    missed = []  # (true phase, run length in steps) of every transition never detected
    for z, d in zip(phases, per_demo, strict=True):
        starts = np.flatnonzero(np.diff(z)) + 1
        ends = np.append(starts[1:], len(z))
        missed += [(int(z[a]), int(b - a)) for a, b, x in zip(starts, ends, d, strict=True)
                   if not np.isfinite(x)]
    out = {
        "missed_transitions": missed,
        "accuracy_viterbi": matched_accuracy(true, np.concatenate(viterbi), mapping),
        "accuracy_filter": matched_accuracy(true, np.concatenate(causal), mapping),
        "n_transitions": int(len(delays)),
        "n_missed": int(np.sum(~np.isfinite(delays))),
        "delay_max_ms": float(finite.max() * dt * 1e3) if finite.size else float("inf"),
        "delay_median_ms": float(np.median(finite) * dt * 1e3) if finite.size else float("inf"),
        "within_50ms": float(np.mean(delays * dt <= 0.050 + 1e-12)),
        "heldout_loglik_per_step": float(np.sum(log_lik) / sum(len(s) for s, _ in test)),
        "mapping": mapping.tolist(),
    }
    if name != "GaussianHMM":
        hits, same_order = [], []
        for (s, a), z in zip(test, phases, strict=True):
            for _ in range(N_SAMPLES):
                try:
                    with np.errstate(all="ignore"):
                        _, sampled, _ = model.sample(s[0], None, a, len(s), rng)
                except ValueError:  # the rolled state diverged: counts as a failure
                    hits.append(False)
                    same_order.append(False)
                    continue
                hits.append(mapping[sampled[-1]] == z[-1])
                same_order.append(np.array_equal(_runs(mapping[sampled]), _runs(z)))
        out["sample_final_phase_match"] = float(np.mean(hits))
        out["sample_same_phase_order"] = float(np.mean(same_order))
    return out


def _runs(labels: np.ndarray) -> np.ndarray:
    """The sequence of distinct consecutive labels, e.g. [0, 0, 1, 1, 3] -> [0, 1, 3]."""
    labels = np.asarray(labels)
    return labels[np.r_[True, labels[1:] != labels[:-1]]]


def time_estimator_update(model, test, period: float, n: int = 2000) -> dict:
    """Median wall time of one PhaseEstimator discrete update (inputs refreshed each call)."""
    from systems.phase import PhaseEstimator

    est = PhaseEstimator(model, period)
    ctx = est.CreateDefaultContext()
    s, a = test[0]
    times = []
    for t in range(min(n, len(s))):
        est.GetInputPort("state").FixValue(ctx, s[t])
        est.GetInputPort("action").FixValue(ctx, a[t])
        t0 = time.perf_counter()
        values = est.EvalUniquePeriodicDiscreteUpdate(ctx)
        times.append(time.perf_counter() - t0)
        ctx.SetDiscreteState(0, values.get_vector(0).value())
    us = np.array(times[10:]) * 1e6
    return {"median_us": float(np.median(us)), "p90_us": float(np.percentile(us, 90))}


def diagram_accuracy(model, test, phases, period: float) -> dict:
    """Run the PhaseEstimator in a Diagram fed by TrajectorySources; score most_likely."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from systems.phase import PhaseEstimator

    s, a = test[0]
    times = period * np.arange(len(s))
    builder = DiagramBuilder()
    est = builder.AddSystem(PhaseEstimator(model, period))
    for port, values in (("state", s), ("action", a)):
        traj = PiecewisePolynomial.FirstOrderHold(times, values.T)
        src = builder.AddSystem(TrajectorySource(traj))
        src.set_name(f"{port}_source")
        builder.Connect(src.get_output_port(), est.GetInputPort(port))
    logger = LogVectorOutput(est.GetOutputPort("phase.most_likely"), builder, period)
    logger.set_name("phase_logger")
    diagram = builder.Build()
    sim = Simulator(diagram)
    t0 = time.perf_counter()
    sim.AdvanceTo(times[-1] + 0.5 * period)
    wall = time.perf_counter() - t0
    log = logger.FindLog(sim.get_context())
    # a periodic publish at t_k sees the state before the update at t_k: sample k+1 holds row k
    most = log.data()[0, 1 : len(s) + 1].astype(int)
    filt = np.argmax(model.filter(s, a), axis=1)
    n = min(len(most), len(filt))
    true = phases[0][:n]
    mapping = match_phases(true, filt[:n], N_PHASES, N_PHASES)
    return {"agrees_with_offline_filter": float(np.mean(most[:n] == filt[:n])),
            "accuracy": matched_accuracy(true, most[:n], mapping),
            "sim_wall_s_per_sim_s": float(wall / times[-1])}


def plot(results, demo_states, demo_phase, viterbi, causal, ghmm, dt, path):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), gridspec_kw={"height_ratios": [2, 1.2]})
    t = dt * np.arange(len(demo_phase))
    ax = axes[0]
    ax.step(t, demo_phase, where="post", lw=3, alpha=0.35, label="true (contacts)")
    ax.step(t, viterbi + 0.06, where="post", label="STARHMM Viterbi")
    ax.step(t, causal - 0.06, where="post", label="STARHMM causal filter")
    ax.step(t, ghmm + 0.12, where="post", label="GaussianHMM Viterbi", alpha=0.7)
    ax.set_yticks(range(N_PHASES), PHASE_NAMES)
    ax.set_xlabel("time [s]")
    ax.set_title("held-out demonstration: phases (learned labels matched to true)")
    ax.legend(loc="lower right", fontsize=8)
    ax = axes[1]
    names = list(results)
    acc = [results[n]["accuracy_viterbi"] * 100 for n in names]
    filt = [results[n]["accuracy_filter"] * 100 for n in names]
    x = np.arange(len(names))
    ax.bar(x - 0.2, acc, 0.4, label="Viterbi")
    ax.bar(x + 0.2, filt, 0.4, label="causal filter")
    ax.set_xticks(x, names, fontsize=8)
    ax.set_ylabel("per-step accuracy [%]")
    ax.set_ylim(min(min(acc), min(filt)) - 5, 100.5)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _shown(path: Path) -> str:
    """A path as written into the results: relative to the repository when inside it."""
    path = path.resolve()
    return path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else str(path)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small data, one restart")
    parser.add_argument("--data", type=Path, default=None, help="directory of demo .npz files")
    parser.add_argument("--station", action="store_true",
                        help="the 30 cached station demonstrations (cached_demonstrations(30))")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.station:
        if args.data is not None:
            parser.error("--station and --data are exclusive")
        from diagrams.bimanual import cached_demonstrations

        args.data = cached_demonstrations(30, seed=0)
    rng = np.random.default_rng(args.seed)
    if args.data is None:
        n_train, n_test, n_steps = (8, 4, 1200) if args.quick else (30, 10, 2000)
        demos = make_synthetic_demonstrations(n_train + n_test, n_steps, 0.005, rng)
        source = (f"SYNTHETIC kinematic stand-in ({n_train} train + {n_test} held-out, "
                  f"{n_steps} steps at 200 Hz)")
    else:
        demos = load_demonstrations(args.data)
        n_test = max(1, len(demos) // 4)
        n_train = len(demos) - n_test
        source = f"{_shown(Path(args.data))} ({n_train} train + {n_test} held-out)"
    dt = float(np.median(np.diff(demos[0]["t"])))
    seqs = [demonstration_sequence(d) for d in demos]
    train, test = seqs[:n_train], seqs[n_train:]
    test_phases = [np.asarray(d["phase"], int)[FIRST_SAMPLE:] for d in demos[n_train:]]
    models, results, fitted = make_models(args.quick, args.seed, n_train), {}, {}
    for name, model in tqdm(models.items(), desc="fitting", unit="model"):
        t0, c0 = time.perf_counter(), time.process_time()
        if name == "GaussianHMM":
            model = fit_gaussian_hmm(train, args.seed)
            n_iter = int(model.monitor_.iter)
        else:
            model.fit(train)
            n_iter = int(model.n_iter_)
        fit_s, fit_cpu_s = time.perf_counter() - t0, time.process_time() - c0
        fitted[name] = model
        results[name] = {"fit_s": fit_s, "fit_cpu_s": fit_cpu_s, "n_iter_kept_run": n_iter,
                         **evaluate(name, model, test, test_phases, dt, rng)}
    star = fitted["STARHMM"]
    single = make_models(True, args.seed, n_train)["STARHMM"]
    t0, c0 = time.perf_counter(), time.process_time()
    single.fit(train)
    em_single_s, em_single_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    update = time_estimator_update(star, test, dt)
    in_diagram = diagram_accuracy(star, test, test_phases, dt)
    s0, a0 = test[0]
    mapping = np.array(results["STARHMM"]["mapping"])
    ghmm_map = np.array(results["GaussianHMM"]["mapping"])
    args.out.mkdir(parents=True, exist_ok=True)
    name = "phase_estimation" if args.data is None else "phase_estimation_station"
    plot(results, s0, test_phases[0], mapping[star.predict(s0, a0)],
         mapping[np.argmax(star.filter(s0, a0), axis=1)],
         ghmm_map[fitted["GaussianHMM"].predict(s0)], dt, args.out / f"{name}.png")
    summary = {
        "command": "python benchmarks/phase_estimation.py" + (" --quick" if args.quick else "")
        + (" --station" if args.station else "" if args.data is None
           else f" --data {_shown(Path(args.data))}"),
        "data": source, "synthetic": args.data is None, "dt_s": dt, "n_phases": N_PHASES,
        "n_train": n_train, "n_test": n_test, "state_size": int(seqs[0][0].shape[1]),
        "steps_per_demo": int(np.mean([len(s) for s, _ in seqs])),
        "models": results, "em_single_run_s": em_single_s, "em_single_run_cpu_s": em_single_cpu_s,
        "em_single_run_iters": single.n_iter_,
        "starhmm_transition_mask": star.transition_mask_.astype(int).tolist(),
        "estimator_update": update, "estimator_in_diagram": in_diagram,
    }
    write_markdown(summary, args.out / f"{name}.md", f"{name}.png")
    (args.out / f"{name}.json").write_text(json.dumps(summary, indent=2))
    print((args.out / f"{name}.md").read_text())
    return summary


def write_markdown(summary: dict, path: Path, figure: str) -> None:
    lines = [
        "# Phase estimation: STARHMM vs ARHMM vs GaussianHMM ("
        + ("SYNTHETIC stand-in)" if summary["synthetic"] else "station demonstrations)"),
        "",
        f"Command: `{summary['command']}` (one core, `OPENBLAS_NUM_THREADS=1`).",
        f"Data: {summary['data']}; dt = {summary['dt_s'] * 1e3:.1f} ms;"
        f" {summary['n_phases']} phases; ground truth only scores. Same"
        f" {summary.get('state_size', len(STATE_NAMES))}-number states for every model.",
        "",
        "| model | fit CPU [s] (wall) | acc. Viterbi | acc. filter | max delay [ms] |"
        " median delay [ms] | <= 50 ms | held-out log-lik / step | final phase by `sample` |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in summary["models"].items():
        sample = r.get("sample_final_phase_match")
        lines.append(
            f"| {name} | {r['fit_cpu_s']:.1f} ({r['fit_s']:.1f}) | "
            f"{100 * r['accuracy_viterbi']:.2f} % | "
            f"{100 * r['accuracy_filter']:.2f} % | {r['delay_max_ms']:.0f} | "
            f"{r['delay_median_ms']:.0f} | {100 * r['within_50ms']:.0f} % "
            f"({r['n_transitions'] - r['n_missed']}/{r['n_transitions']} detected) | "
            f"{r['heldout_loglik_per_step']:.2f} | "
            + ("n/a" if sample is None else
               f"{100 * sample:.0f} % (order {100 * r['sample_same_phase_order']:.0f} %)")
            + " |"
        )
    up, dg = summary["estimator_update"], summary["estimator_in_diagram"]
    models = summary["models"]
    star, ar, gauss = (models[n]["accuracy_viterbi"] for n in ("STARHMM", "ARHMM", "GaussianHMM"))
    missed = models["STARHMM"]["missed_transitions"]
    lines += [
        "",
        f"- STARHMM minus GaussianHMM: {100 * (star - gauss):+.1f} points (Viterbi); minus the"
        f" plain ARHMM: {100 * (star - ar):+.1f} points. Transitions the STARHMM's causal filter"
        " never detected (true phase entered, steps it lasted): "
        + (", ".join(f"{PHASE_NAMES[p]} for {n}" for p, n in missed) if missed else "none")
        + ".",
        "",
        "- Accuracy: per-step, learned phases matched to true ones by the Hungarian assignment on"
        " the held-out Viterbi labels; the filter column is the causal forward filter's arg-max.",
        "- Delay: steps from a true transition until the causal arg-max shows the new phase"
        " (negative: switched early); ARHMM/STARHMM log-likelihoods are conditional densities"
        " p(s_1.. | s_0, a), GaussianHMM's is p(s_0..): not directly comparable.",
        "- `sample`: rolling the learned model from each held-out start state with the"
        f" demonstrated actions ({N_SAMPLES} rollouts each); fraction reaching the demonstrated"
        " final phase (and, in brackets, passing through the same phase sequence).",
        "",
        f"![phases]({figure})",
        "",
        "## Details",
        "",
        f"- EM, one run (no restarts) on {summary['n_train']} demos x {summary['steps_per_demo']}"
        f" steps x {summary['n_phases']} phases: {summary['em_single_run_cpu_s']:.1f} s CPU"
        f" ({summary['em_single_run_s']:.1f} s wall on the shared machine;"
        f" {summary['em_single_run_iters']} iterations). The table's fit times include"
        " all restarts; CPU time is the one-core cost (the machine is shared, wall time"
        " includes waiting).",
        f"- `PhaseEstimator` update (Drake `EvalUniquePeriodicDiscreteUpdate`): median"
        f" {up['median_us']:.0f} us, p90 {up['p90_us']:.0f} us.",
        f"- `PhaseEstimator` in a Diagram (TrajectorySources of a held-out demo): most likely phase"
        f" = offline filter on {100 * dg['agrees_with_offline_filter']:.1f} % of steps, accuracy"
        f" {100 * dg['accuracy']:.1f} %, {dg['sim_wall_s_per_sim_s']:.2f} wall s per simulated s.",
    ]
    if summary["synthetic"]:
        lines.insert(2, "**SYNTHETIC data** (kinematic stand-in, not the Drake station).")
        lines.insert(3, "")
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
