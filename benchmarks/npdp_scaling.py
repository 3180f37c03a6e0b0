"""NPDP.fit cost: time and peak memory for n = 500 ... 20 000 samples (dense and sparse paths).

Data: the Table 5.1 task (``models.npdp.LinearGaussianTask``: ``s' = 0.95 s + w``,
``s ~ U[0, 1]``, the benchmark reward). The
bandwidth follows the usual KDE rate ``h(n) = h_500 (500 / n)^(1/5)`` with ``h_500 = 0.01``
(about what the Table 5.1 tuning picks at n = 500), ``next_state_bandwidth = h``. Every
measurement runs in a fresh subprocess with one BLAS thread: fit time is the median of several
fits (fewer for large n), peak memory is (a) the ``tracemalloc`` peak of one extra fit (numpy
allocations included) and (b) the process's peak RSS (``resource.getrusage``) minus its RSS
before fitting. Targets: n = 500 fit <= 10 ms median; n = 20 000 on the sparse path
<= 20 s and <= 2 GB peak.

Usage: ``python benchmarks/npdp_scaling.py [--quick] [--output-dir DIR] [--report-only]``;
writes ``npdp_scaling.md``, ``.json`` and ``.png`` to ``benchmarks/results`` (or ``DIR``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
H500 = 0.01
LOAD = [0.0, 0.0]

_CHILD = r"""
import json, resource, time, tracemalloc
import numpy as np
from models.npdp import NPDP, LinearGaussianTask
n, solver, p_method, repeats = {n}, {solver!r}, {p_method!r}, {repeats}
h = {h500} * (500 / n) ** 0.2
task = LinearGaussianTask()
s, r, ns = task.sample_trial(np.random.SeedSequence(n), n)
make = lambda: NPDP(h, task.gamma, next_state_bandwidth=h, solver=solver, p_method=p_method,
                    dense_max_n=10**9 if solver == "dense" else 3000)
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
times = []
for _ in range(repeats):
    t0 = time.perf_counter()
    m = make().fit(s, r, ns)
    times.append(time.perf_counter() - t0)
rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
del m
tracemalloc.start()
m = make().fit(s, r, ns)
peak = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
nnz = int(m.P_.nnz) if hasattr(m.P_, "nnz") else int(m.P_.size)
print(json.dumps(dict(n=n, solver=m.solver_, p_method=p_method, bandwidth=h,
                      median_s=float(np.median(times)), min_s=float(np.min(times)),
                      repeats=repeats, tracemalloc_peak_mb=peak / 2**20,
                      rss_increase_mb=(rss1 - rss0) / 1024, rss_peak_mb=rss1 / 1024,
                      nnz_P=nnz, iterations=int(m.n_solver_iter_))))
"""


def measure(n: int, solver: str, p_method: str, repeats: int) -> dict:
    code = _CHILD.format(n=n, solver=solver, p_method=p_method, repeats=repeats, h500=H500)
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def plan(quick: bool) -> list[tuple[int, str, str, int]]:
    if quick:
        return [(500, "dense", "grid", 5), (500, "dense", "quadrature", 5),
                (2000, "dense", "grid", 2), (2000, "sparse", "grid", 2),
                (2000, "sparse", "quadrature", 2), (5000, "sparse", "grid", 1)]
    rows = [(500, "dense", m, 31) for m in ("grid", "quadrature", "approx")]
    rows += [(500, "sparse", "grid", 11), (500, "sparse", "quadrature", 11)]
    for n in (1000, 2000, 5000):
        rep = 7 if n < 5000 else 3
        rows += [(n, "dense", "grid", rep), (n, "sparse", "grid", rep),
                 (n, "sparse", "quadrature", rep)]
    rows += [(10_000, "sparse", "grid", 3), (10_000, "sparse", "quadrature", 1),
             (20_000, "sparse", "grid", 3), (20_000, "sparse", "quadrature", 1)]
    return rows


def write(rows: list[dict], command: str, path: Path, wall: float, figure: str) -> str:
    """The report: the targets, the figure, then the measured rows and the paths (details)."""
    lines = ["# NPDP fit cost: time and memory vs n", "",
             f"Command: `{command}` ({wall:.0f} s wall; 1-minute load average "
             f"{LOAD[0]:.1f} at the start and {LOAD[1]:.1f} at the end, on 2 cores: medians are "
             "inflated by other processes, minima are closer to the unloaded cost). "
             "Each row is a fresh subprocess with one "
             "BLAS thread; data and bandwidth rule in the script docstring "
             f"(h(n) = {H500} (500/n)^(1/5)). The machine is shared (2 cores), so times are "
             "noisy; ratios between rows were measured in the same run.", ""]
    small = [r for r in rows if r["n"] == 500]
    big = [r for r in rows if r["n"] == 20_000]
    if small:
        default = [r for r in small if r["solver"] == "sparse" and r["p_method"] == "grid"]
        best = default[0] if default else min(small, key=lambda r: r["median_s"])
        lines.append(f"- n = 500, default path (`NPDP(h, gamma)`: auto = {best['solver']}/"
                     f"{best['p_method']}): {1e3 * best['median_s']:.1f} ms median, "
                     f"{1e3 * best['min_s']:.1f} ms fastest of {best['repeats']}; target <= 10 ms "
                     f"median: {'met' if best['median_s'] <= 0.010 else 'NOT met'} at this load.")
    for b in big:
        mem = max(b["tracemalloc_peak_mb"], b["rss_increase_mb"])
        lines.append(f"- n = 20 000 (sparse, {b['p_method']}): {b['median_s']:.1f} s, peak "
                     f"{mem:.0f} MB; target <= 20 s and <= 2048 MB: "
                     f"{'met' if b['median_s'] <= 20 and mem <= 2048 else 'NOT met'}.")
    for pm in ("grid", "quadrature"):
        sparse = sorted((r for r in rows if r["solver"] == "sparse" and r["p_method"] == pm),
                        key=lambda r: r["n"])
        if len(sparse) >= 2:
            a, z = sparse[0], sparse[-1]
            k = np.log(z["median_s"] / a["median_s"]) / np.log(z["n"] / a["n"])
            km = np.log(z["nnz_P"] / a["nnz_P"]) / np.log(z["n"] / a["n"])
            lines.append(f"- Sparse/{pm} growth from n = {a['n']} to {z['n']}: time ~ n^{k:.2f},"
                         f" stored entries ~ n^{km:.2f}.")
    lines += ["", "Paths: *dense/grid* forms the dense P = Psi W (shared trapezoid grid, BLAS) "
              "and solves by LU; *sparse/grid* keeps P factored as sparse Psi (n x nodes) times "
              "sparse truncated W (nodes x n), so nnz counts both factors, and solves by "
              "matrix-free BiCGSTAB; *sparse/quadrature* (the general-dimension path) forms a "
              "CSR P from 8 Gauss-Hermite points per sample with kernels cut at 4 bandwidths. "
              "With h ~ n^-1/5 the neighbours per kernel grow as n^0.8, so a formed P has "
              "~n^1.8 entries while the factored one grows ~n^0.8-1.", "",
              f"![fit cost]({figure})", "", "## Details", "",
              "### Every measured configuration", "",
              "| n | path | P integration | bandwidth | fit median (s) | fit min (s) | repeats | "
              "tracemalloc peak (MB) | RSS increase (MB) | nnz(P) | Krylov iters |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['n']} | {r['solver']} | {r['p_method']} | {r['bandwidth']:.4f} | "
                     f"{r['median_s']:.4f} | {r['min_s']:.4f} | {r['repeats']} | "
                     f"{r['tracemalloc_peak_mb']:.1f} | {r['rss_increase_mb']:.1f} | "
                     f"{r['nnz_P']} | {r['iterations']} |")
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    return text


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    styles = {("dense", "grid"): "o-", ("sparse", "grid"): "^-", ("sparse", "quadrature"): "s-"}
    for (solver, pm), style in styles.items():
        sel = sorted((r for r in rows if r["solver"] == solver and r["p_method"] == pm),
                     key=lambda r: r["n"])
        if not sel:
            continue
        n = [r["n"] for r in sel]
        axes[0].loglog(n, [r["median_s"] for r in sel], style, label=f"{solver} / {pm}")
        axes[1].loglog(n, [max(r["tracemalloc_peak_mb"], 1e-3) for r in sel], style,
                       label=f"{solver} / {pm}")
    axes[0].set_ylabel("fit time (s, median)")
    axes[1].set_ylabel("tracemalloc peak (MB)")
    for ax in axes:
        ax.set_xlabel("n samples")
        ax.grid(alpha=0.3, which="both")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="n <= 5000, few repeats")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    parser.add_argument("--report-only", action="store_true",
                        help="rewrite the markdown and figure from the existing JSON")
    args = parser.parse_args()
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    stem = "npdp_scaling_quick" if args.quick else "npdp_scaling"
    if args.report_only:
        saved = json.loads((out / f"{stem}.json").read_text())
        rows, wall = saved["rows"], saved["wall_seconds"]
        LOAD[:] = saved["load_average"]
    else:
        from tqdm import tqdm

        start = time.perf_counter()
        LOAD[0] = os.getloadavg()[0]
        rows = [measure(*p) for p in tqdm(plan(args.quick), desc="fit-cost runs")]
        LOAD[1] = os.getloadavg()[0]
        wall = time.perf_counter() - start
    command = "python benchmarks/npdp_scaling.py" + (" --quick" if args.quick else "")
    plot(rows, out / f"{stem}.png")
    text = write(rows, command, out / f"{stem}.md", wall, f"{stem}.png")
    (out / f"{stem}.json").write_text(json.dumps({"rows": rows, "h500": H500,
                                                  "wall_seconds": wall, "load_average": LOAD},
                                                 indent=1))
    print(text)


if __name__ == "__main__":
    main()
