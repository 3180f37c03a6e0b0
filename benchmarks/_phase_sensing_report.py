"""The markdown report of ``benchmarks/phase_sensing.py``: the held-out table, the issue's
targets, the rollout failure kinds and the in-loop rows, from the script's JSON summary."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models.phase._rollout_scores import FAILURE_KINDS

__all__ = ["in_loop_lines", "write_markdown"]


def in_loop_lines(in_loop: dict, offline_data: str | None) -> list[str]:
    """The markdown section of the in-loop rows (``offline_data``: the offline rows' data)."""
    first = next(iter(in_loop["results"].values()))
    lines = [
        "## In the loop", "",
        f"Command: `{in_loop['command']}` (one core). Fitted on {in_loop['n_train']} training"
        f" demonstrations ({in_loop['data']}); {len(first['runs'])} new scripted"
        f" demonstrations (seeds {', '.join(str(r['seed']) for r in first['runs'])}) run in the"
        " station with `SensedPhaseState` + `PhaseEstimator` in the diagram"
        " (`diagrams/bimanual/_sensed_tracking.py`); per step against the ground truth of the"
        " same run, learned phases named by the match on the training demonstrations.", "",
        "| noise | estimate | per-step accuracy | median / max delay [ms] | missed | false |",
        "|---|---|---|---|---|---|"]
    for key, res in in_loop["results"].items():
        for name, r in res["models"].items():
            lines.append(f"| {key} | {name} | {_pct(r['accuracy'])} |"
                         f" {r['delay_median_ms']:.0f} / {r['delay_max_ms']:.0f} |"
                         f" {r['n_missed']}/{r['n_transitions']} | {r['n_false']} |")
    lines += [""]
    for key, res in in_loop["results"].items():
        star = res["models"]["STARHMM, in the loop"]["accuracy"]
        rule = res["models"]["threshold rule, in the loop"]["accuracy"]
        per_run = ", ".join(f"{100 * r['accuracy']:.1f}" for r in res["runs"])
        lines.append(
            f"- {key}: STARHMM in the loop {_pct(star)} (target >= 95 %: "
            f"{'met' if star >= 0.95 else 'NOT met'}; per run {per_run} %), the rule "
            f"{_pct(rule)}; every run lifted and held the box: "
            f"{all(r['succeeded'] for r in res['runs'])}.")
    from diagrams.scenario import load_scenario

    step_ms = 1e3 * load_scenario("bimanual_box").plant_config.time_step
    lines += [
        "- The online state equals the offline `sensed_states` fed the same noise except the"
        " first 9 samples' height reference and the carried load's inertial term one sample"
        " late (docs/sensing.md); its noise comes from the system's own seeded draws, not the"
        " offline generator. The diagram's updates read the station one plant step"
        f" ({step_ms:g} ms) after the log the ground truth (and the offline rows) are computed"
        " from: a negative delay is a switch one control step before the logged ground"
        " truth's.",
        "- The in-loop STARHMM is `fit_sensed_tracking`'s: `sensed_model_params()` as it is"
        " (the held-out table's \"STARHMM (default features)\" settings, no persistence"
        " ridge), one EM run on all the training demonstrations; per step it scores as the"
        " held-out table's STARHMM rows, whose transition features matter for rollouts, not"
        " for filtering."]
    if offline_data is not None and offline_data != in_loop["data"]:
        lines.append(f"- The held-out rows above were computed from another demonstration set"
                     f" ({offline_data}): re-run without `--in-loop-only` for both on one set.")
    return lines + [""]



def _selection(row: dict) -> dict:
    """The rollout settings' training-split shares, ``"ridge/scale"`` keys (older results:
    the scale alone, at ridge 0)."""
    if "rollout_selection" in row:
        return row["rollout_selection"]
    return {f"0/{k}": v for k, v in row.get("state_noise_selection", {}).items()}


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f} %"


def _order_se(row: dict) -> float:
    """Standard error of a row's phase-order share over its ``n_rollouts`` rollouts."""
    share = row["rollout_order"]
    return float(np.sqrt(share * (1.0 - share) / max(int(row["n_rollouts"]), 1)))


def write_markdown(summary: dict, path: Path) -> None:
    loop = in_loop_lines(summary["in_loop"], summary.get("data")) if "in_loop" in summary else []
    if not summary.get("results"):  # the in-loop rows alone
        title = "# Phase estimation from the sensed state (no ground-truth-derived column)"
        path.write_text("\n".join([title, ""] + loop))
        return
    lines = [
        "# Phase estimation from the sensed state (no ground-truth-derived column)",
        "",
        f"Command: `{summary['command']}` (one core, `OPENBLAS_NUM_THREADS=1`). Data: "
        f"{summary['n_demos']} station demonstrations, {summary['n_demos'] - summary['n_test']}"
        f" train / {summary['n_test']} held-out per split ({summary['data']}); dt ="
        f" {1e3 * summary['dt_s']:.0f} ms;"
        f" {len(summary['state'])}-number sensed state (`models.phase._sensing`,"
        " docs/sensing.md); 5 phases.",
        "",
        "| split, noise | model | acc. Viterbi | acc. filter | median / max delay [ms] |"
        " missed | false | rollouts: final phase | rollouts: phase order |"
        " unscaled noise: final phase | unscaled noise: phase order | fit CPU [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, res in summary["results"].items():
        for name, r in res.items():
            lines.append(
                f"| {key} | {name} | {_pct(r['accuracy_viterbi'])} | {_pct(r['accuracy_filter'])}"
                f" | {r['delay_median_ms']:.0f} / {r['delay_max_ms']:.0f} |"
                f" {r['n_missed']}/{r['n_transitions']} | {r['n_false']} |"
                f" {_pct(r.get('rollout_final_phase'))} | {_pct(r.get('rollout_order'))} |"
                f" {_pct(r.get('rollout_final_phase_unscaled'))} |"
                f" {_pct(r.get('rollout_order_unscaled'))} | {r['fit_cpu_s']:.1f} |")
    lines += ["", "Rollouts that leave the demonstrated phase order, by kind"
              " (`models.phase._rollout_scores.rollout_failure`; counts of the rollouts):", "",
              "| split, noise | model | state noise scale | rollouts | "
              + " | ".join(FAILURE_KINDS) + " |", "|---|---|---|---|" + "---|" * len(FAILURE_KINDS)]
    for key, res in summary["results"].items():
        for name, r in res.items():
            for tag, scale in (("", r.get("state_noise_scale")), ("_unscaled", 1.0)):
                if f"rollout_failures{tag}" not in r:
                    continue
                counts = r[f"rollout_failures{tag}"]
                lines.append(f"| {key} | {name} | {scale:g} | {r['n_rollouts']} | "
                             + " | ".join(str(counts[k]) for k in FAILURE_KINDS) + " |")
    lines += ["", "Targets of the issue (held-out):", ""]
    for key, res in summary["results"].items():
        star = res["STARHMM"]["accuracy_viterbi"]
        rule = res["threshold rule"]["accuracy_viterbi"]
        best_hmm = max(r["accuracy_viterbi"] for n, r in res.items()
                       if n in ("GaussianHMM", "ARHMM", "ARHMM (auto init)",
                                "dynamax LinearAutoregressiveHMM"))
        lines.append(
            f"- {key}: STARHMM {_pct(star)} (target >= 95 %: "
            f"{'met' if star >= 0.95 else 'NOT met'}); minus the rule "
            f"{100 * (star - rule):+.1f} points (target at 3x: >= +3: "
            f"{'met' if star - rule >= 0.03 else 'NOT met'}); minus the best HMM baseline "
            f"{100 * (star - best_hmm):+.1f} points; rollouts in the demonstrated order "
            f"{_pct(res['STARHMM']['rollout_order'])} +- {_pct(_order_se(res['STARHMM']))}"
            " (standard error; target >= 95 %: "
            f"{'met' if res['STARHMM']['rollout_order'] >= 0.95 else 'NOT met'}; persistence"
            f" ridge {res['STARHMM'].get('dynamics_reg', 0.0):g} and state noise scale"
            f" {res['STARHMM']['state_noise_scale']:g}, chosen on the training split:"
            " order share per ridge / scale " + ", ".join(
                f"{k}: {_pct(v)}" for k, v in _selection(res['STARHMM']).items())
            + ").")
    first = next(iter(summary["results"].values()))["threshold rule"]["params"]
    lines += [
        "",
        "- Rule: causal hysteresis on each wrist's sensed normal force and a lift hysteresis on"
        " the sensed box height or the sensed carried load, thresholds grid-searched for the"
        " best TRAINING accuracy against the ground truth (first split, 1x: on"
        f" {first['on_force_N']:.2f} N / off {first['off_force_N']:.2f} N, lift cue"
        f" {first['lift_cue']} on {first['lift_on']:.4g} / off {first['lift_off']:.4g})."
        " Its labels are the phases: no matching.",
        "- HMMs: learned phases matched to the true ones by the Hungarian assignment on the"
        " held-out Viterbi labels; the filter column is the causal forward filter's arg-max"
        " (the rule is causal: both columns equal). STARHMM/ARHMM: `sensed_model_params()`:"
        " initialised from the sensed contact patterns (tactile areas, smoothed-height lift"
        " indicator > 0.5), or `init=\"auto\"` (best training likelihood over k-means,"
        " segments, random blocks, ARHMM labels and the patterns); no initialisation reads the"
        " labels; one EM run each; learned transition graph (moves made fewer than"
        " n_train / 5 times pruned, runs < 10 steps merged first). The STARHMM rows (not"
        " \"default features\") transition on `sensed_dynamic_transition_features`"
        " (`sensed_model_params(transition_features=\"dynamic\")`: the hands' positions"
        " relative to the box, box height, vibration, carried load, the closer hand's lateral"
        " distance, and the action; no level column). The ARHMM has the same"
        " emissions with state-independent transitions. GaussianHMM: hmmlearn, full"
        " covariances, the sensed states only (no actions).",
        "- Delay: steps from a true transition until the causal estimate shows the new phase;"
        " missed: never shown before the next true transition; false: estimate switches beyond"
        " the detected transitions.",
        f"- Rollouts: {next(iter(summary['results'].values()))['STARHMM']['n_rollouts']} per"
        " row: the vectorised sampler (`models.phase.rollout_batch`) from each held-out start"
        " state"
        " (phase drawn from `p(z_0 | s_0)`) under the demonstrated actions; the share ending in"
        " the demonstrated final phase, and passing through exactly the demonstrated phase"
        " sequence. \"rollouts\" columns: the auto-regressed columns' sampled dynamics noise"
        " scaled by `state_noise_scale` (the residual of the measured states is mostly white"
        " sensor noise, which a rollout would integrate into a random walk; docstring of"
        " `rollout`), chosen per split on its training demonstrations together with the"
        " autoregression's persistence ridge (`dynamics_reg`: sensor noise on the regressors"
        " attenuates a hand position's fitted self-coefficient below 1, so that a sampled hand"
        " drifts towards its phase's mean position; the ridge pulls it towards 1): fit on the"
        " first 18, best order share on the last 6 over every ridge / scale pair; STARHMM's"
        " choice used for every row (every model fitted with the chosen ridge);"
        " \"unscaled\": the fitted noise as it is (`state_noise_scale=1`, what `STARHMM.sample`"
        " draws).",
        "- dynamax LinearAutoregressiveHMM (peer, if installed): one lag, k-means init, EM on"
        " standardised states (+ N(0, 1e-3) jitter: exact zeros made its covariance update"
        " NaN) cut to the shortest training sequence (dynamax batches equal"
        " lengths); no actions (the model has no input term besides the lagged state): its"
        " rollouts are its own `sample` from the held-out start state (as the lag), under no"
        " actions (unscaled columns only).",
        "",
        *loop,
        "![phases](phase_sensing.png)",
    ]
    path.write_text("\n".join(lines) + "\n")
