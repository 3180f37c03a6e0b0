"""Phase estimation from what the robot senses: threshold rule vs GaussianHMM vs ARHMM vs STARHMM.

Usage::

    python benchmarks/phase_sensing.py [--quick] [--seed N] [--data DIR] [--splits N]
        [--no-in-loop | --in-loop-only] [--in-loop-seeds S ...]

The project's phase state holds contact flags computed with the thresholds that define the
ground-truth phases (a circular benchmark). Here every model sees the SENSED state of
``models.phase._sensing`` instead (wrist F/T, palm tactile array, box tracker, joint encoders,
vibration channel; datasheet noise, bias and bandwidth, ``noise_scale`` 1x and 3x): no column is
computed from the contact thresholds or the phases. Data: the 30 cached station demonstrations
(``diagrams.bimanual.cached_demonstrations(30, seed=0)``) unless ``--data``; 24 train / 6
held-out, ``--splits 2`` adds the split holding out the first 6. Ground truth scores the
learned models only (Hungarian-matched per-step accuracy, Viterbi and causal filter, detection
delays, missed and false transitions, sampled rollouts from held-out starts under the
demonstrated actions); the threshold rule's thresholds are grid-searched on the training
ground truth (the strongest rule of its form).

In the loop (``--in-loop-only`` runs this part alone and merges it into the existing results):
the STARHMM and the rule are fitted on all the training demonstrations' offline sensed
states, then new scripted demonstrations (seeds ``--in-loop-seeds``, default 200-205, never
used for learning) run in the station with ``systems.phase.SensedPhaseState`` and the
``PhaseEstimator`` in the diagram (``diagrams/bimanual/_sensed_tracking.py``); the estimate is
named with the training demonstrations' matching and scored per step against the run's ground
truth; the rule reads the same online sensed state.

Writes ``benchmarks/results/phase_sensing.{md,json,png}``.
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
from _phase_sensing_models import (  # noqa: E402  (this script's folder)
    N_PHASES,
    N_TEST,
    make_models,
    select_rollout_settings,
)
from _phase_sensing_report import write_markdown  # noqa: E402
from tqdm import tqdm  # noqa: E402

from models.phase import (  # noqa: E402
    FIRST_SAMPLE,
    PHASE_NAMES,
    detection_delays,
    load_demonstrations,
    match_phases,
    matched_accuracy,
)
from models.phase._rollout_scores import FAILURE_KINDS, rollout_scores  # noqa: E402
from models.phase._sensing import (  # noqa: E402
    SENSED_STATE_NAMES,
    SensorModel,
    sensed_sequence,
)
from models.phase._threshold_rule import ThresholdPhaseRule  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
ROOT = RESULTS.parent.parent


def _shown(path: Path) -> str:
    """A path as written into the results: relative to the repository when inside it."""
    path = path.resolve()
    return path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else str(path)


NOISE_SCALES = (1.0, 3.0)
#: rollouts per held-out (and validation) start: 300 per row, a share's standard error about
#: 1.3 points at 95 %
N_ROLLOUTS = 50


def transition_scores(phases: list[np.ndarray], causal: list[np.ndarray], dt: float) -> dict:
    """Detection delays (causal estimate, mapped labels), missed and false transitions."""
    delays, n_false = [], 0
    for z, c in zip(phases, causal, strict=True):
        d = detection_delays(z, c)
        delays.append(d)
        n_false += max(0, int(np.sum(np.diff(c) != 0)) - int(np.sum(np.isfinite(d))))
    delays = np.concatenate(delays)
    finite = delays[np.isfinite(delays)]
    return {
        "n_transitions": int(len(delays)), "n_missed": int(np.sum(~np.isfinite(delays))),
        "n_false": int(n_false),
        "delay_median_ms": float(np.median(finite) * dt * 1e3) if finite.size else float("inf"),
        "delay_max_ms": float(finite.max() * dt * 1e3) if finite.size else float("inf"),
    }


def fit_gaussian_hmm(train: list, seed: int, quick: bool):
    from hmmlearn.hmm import GaussianHMM

    x = np.vstack([s for s, _ in train])
    model = GaussianHMM(N_PHASES, covariance_type="full", n_iter=30 if quick else 100,
                        tol=1e-3, random_state=seed, min_covar=1e-6)
    return model.fit(x, lengths=[len(s) for s, _ in train])


def causal_gaussian_hmm(model, states: np.ndarray) -> np.ndarray:
    """hmmlearn's forward pass, arg-max per step (the causal estimate)."""
    from hmmlearn import _hmmc

    log_frame = model._compute_log_likelihood(states)
    _, fwd = _hmmc.forward_log(model.startprob_, model.transmat_, log_frame)
    return np.argmax(fwd, axis=1)


def fit_dynamax_arhmm(train: list, seed: int, quick: bool):
    """dynamax's LinearAutoregressiveHMM (one lag, no actions: it has no input term besides the
    lagged state), k-means initialised, EM on the standardised training states. dynamax
    batches equal-length sequences, so the training sequences are cut to the shortest one
    (the cut drops the end of the lifted hold). Returns ``(model, params, mean, scale)``."""
    import jax
    import jax.numpy as jnp
    import jax.random as jr
    from dynamax.hidden_markov_model import LinearAutoregressiveHMM

    jax.config.update("jax_enable_x64", True)
    x = np.vstack([s for s, _ in train])
    mean, scale = x.mean(axis=0), x.std(axis=0) + 1e-9
    n = min(len(s) for s, _ in train)
    # exact zeros (areas, centroids while not touching) make dynamax's covariance M-step
    # singular (NaN parameters): a 1e-3-std jitter in standardised units, like hmmlearn's
    # min_covar, keeps it regular
    jitter = np.random.default_rng(seed).normal(0.0, 1e-3, (len(train), n, x.shape[1]))
    emissions = jnp.asarray(np.stack([(s[:n] - mean) / scale for s, _ in train]) + jitter)
    model = LinearAutoregressiveHMM(N_PHASES, emissions.shape[-1], num_lags=1)
    inputs = jnp.stack([model.compute_inputs(e) for e in emissions])
    params, props = model.initialize(jr.PRNGKey(seed), method="kmeans",
                                     emissions=emissions.reshape(-1, emissions.shape[-1]))
    params, _ = model.fit_em(params, props, emissions, inputs=inputs,
                             num_iters=30 if quick else 100, verbose=False)
    return model, params, mean, scale


def dynamax_labels(fitted, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Viterbi and causal-filter arg-max labels of one sequence under the dynamax model."""
    import jax.numpy as jnp

    model, params, mean, scale = fitted
    e = jnp.asarray((states - mean) / scale)
    inputs = model.compute_inputs(e)
    vit = np.asarray(model.most_likely_states(params, e, inputs=inputs))
    causal = np.argmax(np.asarray(model.filter(params, e, inputs=inputs).filtered_probs), 1)
    return vit, causal


def dynamax_rollouts(fitted, test: list, phases: list, mapping: np.ndarray, n_samples: int,
                     seed: int) -> dict:
    """dynamax's own ``sample`` from each held-out start state (its lag), ``len(s)`` steps,
    start phase from its initial distribution; no actions (the model has none). Scored like
    the others; filed under the unscaled columns (its noise is not scaled)."""
    import jax
    import jax.random as jr

    from models.phase._rollout_scores import rollout_failure

    model, params, mean, scale = fitted
    key, final, order = jr.PRNGKey(seed), [], []
    failures = dict.fromkeys(FAILURE_KINDS, 0)
    for (s, _), z in zip(test, phases, strict=True):
        key, sub = jr.split(key)
        lag = ((s[0] - mean) / scale)[None]
        # a demonstration's rollouts in one vectorised call: one call per rollout ran the JIT
        # out of memory at 300 rollouts per row
        n_steps = len(s)

        def draw(k, n_steps=n_steps, lag=lag):
            return model.sample(params, k, n_steps, prev_emissions=lag)

        ph_all, em_all = jax.vmap(draw)(jr.split(sub, n_samples))
        for ph, em in zip(np.asarray(ph_all), np.asarray(em_all), strict=True):
            named = mapping[ph]
            kind = "diverged" if not np.all(np.isfinite(em)) else rollout_failure(named, z)
            final.append(kind != "diverged" and bool(named[-1] == z[-1]))
            order.append(kind is None)
            if kind is not None:
                failures[kind] += 1
    return {"rollout_final_phase_unscaled": float(np.mean(final)),
            "rollout_order_unscaled": float(np.mean(order)), "rollout_failures_unscaled": failures,
            "n_rollouts": len(final)}


def evaluate_split(demos, train_idx, test_idx, noise, args, rng) -> tuple[dict, dict]:
    dt = float(np.median(np.diff(demos[0]["t"])))
    sensors = SensorModel(noise)
    sense_rng = np.random.default_rng([args.seed, int(round(10 * noise))])
    seqs = [sensed_sequence(d, sensors, sense_rng) for d in demos]
    phases = [np.asarray(d["phase"], int)[FIRST_SAMPLE:] for d in demos]
    train, test = [seqs[i] for i in train_idx], [seqs[i] for i in test_idx]
    z_train, z_test = [phases[i] for i in train_idx], [phases[i] for i in test_idx]
    true = np.concatenate(z_test)
    out, traces = {}, {}
    # threshold rule (labels are the phases themselves: no matching)
    t0 = time.process_time()
    rule = ThresholdPhaseRule().fit([s for s, _ in train], z_train)
    fit_cpu = time.process_time() - t0
    pred = [rule.predict(s) for s, _ in test]
    acc = matched_accuracy(true, np.concatenate(pred), np.arange(N_PHASES))
    out["threshold rule"] = {
        "fit_cpu_s": fit_cpu, "accuracy_viterbi": acc, "accuracy_filter": acc,
        **transition_scores(z_test, pred, dt),
        "params": {"on_force_N": rule.on_force_, "off_force_N": rule.off_force_,
                   "lift_cue": rule.lift_cue_, "lift_on": rule.lift_on_,
                   "lift_off": rule.lift_off_, "train_accuracy": rule.train_accuracy_}}
    traces["threshold rule"] = pred[0]
    # GaussianHMM
    t0 = time.process_time()
    ghmm = fit_gaussian_hmm(train, args.seed, args.quick)
    fit_cpu = time.process_time() - t0
    vit = [ghmm.predict(s) for s, _ in test]
    causal = [causal_gaussian_hmm(ghmm, s) for s, _ in test]
    mapping = match_phases(true, np.concatenate(vit), N_PHASES, N_PHASES)
    out["GaussianHMM"] = {
        "fit_cpu_s": fit_cpu,
        "accuracy_viterbi": matched_accuracy(true, np.concatenate(vit), mapping),
        "accuracy_filter": matched_accuracy(true, np.concatenate(causal), mapping),
        **transition_scores(z_test, [mapping[c] for c in causal], dt)}
    traces["GaussianHMM"] = mapping[vit[0]]
    # dynamax's LinearAutoregressiveHMM (optional peer)
    if args.dynamax:
        t0 = time.process_time()
        fitted = fit_dynamax_arhmm(train, args.seed, args.quick)
        fit_cpu = time.process_time() - t0
        labels = [dynamax_labels(fitted, s) for s, _ in test]
        vit, causal = [v for v, _ in labels], [c for _, c in labels]
        mapping = match_phases(true, np.concatenate(vit), N_PHASES, N_PHASES)
        out["dynamax LinearAutoregressiveHMM"] = {
            "fit_cpu_s": fit_cpu,
            "accuracy_viterbi": matched_accuracy(true, np.concatenate(vit), mapping),
            "accuracy_filter": matched_accuracy(true, np.concatenate(causal), mapping),
            **transition_scores(z_test, [mapping[c] for c in causal], dt),
            **dynamax_rollouts(fitted, test, z_test, mapping,
                               2 if args.quick else N_ROLLOUTS, args.seed)}
    # ARHMM, STARHMM; the persistence ridge and the rollout noise scale chosen on the training split
    n_roll = 2 if args.quick else N_ROLLOUTS
    t0 = time.process_time()
    dreg, scale, shares = select_rollout_settings(
        lambda r: make_models(args.quick, args.seed, len(train) - N_TEST, r)["STARHMM"](),
        train, z_train, n_roll, args.seed)
    select_cpu = time.process_time() - t0
    models = make_models(args.quick, args.seed, len(train), dreg)
    for name, make in models.items():
        t0 = time.process_time()
        model = make().fit(train)
        fit_cpu = time.process_time() - t0
        vit = [model.predict(s, a) for s, a in test]
        causal = [np.argmax(model.filter(s, a), axis=1) for s, a in test]
        mapping = match_phases(true, np.concatenate(vit), N_PHASES, N_PHASES)
        unscaled = rollout_scores(model, test, z_test, mapping, n_roll, rng)
        out[name] = {
            "fit_cpu_s": fit_cpu, "init_kind": model.init_kind_,
            "accuracy_viterbi": matched_accuracy(true, np.concatenate(vit), mapping),
            "accuracy_filter": matched_accuracy(true, np.concatenate(causal), mapping),
            **transition_scores(z_test, [mapping[c] for c in causal], dt),
            **rollout_scores(model, test, z_test, mapping, n_roll, rng,
                             state_noise_scale=scale),
            **{f"{k}_unscaled": unscaled[k] for k in
               ("rollout_final_phase", "rollout_order", "rollout_failures")},
            "transition_mask": model.transition_mask_.astype(int).tolist(),
            "mapping": mapping.tolist()}
        if name == "STARHMM":
            out[name].update(rollout_selection=shares, selection_cpu_s=select_cpu)
        out[name]["dynamics_reg"] = dreg
        traces[name] = mapping[vit[0]]
    traces["true"] = z_test[0]
    return out, traces


def evaluate_in_loop(demos: list, args) -> dict:
    """In-loop rows: fit on ``demos``, run the held-out seeds with the sensed state and the
    estimator in the diagram, score; also the offline filter and rule on the same logged runs."""
    from diagrams.bimanual import DemonstrationConfig
    from diagrams.bimanual._sensed_tracking import (
        fit_sensed_tracking,
        in_loop_labels,
        in_loop_rule_labels,
        run_sensed_demonstration,
    )

    names = ("STARHMM, in the loop", "threshold rule, in the loop",
             "STARHMM, offline filter on the same runs", "threshold rule, offline on the same runs")
    out = {}
    jobs = [(noise, seed) for noise in NOISE_SCALES for seed in args.in_loop_seeds]
    fitted, labels, runs = {}, {}, {}
    for noise, seed in tqdm(jobs, desc="in-loop runs", unit="run"):
        if noise not in fitted:
            t0 = time.process_time()
            fitted[noise] = fit_sensed_tracking(demos, SensorModel(noise), noise_seed=args.seed,
                                                random_state=args.seed,
                                                max_iter=30 if args.quick else 60)
            runs[noise] = {"fit_cpu_s": time.process_time() - t0, "runs": []}
            labels[noise] = {n: ([], []) for n in names}
        tr = fitted[noise]
        t0 = time.perf_counter()
        run = run_sensed_demonstration(tr, DemonstrationConfig(seed=seed))
        wall = time.perf_counter() - t0
        est, true = in_loop_labels(run, tr.naming)
        rule, _ = in_loop_rule_labels(run, tr.rule)
        s, a = sensed_sequence(run.arrays, tr.sensors,
                               np.random.default_rng([args.seed, seed, int(round(10 * noise))]))
        offline = tr.naming[np.argmax(tr.model.filter(s, a), axis=1)][: len(true)]
        for n, z in zip(names, (est, rule, offline, tr.rule.predict(s)[: len(true)]),
                        strict=True):
            labels[noise][n][0].append(true)
            labels[noise][n][1].append(z)
        runs[noise]["runs"].append({"seed": seed, "wall_s": wall, "steps": len(true),
                                    "succeeded": run.succeeded(),
                                    "first_hand": run.meta["first_hand"],
                                    "accuracy": float(np.mean(est == true)),
                                    "rule_accuracy": float(np.mean(rule == true))})
    for noise in fitted:
        key = f"noise {noise:g}x"
        out[key] = {"fit_cpu_s": runs[noise]["fit_cpu_s"], "runs": runs[noise]["runs"],
                    "train_accuracy": fitted[noise].train_accuracy,
                    "naming": fitted[noise].naming.tolist(), "models": {}}
        for n, (z, c) in labels[noise].items():
            out[key]["models"][n] = {
                "accuracy": float(np.mean(np.concatenate(z) == np.concatenate(c))),
                **transition_scores(z, c, float(np.median(np.diff(demos[0]["t"]))))}
    return out


def plot(results: dict, traces: dict, dt: float, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), gridspec_kw={"height_ratios": [2, 1.3]})
    ax = axes[0]
    t = dt * np.arange(len(traces["true"]))
    ax.step(t, traces["true"], where="post", lw=3, alpha=0.35, label="true")
    for k, (name, z) in enumerate((n, z) for n, z in traces.items() if n != "true"):
        ax.step(t, z + 0.06 * (k - 1.5), where="post", label=f"{name} (3x noise)", alpha=0.8)
    ax.set_yticks(range(N_PHASES), PHASE_NAMES)
    ax.set_xlabel("time [s]")
    ax.set_title("held-out demonstration, sensed state at 3x noise (learned labels matched)")
    ax.legend(loc="lower right", fontsize=8)
    ax = axes[1]
    names = list(next(iter(results.values())))
    width = 0.8 / len(results)
    for j, (key, res) in enumerate(results.items()):
        ax.bar(np.arange(len(names)) + (j - (len(results) - 1) / 2) * width,
               [100 * res[n]["accuracy_viterbi"] for n in names], width, label=key)
    ax.set_xticks(np.arange(len(names)), names, fontsize=8)
    ax.set_ylabel("held-out accuracy [%]")
    ax.set_ylim(50, 100.5)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer EM iterations, 1 restart")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data", type=Path, default=None, help="directory of demo .npz files")
    parser.add_argument("--splits", type=int, default=1, choices=(1, 2))
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--no-dynamax", dest="dynamax", action="store_false",
                        help="skip the dynamax peer (it needs `pip install dynamax`)")
    loop = parser.add_mutually_exclusive_group()
    loop.add_argument("--no-in-loop", dest="in_loop", action="store_false",
                      help="skip the in-loop rows (station runs)")
    loop.add_argument("--in-loop-only", action="store_true",
                      help="only the in-loop rows, merged into the existing results")
    parser.add_argument("--in-loop-seeds", type=int, nargs="+", default=list(range(200, 206)),
                        help="held-out demonstration seeds run in the loop")
    args = parser.parse_args(argv)
    if args.dynamax and not args.in_loop_only:
        try:
            import dynamax  # noqa: F401
        except ImportError:
            print("dynamax is not installed: its peer is skipped")
            args.dynamax = False
    if args.data is None:
        from diagrams.bimanual import cached_demonstrations

        args.data = cached_demonstrations(30, seed=0)
    demos = load_demonstrations(args.data)
    n = len(demos)
    if n < N_TEST + 2:
        raise SystemExit(f"need at least {N_TEST + 2} demonstrations, got {n}")
    args.out.mkdir(parents=True, exist_ok=True)
    json_path = args.out / "phase_sensing.json"
    if args.in_loop_only:
        summary = json.loads(json_path.read_text()) if json_path.exists() else {"results": {}}
    else:
        summary = offline_summary(demos, args)
        if not args.in_loop and json_path.exists():  # keep the earlier in-loop rows
            earlier = json.loads(json_path.read_text()).get("in_loop")
            if earlier is not None:
                summary["in_loop"] = earlier
    if args.in_loop:
        summary["in_loop"] = {
            "command": "python benchmarks/phase_sensing.py --in-loop-only"
            + (" --quick" if args.quick else "") + f" --seed {args.seed} --in-loop-seeds "
            + " ".join(map(str, args.in_loop_seeds)),
            "data": _shown(Path(args.data)), "n_train": n,
            "results": evaluate_in_loop(demos, args)}
    json_path.write_text(json.dumps(summary, indent=2))
    write_markdown(summary, args.out / "phase_sensing.md")
    print((args.out / "phase_sensing.md").read_text())
    return summary


def offline_summary(demos: list, args) -> dict:
    """The held-out rows on logged demonstrations (splits x noise levels), and the plot."""
    n = len(demos)
    dt = float(np.median(np.diff(demos[0]["t"])))
    rng = np.random.default_rng(args.seed)
    splits = [("hold out last 6", list(range(n - N_TEST)), list(range(n - N_TEST, n)))]
    if args.splits == 2:
        splits.append(("hold out first 6", list(range(N_TEST, n)), list(range(N_TEST))))
    results, plot_traces = {}, None
    jobs = [(s, noise) for s in splits for noise in NOISE_SCALES]
    for (label, tr, te), noise in tqdm(jobs, desc="splits x noise", unit="job"):
        key = f"{label}, noise {noise:g}x"
        results[key], traces = evaluate_split(demos, tr, te, noise, args, rng)
        if plot_traces is None and noise == NOISE_SCALES[-1]:
            plot_traces = traces
    plot(results, plot_traces, dt, args.out / "phase_sensing.png")
    return {
        "command": "python benchmarks/phase_sensing.py" + (" --quick" if args.quick else "")
        + f" --seed {args.seed}" + (f" --splits {args.splits}" if args.splits > 1 else ""),
        "data": _shown(Path(args.data)), "n_demos": n, "n_test": N_TEST, "dt_s": dt,
        "state": list(SENSED_STATE_NAMES), "results": results,
    }


if __name__ == "__main__":
    main()
