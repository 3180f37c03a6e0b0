"""The report of ``benchmarks/tactile_experiments.py``: the figure, the thesis' findings checked
on the results, the robot-level sweep table and the markdown report, from the script's JSON
summary, and the one-line summary of a simulated data set from its metadata (formatting and
plotting only, no computation)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["dataset_summary", "findings", "plot", "sweep_row", "sweep_table", "write_markdown"]


def _best(entry: dict, key: str, qs: list[int], maximise: bool) -> tuple[float, int, float]:
    mean = np.array(entry[key]["mean"])
    sem = np.array(entry[key]["sem"])
    i = int(np.argmax(mean) if maximise else np.argmin(mean))
    return float(mean[i]), int(qs[i]), float(sem[i])


def _plateau(entry: dict, points: float = 1.0) -> int:
    """Number of q values whose mean accuracy is within ``points`` % of the best."""
    acc = 100 * np.array(entry["accuracy"]["mean"])
    return int(np.sum(acc >= acc.max() - points))


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(20, 4.2))
    panels = [(1, "accuracy", "6.6A: exp. 1 classification error"),
              (1, "entropy", "6.6B: exp. 1 clustering H(material|cluster) [bits]"),
              (2, "accuracy", "6.7: exp. 2 error on unseen materials"),
              (3, "accuracy", "6.8: exp. 3 error with mixed groups")]
    for ax, (exp, key, title) in zip(axes, panels, strict=True):
        r = results[f"experiment_{exp}"]
        qs = np.array(r["qs"])
        for m, entry in r["methods"].items():
            if key not in entry:
                continue
            mean, sem = np.array(entry[key]["mean"]), np.array(entry[key]["sem"])
            y = 1 - mean if key == "accuracy" else mean
            ax.errorbar(qs, y, yerr=2 * sem, label=m, capsize=2, lw=1.2)
        if key == "accuracy":
            ax.set_yscale("log")
        ax.set_xlabel("output dimensions q")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle(results["dataset_label"], fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def findings(results: dict) -> tuple[list[str], list[str]]:
    """The thesis' findings (6.4.4) checked on these results, then the diagnostics.

    Returns (findings, diagnostics): lines '- reproduced: ...' / '- NOT reproduced: ...', and
    the lines on why (the WMCA pairing rate in experiment 3, the fall over q).
    """
    e1, e2, e3 = (results[f"experiment_{k}"]["methods"] for k in (1, 2, 3))
    qs = results["experiment_1"]["qs"]
    acc1 = {m: _best(e, "accuracy", qs, True)[0] for m, e in e1.items()}
    ent1 = {m: _best(e, "entropy", qs, False)[0] for m, e in e1.items()}
    acc2 = {m: _best(e, "accuracy", qs, True)[0] for m, e in e2.items()}
    acc3 = {m: _best(e, "accuracy", qs, True)[0] for m, e in e3.items()}
    plateau = {m: _plateau(e) for m, e in e1.items()}
    tail = {m: 100 * (acc1[m] - e["accuracy"]["mean"][-1]) for m, e in e1.items()}
    paired = results.get("paired_exp3_minus_exp1", {}).get("wmca")
    paired_txt = (f"; paired over {paired['repetitions']} repetitions: "
                  f"{100 * paired['best_q']['mean']:+.2f} +- {200 * paired['best_q']['sem']:.2f} "
                  f"points at the best q, {100 * paired['at_exp1_q']['mean']:+.2f} +- "
                  f"{200 * paired['at_exp1_q']['sem']:.2f} at exp. 1's q={paired['q_exp1']}"
                  if paired else "")

    def say(ok: bool, text: str) -> str:
        return f"- {'reproduced' if ok else 'NOT reproduced'}: {text}"

    out = [
        say(min(acc1["umca"], acc1["wmca"]) > max(acc1["pca"], acc1["naive"]),
            "exp. 1, uMCA and WMCA classify better than PCA and naive "
            f"({100 * acc1['umca']:.1f} / {100 * acc1['wmca']:.1f} vs {100 * acc1['pca']:.1f} / "
            f"{100 * acc1['naive']:.1f} %)"),
        say(max(ent1["umca"], ent1["wmca"]) < min(ent1["pca"], ent1["naive"]),
            "exp. 1, uMCA and WMCA cluster better (lower entropy) than PCA and naive "
            f"({ent1['umca']:.3f} / {ent1['wmca']:.3f} vs {ent1['pca']:.3f} / "
            f"{ent1['naive']:.3f})"),
        say(acc1["umca"] >= acc1["wmca"] and ent1["umca"] <= ent1["wmca"],
            "exp. 1, uMCA is the best method on both measures"),
        say(min(plateau["umca"], plateau["wmca"]) > plateau["pca"],
            f"plateau over q: q values within 1 point of the best: uMCA {plateau['umca']}, "
            f"WMCA {plateau['wmca']}, PCA {plateau['pca']} (fall from the best to q={qs[-1]}: "
            f"uMCA {tail['umca']:.1f}, WMCA {tail['wmca']:.1f}, PCA {tail['pca']:.1f} points; "
            f"uMCA's q is capped at g)"),
        say(max(acc2[m] for m in ("umca", "wmca", "pca")) - min(acc2[m] for m in
                                                                ("umca", "wmca", "pca")) < 0.03
            and min(acc2[m] for m in ("umca", "wmca", "pca")) > acc2["naive"],
            "exp. 2, uMCA, WMCA and PCA similar (within 3 points) and above naive "
            f"({100 * acc2['umca']:.1f} / {100 * acc2['wmca']:.1f} / {100 * acc2['pca']:.1f} vs "
            f"{100 * acc2['naive']:.1f} %)"),
        say(acc1["wmca"] - acc3["wmca"] <= 0.03,
            f"exp. 3, WMCA stays within 3 points of exp. 1 ({100 * acc3['wmca']:.1f} vs "
            f"{100 * acc1['wmca']:.1f} %{paired_txt})"),
        say(acc1["umca"] - acc3["umca"] > acc1["wmca"] - acc3["wmca"]
            and acc3["umca"] <= acc3["pca"] + 0.03,
            f"exp. 3, uMCA falls toward PCA ({100 * acc3['umca']:.1f} vs PCA "
            f"{100 * acc3['pca']:.1f} %, exp. 1 {100 * acc1['umca']:.1f} %)"),
    ]
    diag = []
    w3 = results["experiment_3"]["methods"].get("wmca", {})
    if "pairing" in w3:
        pm = 100 * np.array(w3["pairing"]["mean"])
        i3 = int(np.argmax(w3["accuracy"]["mean"]))
        diag.append(f"- diagnostic: in exp. 3 WMCA pairs a stroke with a strip of its own material "
                   f"in {pm[i3]:.1f} % of its pairs at its best q={qs[i3]} ({pm.min():.1f}-"
                   f"{pm.max():.1f} % over q; a random strip of the stroke's mixed group: "
                   f"{100 * w3['pairing_chance']:.1f} %; exp. 1: 100 % by construction)")
        if pm[i3] < 2 * 100 * w3["pairing_chance"]:
            diag.append(
                "- why (exp. 3): WMCA does not find the pairings inside the mixed groups here (its "
                "same-material rate stays near the random-strip rate), so the thesis' mechanism "
                "(good pairings recovered from mixed groups) is absent: WMCA's exp. 3 projection "
                "is "
                "learned from essentially random pairs and its accuracy sits near PCA's "
                f"({100 * acc3['wmca']:.1f} vs {100 * acc3['pca']:.1f} %); whether it stays within "
                "3 points of exp. 1 then depends on how far exp. 1 WMCA is above PCA "
                f"({100 * (acc1['wmca'] - acc1['pca']):+.1f} points here), not on robustness")
    if not min(plateau["umca"], plateau["wmca"]) > plateau["pca"] and tail["wmca"] > 3.0:
        ib = int(np.argmax(e1["wmca"]["accuracy"]["mean"]))
        diag.append(
            f"- why (plateau): WMCA peaks at q={qs[ib]} "
            f"(g = {results['experiment_1']['n_materials']} groups) and then falls "
            f"{tail['wmca']:.1f} points to q={qs[-1]}, as PCA falls "
            f"{tail['pca']:.1f}: likely cause (not isolated): inside a material group every "
            "strip is an equally right partner, so the directions WMCA adds beyond about g fit the "
            "covariance of arbitrary within-material pairings, which shares no material "
            "information between touch and vision; nothing in the objective keeps them out")
    return out, diag


def sweep_row(name: str, results: dict) -> dict:
    """The headline numbers of one run (for the robot-level sweep table)."""
    e1, e2, e3 = (results[f"experiment_{k}"]["methods"] for k in (1, 2, 3))
    qs = results["experiment_1"]["qs"]
    row = {"name": name, "robot_level": results.get("robot_level"),
           "n_words": results["n_words"], "segments": results["segments_per_stroke"],
           "command": results["command"], "repetitions": results["experiment_1"]["repetitions"]}
    for m in ("naive", "pca", "umca", "wmca"):
        row[m] = {"acc1": _best(e1[m], "accuracy", qs, True)[0],
                  "ent1": _best(e1[m], "entropy", qs, False)[0],
                  "acc2": _best(e2[m], "accuracy", qs, True)[0],
                  "acc3": _best(e3[m], "accuracy", qs, True)[0]}
    w3 = results["experiment_3"]["methods"]["wmca"]
    i3 = int(np.argmax(w3["accuracy"]["mean"]))
    row["pairing"] = float(w3["pairing"]["mean"][i3])
    row["pairing_chance"] = float(w3["pairing_chance"])
    return row


def sweep_table(rows: list[dict]) -> list[str]:
    """Markdown: every run of the sweep (feature setting x robot level), beside the thesis."""
    out = ["## The whole robot-level sweep (every run, best q per method)", "",
           "Accuracy % (leave-one-out 1-NN); entropy H(material | cluster) in bits; exp. 3 WMCA "
           "pairing: % of its pairs joining one material at its best q (random strip of the "
           "mixed group in brackets).", "",
           "| features | robot level | exp 1 acc naive / PCA / uMCA / WMCA | exp 1 entropy naive "
           "/ PCA / uMCA / WMCA | exp 2 acc naive / PCA / uMCA / WMCA | exp 3 acc naive / PCA "
           "/ uMCA / WMCA | exp 3 WMCA pairing | reps | report |",
           "|---|---|---|---|---|---|---|---|---|",
           "| thesis (17 materials, 44.1 kHz, ~17 s per region) | real robot | 72.1 / 90.9 / "
           "95.2 / similar | 0.90 / 0.52 / 0.26 / 0.34 | 92.0 / 96.5 / 96.5 / 96.5 | - / - / "
           "falls / within 3 pts | - | 500 | - |"]
    for r in rows:
        ms = ("naive", "pca", "umca", "wmca")

        def cells(key, pct=True, r=r, ms=ms):
            return " / ".join(f"{100 * r[m][key]:.1f}" if pct else f"{r[m][key]:.2f}"
                              for m in ms)

        feats = f"{r['n_words']} words, {r['segments']} segments per region"
        lvl = "-" if r["robot_level"] is None else f"{r['robot_level']:g}x"
        out.append(f"| {feats} | {lvl} | {cells('acc1')} | {cells('ent1', False)} | "
                   f"{cells('acc2')} | {cells('acc3')} | {100 * r['pairing']:.1f} "
                   f"({100 * r['pairing_chance']:.1f}) | {r['repetitions']} | "
                   f"[{r['name']}]({r['name']}.md) |")
    out += ["", "Commands: " + "; ".join(f"`{r['command']}`" for r in rows) + "."]
    return out


def write_markdown(results: dict, path: Path, command: str) -> None:
    """The report: headline (tables beside the thesis, findings, speed, figure), then details."""
    e1, e2, e3 = (results[f"experiment_{k}"] for k in (1, 2, 3))
    thesis = results["thesis_numbers"]
    found, diagnostics = findings(results)
    lines = [f"# Tactile experiments (thesis 6.4.3): {results['dataset_label']}", "",
             f"Command: `{command}`", "",
             f"{e1['repetitions']} repetitions, q in {e1['qs'][0]} .. {e1['qs'][-1]} "
             f"({len(e1['qs'])} values), {e1['n_materials']} materials, "
             f"{results['n_strokes']} strokes, {results['n_strips']} visual strips, "
             f"{results['n_words']} codebook words, {results['segments_per_stroke']} segments "
             f"per stroke. Accuracy: leave-one-out 1-NN on the test "
             "strokes (mean over repetitions, best q; +- 2 s.e.m.). Entropy: k-means with c = "
             "n_materials clusters, H(material | cluster) in bits.", "",
             *([results["dataset_summary"], ""] if results.get("dataset_summary") else []),
             *([results["wmca_schedule"] + ".", ""] if results.get("wmca_schedule") else []),
             "## Experiment 1 (performance) beside the thesis", "",
             "| method | accuracy % (best q) | thesis % | entropy (best q) | thesis | "
             "q within 1 pt of best | learning ms (median) | thesis ms |",
             "|---|---|---|---|---|---|---|---|"]
    for m, entry in e1["methods"].items():
        acc, qa, sa = _best(entry, "accuracy", e1["qs"], True)
        ent, qe, se = _best(entry, "entropy", e1["qs"], False)
        ta, te, tt = (thesis[k].get(m) for k in ("accuracy", "entropy", "learning_ms"))
        lines.append(
            f"| {m} | {100 * acc:.2f} +- {200 * sa:.2f} (q={qa}) | {'-' if ta is None else ta} | "
            f"{ent:.3f} +- {2 * se:.3f} (q={qe}) | {'-' if te is None else te} | "
            f"{_plateau(entry)} | {entry['learning_ms_median']:.1f}"
            f"{' per q' if m == 'wmca' else ''} | {'-' if tt is None else tt} |")
    lines += ["", "(thesis WMCA accuracy: \"similar\" to uMCA's, no number given.)", "",
              "## Experiments 2 (unseen materials) and 3 (mixed groups)", "",
              "| method | exp 1 acc % | exp 2 acc % (thesis) | exp 3 acc % | exp 3 - exp 1 (pts) | "
              "paired exp 3 - exp 1 (pts, +- 2 s.e.m.) |",
              "|---|---|---|---|---|---|"]
    paired = results.get("paired_exp3_minus_exp1", {})
    for m in e1["methods"]:
        a1, q1, _ = _best(e1["methods"][m], "accuracy", e1["qs"], True)
        a2, q2, _ = _best(e2["methods"][m], "accuracy", e2["qs"], True)
        a3, q3, _ = _best(e3["methods"][m], "accuracy", e3["qs"], True)
        t2 = thesis["exp2_accuracy"].get(m, "-")
        pd_ = paired.get(m)
        ptxt = (f"{100 * pd_['best_q']['mean']:+.2f} +- {200 * pd_['best_q']['sem']:.2f}"
                if pd_ else "-")
        lines.append(f"| {m} | {100 * a1:.2f} (q={q1}) | {100 * a2:.2f} (q={q2}) ({t2}) | "
                     f"{100 * a3:.2f} (q={q3}) | {100 * (a3 - a1):+.2f} | {ptxt} |")
    lines += ["", "Experiment 3 reuses experiment 1's learning halves and testing strokes in every "
              "repetition (the thesis: \"the testing set is the same as in the first "
              "experiment\"); only the groups are mixed, so the last column is a paired "
              "difference."]
    lines += ["", "## The thesis' findings on these data", "", *found]
    if results.get("spectrum_diagnostic"):
        sd = results["spectrum_diagnostic"]
        lines += ["", "Diagnostic (is the material in the signal?): leave-one-out 1-NN over all "
                  f"{results['n_strokes']} regions on their whole-region log spectra (Welch, 51 ms "
                  "windows; a check of the data, not a method of the thesis): " + ", ".join(
                      f"{100 * v:.1f} % at robot level {k}x" for k, v in sd.items()) + "."]
    if results.get("note"):
        lines += ["", results["note"]]
    if results.get("sweep"):
        lines += ["", *sweep_table(results["sweep"])]
    sp = results["speed"]
    lines += ["", "## Learning speed (median of repeated fits, one process)", "",
              f"Learning-set size: tactile {sp['x_shape'][0]} x {sp['x_shape'][1]}, visual "
              f"{sp['y_shape'][0]} x {sp['y_shape'][1]}, {sp['groups']} groups, WMCA with 10 "
              "annealing steps (thesis size: 65 x 1000, 1664 x 58, 17 groups).", "",
              "| fit | median ms | target | thesis |", "|---|---|---|---|"]
    for key, val in sp.items():
        if key.endswith("_ms_median"):
            name = key[: -len("_ms_median")]
            target = "<= 100 ms" if name.startswith("wmca") else "<= 5 ms"
            ref = "1617 ms (WMCA)" if name.startswith("wmca") else "22 ms"
            lines.append(f"| {name} | {val:.2f} | {target} | {ref} |")
    lines += ["", f"![tactile experiments]({Path(results['figure']).name})", "",
              "## Details", ""]
    if diagnostics:
        lines += ["### Why the findings come out as they do", "", *diagnostics, ""]
    lines += ["### Cost and machine", "",
              f"Features: tactile bag of words {results['feature_seconds']['tactile']:.1f} s, "
              f"visual strips {results['feature_seconds']['visual']:.2f} s.",
              f"Data set: {results['dataset_seconds']:.1f} s to load or generate "
              f"({1e3 * results['dataset_seconds'] / results['n_strokes']:.1f} ms per stroke).",
              "", f"Machine: {results['machine']}.", ""]
    path.write_text("\n".join(lines))


def dataset_summary(ds: dict) -> str:
    """One line on a simulated data set from its JSON metadata (``diagrams.tactile``)."""
    if "__metadata__" not in ds:
        return ""
    meta = json.loads(str(ds["__metadata__"]))
    c, cost = meta.get("config", {}), meta.get("cost", {})
    if not c:
        return ""
    if "n_passes" not in c:  # a data set of the earlier protocol (one stroke per region)
        return (f"Simulated data set: {len(meta['material_names'])} materials, "
                f"{len(meta['surfaces'])} surfaces x {c['n_regions']} lines, strokes of "
                f"{100 * c['stroke_length']:g} cm at {100 * c['stroke_speed']:g} cm/s, seed "
                f"{c['seed']}.")
    loss = meta.get("contact_loss", {})
    rule = meta.get("robot_level_rule", {})
    n_keep = int(ds["tactile_pass_samples"]) if "tactile_pass_samples" in ds else 0
    fs = float(ds["tactile_fs"])
    from diagrams.tactile._dataset_plan import PIN_STIFFNESS  # the pin's spring, N/m
    return (f"Simulated data set (protocol of diagrams/tactile/_dataset_plan.py): "
            f"{len(meta['material_names'])} materials, {len(meta['surfaces'])} surfaces (each "
            f"its own object) x {c['n_regions']} regions x {c['n_passes']} parallel passes "
            f"{1e3 * c['pass_spacing']:g} mm apart, {100 * c['stroke_length']:g} cm at "
            f"{100 * c['stroke_speed']:g} cm/s, preload {PIN_STIFFNESS * c['press_depth']:g} N; "
            f"{n_keep / fs:.3f} s kept per pass, "
            f"{c['n_passes'] * n_keep / fs:.2f} s per region pooled into one histogram; "
            f"loss of contact {100 * loss.get('mean', float('nan')):.1f} % of the kept samples "
            f"(worst pass {100 * loss.get('max_pass', float('nan')):.1f} %); robot vibration "
            f"(motion-tied hum {c['hum_hz_per_rad_s']:g} Hz per rad/s + joint noise) at level 1: "
            f"rms {rule.get('robot_rms', float('nan')):.3g} = median texture rms "
            f"{rule.get('texture_rms_median', float('nan')):.3g}; {c['n_images']} images of "
            f"{c['image_pixels']} px per surface, seed {c['seed']}; generated in "
            f"{cost.get('wall_seconds', float('nan')):.0f} s wall on {cost.get('processes')} "
            f"processes ({cost.get('cpu_seconds', float('nan')):.0f} CPU s, "
            f"{cost.get('cpu_per_simulated_second', float('nan')):.1f} CPU s per simulated s).")
