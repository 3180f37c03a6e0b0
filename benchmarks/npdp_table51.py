"""Seed Table 5.1 / Fig. 5.1: NPDP vs LSTD, KTD and DSDP policy evaluation on s' = 0.95 s + w.

System ``s' = 0.95 s + w``, ``w ~ N(0, 0.025^2)``; reward three Gaussians on [0, 1] and discount
fixed in the constants below *before any method was run* (git history: commit 34b326a holds only
them). Each trial draws 500 samples ``s ~ U[0, 1]`` with one next state each (not one
trajectory). Ground truth: Monte Carlo with 50 000 trajectories (250 from each of 200 grid
starts on [0, 1], as many as the seed), checked against an exact dense-grid solution of the
Bellman equation (3600-node discretisation of the Gaussian transition on [-0.5, 1.3]).

Errors per trial: ``E_unif`` (MSE on a uniform 201-point grid of [0, 1]), ``E_samp`` (MSE at the
trial's 500 samples), ``E_max`` (max abs error on the grid), reported as mean +- standard error
over the evaluation trials, against both references.

Tuning (the same budget for every method): 24 hyper-parameter configurations per method, each
scored by mean ``E_unif`` (against the dense-grid solution) on 20 tuning trials drawn from a
seed stream disjoint from the evaluation trials; the best configuration is then run on the
evaluation trials (500 in a full run). An extra row gives NPDP with the cheap closed-form
approximation of P, tuned the same way, to measure that approximation's cost.

Usage: ``python benchmarks/npdp_table51.py [--quick] [--processes 2]``; writes
``benchmarks/results/npdp_table51.md``, ``.json`` and ``.png``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

# --- Problem definition, fixed before any method was run ------------------------------------
#: Reward: three Gaussians on [0, 1] (centre, width, height). The seed only says "three
#: Gaussians" (Fig. 5.1, black line); these numbers are our choice.
REWARD_CENTRES = np.array([0.15, 0.5, 0.85])
REWARD_WIDTHS = np.array([0.05, 0.07, 0.04])
REWARD_HEIGHTS = np.array([1.0, 1.5, 2.0])
#: Discount: not stated in seed 5.4; our choice.
GAMMA = 0.9
DRIFT = 0.95
NOISE_STD = 0.025


def reward(s: np.ndarray) -> np.ndarray:
    """The benchmark reward r(s), any shape -> same shape."""
    s = np.asarray(s, dtype=float)[..., None]
    z = (s - REWARD_CENTRES) / REWARD_WIDTHS
    return np.sum(REWARD_HEIGHTS * np.exp(-0.5 * z**2), axis=-1)


RESULTS = Path(__file__).resolve().parent / "results"
N_SAMPLES = 500
EVAL_SEED, TUNE_SEED, MC_SEED = 2011, 5151, 424242
SEED_TABLE = {  # seed Table 5.1: mean +- SE of E_unif, E_samp, E_max
    "NPDP": ((0.5811, 0.0333), (0.7185, 0.0321), (1.4971, 0.0309)),
    "LSTD": ((0.6898, 0.0443), (0.8932, 0.0412), (1.5591, 0.0382)),
    "KTD": ((0.7585, 0.0460), (0.8681, 0.0270), (2.5329, 0.0391)),
    "DSDP": ((1.6979, 0.0332), (2.1548, 0.1082), (2.9985, 0.0449)),
}
METRICS = ("E_unif", "E_samp", "E_max")
EVAL_GRID = np.linspace(0.0, 1.0, 201)


# --- data and ground truth -------------------------------------------------------------------
def sample_trial(seed: np.random.SeedSequence, n: int = N_SAMPLES):
    """One trial: states (n, 1) uniform on [0, 1], rewards (n,), next states (n, 1)."""
    rng = np.random.default_rng(seed)
    s = rng.uniform(0.0, 1.0, (n, 1))
    ns = DRIFT * s + NOISE_STD * rng.standard_normal((n, 1))
    return s, reward(s[:, 0]), ns


def dense_grid_value(n_nodes: int = 3600, lo: float = -0.5, hi: float = 1.3):
    """Exact value on a fine grid (row-normalised Gaussian transition), (nodes, values)."""
    g = np.linspace(lo, hi, n_nodes)
    T = np.exp(-0.5 * ((g[None, :] - DRIFT * g[:, None]) / NOISE_STD) ** 2)
    T /= T.sum(axis=1, keepdims=True)
    A = np.eye(n_nodes) - GAMMA * T
    return g, np.linalg.solve(A, reward(g))


def monte_carlo_value(n_traj: int = 50_000, seed: int = MC_SEED, tol: float = 1e-10):
    """MC value at EVAL_GRID: n_traj / len(EVAL_GRID) discounted rollouts from each node."""
    rng = np.random.default_rng(seed)
    per = -(-n_traj // len(EVAL_GRID))  # ceil: at least n_traj trajectories
    s = np.repeat(EVAL_GRID, per)
    horizon = int(np.ceil(np.log(tol) / np.log(GAMMA)))
    ret = np.zeros_like(s)
    disc = 1.0
    for _ in range(horizon):
        ret += disc * reward(s)
        s = DRIFT * s + NOISE_STD * rng.standard_normal(s.shape)
        disc *= GAMMA
    ret = ret.reshape(len(EVAL_GRID), per)
    return ret.mean(axis=1), ret.std(axis=1, ddof=1) / np.sqrt(per), per * len(EVAL_GRID)


# --- methods and tuning grids (24 configurations each) ---------------------------------------
def _grids():
    from models.npdp import DSDP, KTD, LSTD, NPDP

    npdp = [dict(bandwidth=h, next_state_bandwidth=f * h) for h, f in
            itertools.product(np.geomspace(0.004, 0.04, 8), (1.0, 2.0, 4.0))]
    lstd = [dict(n_features=k, width_factor=w) for k, w in
            itertools.product((8, 10, 12, 15, 18, 22, 28, 35), (0.25, 0.5, 1.0))]
    ktd = [dict(bandwidth=h, regularization=lam) for h, lam in
           itertools.product(np.geomspace(0.02, 0.2, 6), (1e-3, 1e-2, 1e-1, 1.0))]
    dsdp = [dict(n_bins=b) for b in range(6, 54, 2)]
    return {
        "NPDP": (lambda c: NPDP(c["bandwidth"], GAMMA, p_method="grid",
                                next_state_bandwidth=c["next_state_bandwidth"]), npdp),
        "LSTD": (lambda c: LSTD(GAMMA, c["n_features"], width_factor=c["width_factor"],
                                ridge=1e-10, bounds=[0.0, 1.0]), lstd),
        "KTD": (lambda c: KTD(c["bandwidth"], GAMMA, regularization=c["regularization"]), ktd),
        "DSDP": (lambda c: DSDP(GAMMA, c["n_bins"], bounds=[0.0, 1.0]), dsdp),
        "NPDP (closed-form P approx.)": (
            lambda c: NPDP(c["bandwidth"], GAMMA, p_method="approx",
                           next_state_bandwidth=c["next_state_bandwidth"]), npdp),
    }


def errors(v_grid: np.ndarray, v_samp: np.ndarray, ref_grid: np.ndarray, ref_samp: np.ndarray):
    """(E_unif, E_samp, E_max) from predictions and reference values."""
    d = v_grid - ref_grid
    return float(np.mean(d**2)), float(np.mean((v_samp - ref_samp) ** 2)), float(np.abs(d).max())


_REF: dict = {}


def _init_worker(ref: dict) -> None:
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    _REF.update(ref)


def _run_trial(job):
    """Fit the given (method, config) list on one trial; errors vs both references + fit time."""
    seed, tasks = job
    s, r, ns = sample_trial(seed)
    grids = _grids()
    out = []
    for name, cfg in tasks:
        t0 = time.perf_counter()
        model = grids[name][0](cfg).fit(s, r, ns)
        fit_t = time.perf_counter() - t0
        vg, vs = model.value(EVAL_GRID[:, None]), model.value(s)
        e_dense = errors(vg, vs, _REF["dense_grid"], np.interp(s[:, 0], *_REF["dense"]))
        e_mc = errors(vg, vs, _REF["mc_grid"], np.interp(s[:, 0], EVAL_GRID, _REF["mc_grid"]))
        out.append((name, e_dense, e_mc, fit_t, vg if _REF.get("keep_curves") else None))
    return out


def _map(pool, fn, jobs, desc):
    from tqdm import tqdm

    it = pool.imap(fn, jobs) if pool is not None else map(fn, jobs)
    return list(tqdm(it, total=len(jobs), desc=desc, mininterval=1.0))


def run(n_eval: int, n_tune: int, processes: int, n_mc: int = 50_000, n_nodes: int = 3600):
    """Tune every method, evaluate it; return a results dict (also used by the notebook)."""
    t_start = time.perf_counter()
    g, v_dense = dense_grid_value(n_nodes)
    mc, mc_se, n_traj = monte_carlo_value(n_mc)
    ref = {"dense": (g, v_dense), "dense_grid": np.interp(EVAL_GRID, g, v_dense), "mc_grid": mc}
    grids = _grids()
    tune_seeds = np.random.SeedSequence(TUNE_SEED).spawn(n_tune)
    eval_seeds = np.random.SeedSequence(EVAL_SEED).spawn(n_eval)
    ctx = mp.get_context("fork")
    pool = ctx.Pool(processes, _init_worker, (ref,)) if processes > 1 else None
    if pool is None:
        _init_worker(ref)
    try:
        tasks = [(name, cfg) for name, (_, cfgs) in grids.items() for cfg in cfgs]
        tune = _map(pool, _run_trial, [(sd, tasks) for sd in tune_seeds], "tuning trials")
        score = {}
        for trial in tune:
            for k, (_name, e_dense, _, _, _) in enumerate(trial):
                score.setdefault(k, []).append(e_dense[0])
        best = {}
        for k, (name, cfg) in enumerate(tasks):
            m = float(np.mean(score[k]))
            if name not in best or m < best[name][1]:
                best[name] = (cfg, m)
        chosen = [(name, best[name][0]) for name in grids]
        _REF["keep_curves"] = False
        ev = _map(pool, _run_trial, [(sd, chosen) for sd in eval_seeds], "evaluation trials")
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    e_dense = {n: np.array([t[i][1] for t in ev]) for i, (n, _) in enumerate(chosen)}
    e_mc = {n: np.array([t[i][2] for t in ev]) for i, (n, _) in enumerate(chosen)}
    fit_t = {n: float(np.median([t[i][3] for t in ev])) for i, (n, _) in enumerate(chosen)}
    # curves of the first evaluation trial for the figure
    s0, r0, ns0 = sample_trial(eval_seeds[0])
    curves = {n: grids[n][0](cfg).fit(s0, r0, ns0).value(EVAL_GRID[:, None]).tolist()
              for n, cfg in chosen}
    return {
        "n_eval": n_eval, "n_tune": n_tune, "n_configs": {n: len(c) for n, (_, c) in
                                                          grids.items()},
        "n_mc_trajectories": n_traj, "mc_se_max": float(mc_se.max()),
        "mc_vs_dense_max_abs": float(np.abs(mc - ref["dense_grid"]).max()),
        "mc_vs_dense_max_z": float(np.max(np.abs(mc - ref["dense_grid"]) / mc_se)),
        "mc_vs_dense_mean_z2": float(np.mean(((mc - ref["dense_grid"]) / mc_se) ** 2)),
        "value_range": [float(v_dense.min()), float(np.interp(EVAL_GRID, g, v_dense).max())],
        "chosen": {n: {k: float(v) for k, v in cfg.items()} for n, cfg in chosen},
        "tuning_score": {n: best[n][1] for n in grids},
        "errors_mc": {n: e.tolist() for n, e in e_mc.items()},
        "errors_dense": {n: e.tolist() for n, e in e_dense.items()},
        "median_fit_seconds": fit_t,
        "curves": curves, "eval_grid": EVAL_GRID.tolist(), "mc_value": mc.tolist(),
        "dense_value": ref["dense_grid"].tolist(), "reward": reward(EVAL_GRID).tolist(),
        "wall_seconds": time.perf_counter() - t_start, "processes": processes,
    }


# --- statistics and report -------------------------------------------------------------------
def summary(errs: dict[str, list]) -> dict[str, dict[str, tuple[float, float]]]:
    """mean +- standard error of each metric per method."""
    out = {}
    for name, e in errs.items():
        e = np.asarray(e)
        out[name] = {m: (float(e[:, k].mean()), float(e[:, k].std(ddof=1) / np.sqrt(len(e))))
                     for k, m in enumerate(METRICS)}
    return out


def comparisons(errs: dict[str, list], base: str = "NPDP") -> list[dict]:
    """NPDP minus each other method, paired over trials and unpaired (both with 2-SE flags),
    plus the robust view: median paired difference, fraction of trials NPDP wins, sign test."""
    from scipy.stats import binomtest

    rows = []
    b = np.asarray(errs[base])
    for name, e in errs.items():
        if name == base:
            continue
        e = np.asarray(e)
        for k, m in enumerate(METRICS):
            d = b[:, k] - e[:, k]
            se_p = d.std(ddof=1) / np.sqrt(len(d))
            se_u = np.sqrt(b[:, k].var(ddof=1) / len(b) + e[:, k].var(ddof=1) / len(e))
            wins = int(np.sum(d < 0))
            p_sign = binomtest(wins, int(np.sum(d != 0)), 0.5).pvalue if np.any(d != 0) else 1.0
            rows.append({"other": name, "metric": m, "diff": float(d.mean()),
                         "se_paired": float(se_p), "se_unpaired": float(se_u),
                         "paired_2se": bool(abs(d.mean()) > 2 * se_p),
                         "unpaired_2se": bool(abs(d.mean()) > 2 * se_u),
                         "median_diff": float(np.median(d)),
                         "npdp_win_fraction": wins / len(d), "sign_test_p": float(p_sign)})
    return rows


def medians(errs: dict[str, list]) -> dict[str, dict[str, float]]:
    """Median, 90th percentile and maximum of each metric per method."""
    out = {}
    for name, e in errs.items():
        e = np.asarray(e)
        out[name] = {m: (float(np.median(e[:, k])), float(np.percentile(e[:, k], 90)),
                         float(e[:, k].max())) for k, m in enumerate(METRICS)}
    return out


def _fmt(ms: tuple[float, float]) -> str:
    return f"{ms[0]:.4f} ± {ms[1]:.4f}"


def _conditioning_notes(res: dict) -> list[str]:
    """Condition numbers of the LSTD / KTD linear systems in their worst and median trials."""
    from models.npdp import KTD, LSTD, rbf_features

    seeds = np.random.SeedSequence(EVAL_SEED).spawn(res["n_eval"])
    out = []
    for name in ("LSTD", "KTD"):
        e = np.asarray(res["errors_mc"][name])[:, 0]
        picks = list(np.argsort(e)[-3:][::-1]) + [int(np.argmin(np.abs(e - np.median(e))))]
        cfg = res["chosen"][name]
        conds = []
        for k in picks:
            s, r, ns = sample_trial(seeds[k])
            if name == "LSTD":
                m = LSTD(GAMMA, int(cfg["n_features"]), width_factor=cfg["width_factor"],
                         ridge=1e-10, bounds=[0.0, 1.0]).fit(s, r, ns)
                phi = rbf_features(s, m.centres_, m.widths_)
                A = phi.T @ (phi - GAMMA * rbf_features(ns, m.centres_, m.widths_))
            else:
                m = KTD(cfg["bandwidth"], GAMMA, regularization=cfg["regularization"])
                A = (m.fit(s, r, ns)._kernel(s, s) + cfg["regularization"] * np.eye(len(s))
                     - GAMMA * m._kernel(ns, s))
            conds.append(np.linalg.cond(A))
        worst = ", ".join(f"{e[k]:.3g}" for k in picks[:3])
        cstr = ", ".join(f"{c:.3g}" for c in conds[:3])
        out.append(f"- {name}'s worst three trials (E_unif {worst}) have condition numbers "
                   f"{cstr} of its "
                   f"non-symmetric linear system, against {conds[3]:.3g} in its median trial: "
                   "the outliers are near-singular solves. NPDP's row-stochastic P bounds "
                   "|theta| <= max|r| / (1 - gamma), so it cannot blow up.")
    return out


def findings(res: dict) -> list[str]:
    """Plain-language summary of which claims of the seed hold in this run."""
    mc, med = summary(res["errors_mc"]), medians(res["errors_mc"])
    main = [n for n in mc if n in SEED_TABLE]
    comps = comparisons(res["errors_mc"])
    out = []
    for m in METRICS:
        best_mean = min(main, key=lambda n: mc[n][m][0])
        best_med = min(main, key=lambda n: med[n][m][0])
        sig = [c["other"] for c in comps if c["metric"] == m and c["other"] in main
               and c["paired_2se"] and c["diff"] < 0]
        not_sig = [c["other"] for c in comps if c["metric"] == m and c["other"] in main
                   and not c["paired_2se"]]
        worse = [c["other"] for c in comps if c["metric"] == m and c["other"] in main
                 and c["paired_2se"] and c["diff"] > 0]
        won = [f"{c['other']} ({100 * c['npdp_win_fraction']:.0f}%)" for c in comps
               if c["metric"] == m and c["other"] in main and c["sign_test_p"] < 0.05
               and c["npdp_win_fraction"] > 0.5]
        lost = [f"{c['other']} (NPDP better in only {100 * c['npdp_win_fraction']:.0f}%)"
                for c in comps if c["metric"] == m and c["other"] in main
                and c["sign_test_p"] < 0.05 and c["npdp_win_fraction"] < 0.5]
        out.append(f"- {m}: lowest mean {best_mean}, lowest median {best_med}. NPDP's mean is "
                   f"lower by more than 2 SE than: {', '.join(sig) or 'none'}; within 2 SE of: "
                   f"{', '.join(not_sig) or 'none'}; higher by more than 2 SE than: "
                   f"{', '.join(worse) or 'none'}. Trial by trial (sign test p < 0.05) NPDP is "
                   f"better in most trials than {', '.join(won) or 'none'} and worse in most "
                   f"trials than {', '.join(lost) or 'none'}.")
    out += _conditioning_notes(res)
    worst_mean = {m: max(main, key=lambda n: mc[n][m][0]) for m in METRICS}
    out.append("- Seed ordering (NPDP best, DSDP worst on all three): worst mean here is "
               + ", ".join(f"{m} {n}" for m, n in worst_mean.items()) + ".")
    return out


def write_markdown(res: dict, path: Path, command: str) -> str:
    mc, dn = summary(res["errors_mc"]), summary(res["errors_dense"])
    lines = [
        "## NPDP policy evaluation: seed Table 5.1 / Fig. 5.1", "",
        f"Command: `{command}` ({res['wall_seconds']:.0f} s wall, {res['processes']} processes).",
        "",
        f"System s' = {DRIFT} s + w, w ~ N(0, {NOISE_STD}^2), gamma = {GAMMA} (not given in the "
        "seed: our choice), reward = sum of three Gaussians (centres "
        f"{REWARD_CENTRES.tolist()}, widths {REWARD_WIDTHS.tolist()}, heights "
        f"{REWARD_HEIGHTS.tolist()}; fixed before any method was run, commit 34b326a). "
        f"{N_SAMPLES} samples per trial (s ~ U[0, 1], one next state each), {res['n_eval']} "
        f"evaluation trials. True value range on [0, 1]: up to {res['value_range'][1]:.2f}.", "",
        f"Ground truth: Monte Carlo with {res['n_mc_trajectories']} trajectories (max SE per grid "
        f"point {res['mc_se_max']:.4f}); exact dense-grid solution as a check: max |MC - grid| = "
        f"{res['mc_vs_dense_max_abs']:.4f} ({res['mc_vs_dense_max_z']:.1f} MC standard errors at "
        f"worst over {len(EVAL_GRID)} points; mean squared z = {res['mc_vs_dense_mean_z2']:.2f}, "
        "1 if they agree up to MC noise).",
        "",
        f"Tuning: each method gets the same budget, {res['n_configs']['NPDP']} configurations "
        f"scored by mean E_unif (vs the dense-grid value) on {res['n_tune']} tuning trials from a "
        "seed stream disjoint from the evaluation trials. Chosen:", "",
    ]
    for name, cfg in res["chosen"].items():
        cfg_s = ", ".join(f"{k} = {v:.4g}" for k, v in cfg.items())
        lines.append(f"- {name}: {cfg_s} (tuning E_unif {res['tuning_score'][name]:.4f}; "
                     f"median fit {1e3 * res['median_fit_seconds'][name]:.1f} ms)")
    lines += ["", "Mean ± standard error over the evaluation trials, errors against the Monte "
              "Carlo ground truth (as the seed), beside the seed's Table 5.1:", "",
              "| method | E_unif | E_samp | E_max | seed E_unif | seed E_samp | seed E_max |",
              "|---|---|---|---|---|---|---|"]
    for name, st in mc.items():
        seed = SEED_TABLE.get(name)
        seed_s = " | ".join(_fmt(x) for x in seed) if seed else "- | - | -"
        lines.append(f"| {name} | " + " | ".join(_fmt(st[m]) for m in METRICS) + f" | {seed_s} |")
    lines += ["", "The error distributions are skewed (a few trials with very large errors can "
              "dominate a mean), so here are median / 90th percentile / maximum over the "
              "evaluation trials (vs Monte Carlo):", "",
              "| method | E_unif | E_samp | E_max |", "|---|---|---|---|"]
    for name, st in medians(res["errors_mc"]).items():
        lines.append(f"| {name} | " + " | ".join(
            f"{st[m][0]:.4f} / {st[m][1]:.4f} / {st[m][2]:.3g}" for m in METRICS) + " |")
    lines += ["", "Against the exact dense-grid solution:", "",
              "| method | E_unif | E_samp | E_max |", "|---|---|---|---|"]
    for name, st in dn.items():
        lines.append(f"| {name} | " + " | ".join(_fmt(st[m]) for m in METRICS) + " |")
    lines += ["", "NPDP minus each other method (vs Monte Carlo; negative = NPDP better); "
              "'>2SE' marks differences larger than two standard errors (paired over the same "
              "trials / unpaired):", "",
              "| other | metric | NPDP - other (mean) | SE paired | SE unpaired | >2SE paired | "
              ">2SE unpaired | median paired diff | NPDP better in | sign test p |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for c in comparisons(res["errors_mc"]):
        lines.append(f"| {c['other']} | {c['metric']} | {c['diff']:+.4f} | {c['se_paired']:.4f}"
                     f" | {c['se_unpaired']:.4f} | {'yes' if c['paired_2se'] else 'no'} | "
                     f"{'yes' if c['unpaired_2se'] else 'no'} | {c['median_diff']:+.4f} | "
                     f"{100 * c['npdp_win_fraction']:.0f}% | {c['sign_test_p']:.2g} |")
    lines += ["", "Findings (generated from the numbers above):", ""] + findings(res) + [
        "", "![value functions](npdp_table51.png)", ""]
    text = "\n".join(lines)
    path.write_text(text)
    return text


def plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.asarray(res["eval_grid"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    panels = (("NPDP", "LSTD"), ("KTD", "DSDP"))
    colours = {"NPDP": "tab:red", "LSTD": "tab:green", "KTD": "tab:orange", "DSDP": "tab:purple"}
    for ax, names in zip(axes, panels, strict=True):
        ax.plot(x, res["reward"], "k", lw=1.5, label="reward")
        ax.plot(x, res["mc_value"], color="tab:blue", lw=2.5, label="value (Monte Carlo)")
        for n in names:
            ax.plot(x, res["curves"][n], color=colours[n], lw=1.5, label=n)
        ax.set_xlabel("state s")
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("value / reward")
    fig.suptitle("Value functions from one trial of 500 samples (cf. seed Fig. 5.1)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 evaluation and 5 tuning trials")
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--n-eval", type=int, default=None)
    parser.add_argument("--n-tune", type=int, default=None)
    parser.add_argument("--report-only", action="store_true",
                        help="rewrite the markdown and figure from the existing JSON")
    args = parser.parse_args()
    n_eval = args.n_eval or (20 if args.quick else 500)
    n_tune = args.n_tune or (5 if args.quick else 20)
    RESULTS.mkdir(parents=True, exist_ok=True)
    stem = "npdp_table51_quick" if args.quick else "npdp_table51"
    if args.report_only:
        res = json.loads((RESULTS / f"{stem}.json").read_text())
    else:
        res = run(n_eval, n_tune, args.processes)
    command = "python benchmarks/npdp_table51.py" + (" --quick" if args.quick else "")
    plot(res, RESULTS / f"{stem}.png")
    text = write_markdown(res, RESULTS / f"{stem}.md", command)
    if args.quick:
        text = text.replace("npdp_table51.png", f"{stem}.png")
        (RESULTS / f"{stem}.md").write_text(text)
    keys = ("summary_mc", "summary_dense", "medians_mc", "comparisons_mc", "seed_table")
    summ = {"summary_mc": summary(res["errors_mc"]), "summary_dense": summary(res["errors_dense"]),
            "medians_mc": medians(res["errors_mc"]),
            "comparisons_mc": comparisons(res["errors_mc"]), "seed_table": SEED_TABLE,
            **{k: v for k, v in res.items() if k not in keys}}
    (RESULTS / f"{stem}.json").write_text(json.dumps(summ, indent=1))
    print(text)


if __name__ == "__main__":
    main()
