"""DMPs side by side with movement_primitives: imitation error and rollout speed.

Measured in one run on the same 7-D demonstration (1 s, 1 ms samples, minimum-jerk reach plus a
smooth excursion per dimension):

- imitation: RMS error of each model's rollout from the demonstrated start to the demonstrated
  goal, relative to the movement amplitude (max over dimensions); both with 30 weights per
  dimension and the same gains (alpha_y = 25, beta_y = 6.25);
- generalisation: final error and velocity for 1000 random new goals;
- speed: ``DMP.rollout_batch`` for 1000 rollouts x 7 dims x 1000 steps (random goals) against a
  Python loop of ``movement_primitives.dmp.DMP.open_loop`` (its default ``rk4-cython`` stepper)
  over the same goals; medians of repeated runs;
- the per-update cost of ``DmpTrajectorySource`` inside a Drake simulation;
- episodic REPS on a via-point task whose optimum is known in closed form (``ViaPointTask``);
- retiming: toppra through ``models.dmp`` against Drake's ``Toppra`` on the same C2 path.

Usage: ``python benchmarks/dmp_benchmark.py [--quick] [--output-dir DIR]`` (``--quick``: 100
open_loop calls, extrapolated to 1000, and fewer repetitions). Writes ``dmp_benchmark.md``,
``.json`` and ``.png`` to ``benchmarks/results`` (or ``DIR``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from models.dmp import (  # noqa: E402
    DMP,
    EpisodicREPS,
    ViaPointTask,
    minimum_jerk,
    retime_joint_path,
)

RESULTS = Path(__file__).resolve().parent / "results"
N_DIMS, N_WEIGHTS, DT, DURATION = 7, 30, 1e-3, 1.0


def demonstration() -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, DURATION + 0.5 * DT, DT)
    rng = np.random.default_rng(0)
    y0 = rng.uniform(-0.5, 0.5, N_DIMS)
    g = y0 + rng.uniform(0.2, 0.6, N_DIMS) * rng.choice([-1, 1], N_DIMS)
    s = t / DURATION
    bump = (s**3 * (1 - s) ** 3)[:, None] * rng.uniform(-4.0, 4.0, N_DIMS)
    return t, minimum_jerk(t, y0, g, DURATION) + bump


def imitation(t: np.ndarray, Y: np.ndarray, mp_dmp_cls) -> dict:
    amp = np.ptp(Y, axis=0)
    ours = DMP(N_DIMS, n_basis=N_WEIGHTS).fit(t, Y)
    _, Yo, _, _ = ours.rollout(dt=DT)
    theirs = mp_dmp_cls(N_DIMS, execution_time=DURATION, dt=DT, n_weights_per_dim=N_WEIGHTS)
    theirs.imitate(t, Y)
    theirs.configure(start_y=Y[0], goal_y=Y[-1])
    _, Ym = theirs.open_loop()
    n = min(len(Ym), len(Y))
    return {
        "ours_rms_rel": float(np.max(np.sqrt(np.mean((Yo - Y) ** 2, axis=0)) / amp)),
        "mp_rms_rel": float(np.max(np.sqrt(np.mean((Ym[:n] - Y[:n]) ** 2, axis=0)) / amp)),
        "ours": Yo, "mp": Ym, "ours_model": ours, "mp_model": theirs,
    }  # fmt: skip


def speed(ours: DMP, theirs, goals: np.ndarray, n_loop: int, repeats: int) -> dict:
    t_batch, t_full, load = [], [], []
    for _ in range(repeats):
        load.append(os.getloadavg()[0])
        start = time.perf_counter()  # positions only, what open_loop returns
        _, Yb, _, _ = ours.rollout_batch(duration=DURATION - DT, dt=DT, goal=goals,
                                         derivatives=False)  # fmt: skip
        t_batch.append(time.perf_counter() - start)
        start = time.perf_counter()  # with velocities and accelerations
        _, Yf, _, _ = ours.rollout_batch(duration=DURATION - DT, dt=DT, goal=goals)
        t_full.append(time.perf_counter() - start)
        del Yf
    assert Yb.shape == (len(goals), 1000, N_DIMS)
    t_loop = []
    for _ in range(max(1, repeats // 3)):
        start = time.perf_counter()
        for g in tqdm(goals[:n_loop], desc="movement_primitives open_loop", leave=False):
            theirs.configure(goal_y=g)
            theirs.open_loop()
        t_loop.append((time.perf_counter() - start) * len(goals) / n_loop)
    final_err = np.abs(Yb[:, -1] - goals) / np.maximum(np.abs(goals - ours.y0_), 1e-9)
    return {
        "batch_s_median": float(np.median(t_batch)), "batch_s_all": t_batch,
        "batch_with_derivatives_s_median": float(np.median(t_full)),
        "batch_with_derivatives_s_all": t_full, "load_average_1min": load,
        "loop_s_median": float(np.median(t_loop)), "loop_s_all": t_loop,
        "loop_calls_timed": n_loop, "ratio": float(np.median(t_loop) / np.median(t_batch)),
        "final_error_at_T_rel_median": float(np.median(final_err)),
    }  # fmt: skip


def generalisation(ours: DMP, goals: np.ndarray) -> dict:
    _, Y, Yd, _ = ours.rollout_batch(duration=2 * DURATION, dt=0.002, goal=goals)
    amp = np.linalg.norm(goals - ours.y0_, axis=1)
    return {
        "final_error_rel_max": float(np.max(np.linalg.norm(Y[:, -1] - goals, axis=1) / amp)),
        "final_speed_max": float(np.max(np.linalg.norm(Yd[:, -1], axis=1))),
    }


def source_update_cost(n_updates: int) -> dict:
    from pydrake.systems.analysis import Simulator

    from models.dmp import Demonstration, Primitive
    from systems.sequencing import DmpTrajectorySource

    t = np.linspace(0, 1, 401)
    box = np.array([0.6, 0.0, 0.8, 1.0, 0.0, 0.0, 0.0])
    q = np.tile([0.0, 1.0, 0.0, 0.0], (len(t), 1))
    demo = Demonstration(t, {
        "left_hand": np.column_stack([minimum_jerk(t, [0.3, 0.3, 1.0], [0.5, 0.15, 0.85], 1), q]),
        "right_hand": np.column_stack([minimum_jerk(t, [0.3, -0.3, 1.0], [0.5, -0.15, 0.85], 1),
                                       q]),
    }, box)  # fmt: skip
    results = {}
    for period in (0.001, 0.01):
        tau = 1.5 * n_updates * period  # the primitive runs during every timed update
        source = DmpTrajectorySource([Primitive.learn("reach", demo, tau=tau)],
                                     control_period=period)  # fmt: skip
        sim = Simulator(source)
        ctx = sim.get_mutable_context()
        source.GetInputPort("object.pose").FixValue(ctx, box)
        source.GetInputPort("left_hand.pose").FixValue(ctx, demo.hand_poses["left_hand"][0])
        source.GetInputPort("right_hand.pose").FixValue(ctx, demo.hand_poses["right_hand"][0])
        source.GetInputPort("primitive.index").FixValue(ctx, [0.0])
        source.GetInputPort("primitive.trigger").FixValue(ctx, [1.0])
        sim.Initialize()
        start = time.perf_counter()
        sim.AdvanceTo(n_updates * period)
        elapsed = time.perf_counter() - start
        results[f"{period * 1000:g}ms"] = {
            "us_per_update": 1e6 * elapsed / n_updates,
            "realtime_factor": n_updates * period / elapsed,
        }
    return results


def reps_curve(seeds: int) -> dict:
    task = ViaPointTask()
    curves, times = [], []
    for seed in tqdm(range(seeds), desc="REPS seeds", leave=False):
        start = time.perf_counter()
        reps = EpisodicREPS(epsilon=0.5, n_samples=100, n_iterations=50,
                            init_std=np.linalg.norm(task.w_star - task.w0), random_state=seed)
        reps.fit(task, task.w0)
        times.append(time.perf_counter() - start)
        curves.append(reps.mean_returns_)
    curves = np.array(curves)
    gap = (task.r_star - curves[:, -1]) / abs(task.r_star)
    return {"r_star": float(task.r_star), "r_init": float(curves[0, 0]),
            "final_gap_rel": gap.tolist(), "seconds_per_run": float(np.median(times)),
            "curves": curves}  # fmt: skip


def retiming(grid_points: int) -> dict:
    from pydrake.multibody.optimization import Toppra
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.trajectories import PiecewisePolynomial

    from models.dmp import joint_limits_from_plant
    from sdf import model_path

    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(model_path("arm.sdf")))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base"))
    plant.Finalize()
    lim = joint_limits_from_plant(plant, np.array([8.0, 8.0, 10.0, 10.0, 12.0, 15.0, 15.0]))
    rng = np.random.default_rng(7)
    home = np.array([0.0, 0.6, 0.0, -1.75, 0.0, 1.0, 0.0])
    W = np.clip(home + np.cumsum(rng.normal(scale=0.25, size=(20, 7)), axis=0), -1.6, 1.6)
    start = time.perf_counter()
    ours = retime_joint_path(W, lim["velocity"], lim["acceleration"], grid_points=grid_points)
    t_ours = time.perf_counter() - start
    _, _, qd, qdd = ours.sample_uniform(5e-4)
    path = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        ours.path_s, W.T, np.zeros((7, 1)), np.zeros((7, 1)))
    start = time.perf_counter()
    drake = Toppra(path, plant, np.linspace(0, 1, grid_points))
    drake.AddJointVelocityLimit(-lim["velocity"], lim["velocity"])
    drake.AddJointAccelerationLimit(-lim["acceleration"], lim["acceleration"])
    s_of_t = drake.SolvePathParameterization()
    t_drake = time.perf_counter() - start
    return {"waypoints": len(W), "grid_points": grid_points,
            "duration_ours_s": ours.duration, "duration_drake_s": s_of_t.end_time(),
            "solve_ours_s": t_ours, "solve_drake_s": t_drake, "limit_scale": ours.scale,
            "peak_velocity_ratio": float(np.max(np.abs(qd) / lim["velocity"])),
            "peak_acceleration_ratio": float(np.max(np.abs(qdd) / lim["acceleration"])),
            }  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    args = parser.parse_args()
    out = args.output_dir
    from movement_primitives.dmp import DMP as MpDMP

    n_loop = 100 if args.quick else 1000
    repeats = 3 if args.quick else 7
    t, Y = demonstration()
    im = imitation(t, Y, MpDMP)
    rng = np.random.default_rng(1)
    goals = Y[-1] + rng.normal(scale=0.2, size=(1000, N_DIMS))
    sp = speed(im["ours_model"], im["mp_model"], goals, n_loop, repeats)
    gen = generalisation(im["ours_model"], goals)
    src = source_update_cost(500 if args.quick else 2000)
    reps = reps_curve(3 if args.quick else 10)
    ret = retiming(1000)

    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for d in range(3):
        axes[0].plot(t, Y[:, d], "k", lw=3, alpha=0.3, label="demonstration" if d == 0 else None)
        axes[0].plot(t, im["ours"][:, d], "C0", label="models.dmp" if d == 0 else None)
        axes[0].plot(np.arange(len(im["mp"])) * DT, im["mp"][:, d], "C1--",
                     label="movement_primitives" if d == 0 else None)  # fmt: skip
    axes[0].set(title="imitation (3 of 7 dims)", xlabel="t [s]", ylabel="y")
    axes[0].legend()
    axes[1].bar(["models.dmp\nrollout_batch", "movement_primitives\nopen_loop loop"],
                [sp["batch_s_median"], sp["loop_s_median"]], color=["C0", "C1"])  # fmt: skip
    axes[1].set(title=f"1000 rollouts x 7 dims x 1000 steps (ratio {sp['ratio']:.0f}x)",
                ylabel="seconds", yscale="log")  # fmt: skip
    curves = reps["curves"]
    axes[2].plot(curves.T, color="C2", alpha=0.4)
    axes[2].axhline(reps["r_star"], color="k", ls="--", label="known optimum")
    axes[2].axhline(reps["r_star"] * 1.05, color="k", ls=":", label="5% band")
    axes[2].set(title="episodic REPS, via-point task", xlabel="iteration",
                ylabel="return of the mean", ylim=(reps["r_init"] * 1.05, 0))  # fmt: skip
    axes[2].legend()
    fig.tight_layout()
    fig.savefig(out / "dmp_benchmark.png", dpi=110)

    command = "python benchmarks/dmp_benchmark.py" + (" --quick" if args.quick else "")
    data = {
        "command": command, "machine": platform.platform(), "python": platform.python_version(),
        "imitation": {k: im[k] for k in ("ours_rms_rel", "mp_rms_rel")},
        "speed": sp, "generalisation": gen, "source_update": src,
        "reps": {k: v for k, v in reps.items() if k != "curves"}, "retiming": ret,
    }  # fmt: skip
    (out / "dmp_benchmark.json").write_text(json.dumps(data, indent=2))
    gaps = np.array(reps["final_gap_rel"])
    lines = [
        "# DMPs: imitation, rollout speed, DMP source, policy search, retiming",
        "",
        f"Command: `{command}` ({platform.platform()}, Python {platform.python_version()}).",
        "Same 7-D demonstration (1 s at 1 ms: minimum-jerk reach plus a smooth excursion), 30",
        "weights per dimension and alpha_y = 25, beta_y = 6.25 for both libraries.",
        "",
        "| measure | models.dmp | movement_primitives |",
        "|---|---|---|",
        f"| imitation RMS / amplitude (max over dims) | {im['ours_rms_rel']:.2e} | "
        f"{im['mp_rms_rel']:.2e} |",
        f"| 1000 rollouts x 7 dims x 1000 steps, positions [s] (median) | "
        f"{sp['batch_s_median']:.3f} (`rollout_batch(derivatives=False)`) | "
        f"{sp['loop_s_median']:.2f} (loop of `open_loop`"
        + (f", {n_loop} calls timed and scaled x{1000 // n_loop}" if n_loop < 1000 else "")
        + ") |",
        f"| the same with velocities and accelerations [s] (median) | "
        f"{sp['batch_with_derivatives_s_median']:.3f} | - |",
        f"| speed ratio (same run) | {sp['ratio']:.0f}x | 1x |",
        "",
        f"Targets: batch <= 0.5 s: **{'met' if sp['batch_s_median'] <= 0.5 else 'NOT met'}**"
        f" ({sp['batch_s_median']:.3f} s); >= 10x faster: "
        f"**{'met' if sp['ratio'] >= 10 else 'NOT met'}** ({sp['ratio']:.0f}x).",
        "",
        "Generalisation to 1000 random goals (2 s): max final error "
        f"{gen['final_error_rel_max']:.1e} of the start-goal distance, max final speed "
        f"{gen['final_speed_max']:.1e} units/s.",
        "",
        "`DmpTrajectorySource` per periodic update inside a Drake simulation (2 hands, a "
        "two-hand primitive running during every update): "
        + ", ".join(f"{k}: {v['us_per_update']:.0f} us/update ({v['realtime_factor']:.0f}x "
                    "real time)" for k, v in src.items()) + ".",
        "",
        f"Episodic REPS (epsilon 0.5, 100 episodes/iteration, 50 iterations, {len(gaps)} seeds) on "
        f"the via-point task: return {reps['r_init']:.2f} -> within "
        f"{100 * gaps.max():.2f}% of the known optimum {reps['r_star']:.3f} (worst seed; median "
        f"{100 * np.median(gaps):.2f}%), {reps['seconds_per_run']:.2f} s per run.",
        "",
        f"Retiming ({ret['waypoints']} iiwa-like waypoints, {ret['grid_points']} grid points, "
        f"C2 spline, sdf/arm.sdf limits): toppra {ret['duration_ours_s']:.4f} s in "
        f"{1000 * ret['solve_ours_s']:.0f} ms vs Drake Toppra {ret['duration_drake_s']:.4f} s in "
        f"{1000 * ret['solve_drake_s']:.0f} ms; dense (0.5 ms) peaks "
        f"{ret['peak_velocity_ratio']:.3f} x velocity limit, {ret['peak_acceleration_ratio']:.3f} x"
        f" acceleration limit (limit scale {ret['limit_scale']:.3f}).",
        "",
        "![DMP benchmark](dmp_benchmark.png)",
        "",
        "## Details",
        "",
        "Batch rollout times of every run [s]: "
        f"{', '.join(f'{x:.3f}' for x in sp['batch_s_all'])}. 1-minute load average of the "
        "2-core machine during the timed runs: "
        f"{min(sp['load_average_1min']):.1f}-{max(sp['load_average_1min']):.1f} (other jobs"
        " running; timings scale with it).",
    ]
    (out / "dmp_benchmark.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
