"""The ``multiphase`` command line: the learned task system end to end, and its parts.

``multiphase demo`` is the main job: scripted demonstrations (generated once, then cached),
learning the phase model, the primitive library and the task policies (cached too), then the
lift task with the box on the left and on the right and the push-left task once, printed and
recorded as a Meshcat replay. ``learn``, ``run`` and ``evaluate`` are its steps one at a time;
``teach`` plays one scripted demonstration.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["main"]


def _number(kind: type = float, low: float | None = None, high: float | None = None,
            low_inclusive: bool = True):
    """An argparse ``type``: a finite number of ``kind`` in range, else a one-line error."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if kind is int else 'a number'}, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if low is not None and (value < low or (not low_inclusive and value == low)):
            raise argparse.ArgumentTypeError(f"must be {'>=' if low_inclusive else '>'} {low:g}, "
                                             f"got {text!r}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"must be <= {high:g}, got {text!r}")
        return value

    parse.__name__ = kind.__name__
    return parse


_SEED = _number(int, 0, 2**32 - 1)


def _check_output(path: str, what: str, folder: bool = False) -> None:
    """Refuse an output path that cannot be written, before any work; create its folder."""
    target = Path(path)
    if folder:
        if target.exists() and not target.is_dir():
            raise ValueError(f"{what} {path} exists and is not a folder")
        parent = target
    else:
        if target.is_dir():
            raise ValueError(f"{what} {path} is a folder, expected a file name")
        if target.exists() and not os.access(target, os.W_OK):
            raise ValueError(f"{what} {path} exists and is not writable")
        parent = target.parent
    existing = parent
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"{what} {path}: {existing} is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {path}: folder {existing} is not writable")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"{what} {path}: cannot create folder {parent} ({exc})") from exc


def _check_args(args: argparse.Namespace) -> None:
    """Check the paths a command reads and writes before it starts any work."""
    for attr, what in (("record", "--record"), ("json", "--json"), ("save", "--save"),
                       ("out", "--out")):
        value = getattr(args, attr, None)
        if value:
            _check_output(value, "output" if args.command == "demonstrations" else what,
                          folder=args.command == "demonstrations")
    model = getattr(args, "model", None)
    if model and not Path(model).is_file():
        raise ValueError(f"--model {model}: no such file")
    if args.command == "learn" and not Path(args.demonstrations).is_dir():
        raise ValueError(f"demonstrations {args.demonstrations}: no such folder")
    if args.command == "simulate":
        from diagrams.scenario import load_scenario

        load_scenario(args.scenario)


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from diagrams.scenario import scenario_names

    print("\n".join(scenario_names()))
    return 0


def _meshcat_showing_both_arms():
    from pydrake.geometry import StartMeshcat

    meshcat = StartMeshcat()
    # in front of the table, looking back at both arms and the box
    meshcat.SetCameraPose(np.array([1.9, 0.0, 1.55]), np.array([0.35, 0.0, 0.85]))
    return meshcat


def _write_replay(meshcat, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(meshcat.StaticHtml())
    print(f"replay written to {path}")


def _bundle(args: argparse.Namespace):
    from diagrams.bimanual import default_bundle_path
    from models.sequencing import TaskBundle

    path = Path(args.model) if args.model else default_bundle_path("sensed")
    if not path.exists():
        raise ValueError(f"no learned bundle at {path}: run `make demo` or "
                         f"`multiphase learn DEMOS --out {path}` first")
    return TaskBundle.load(path, scenario="bimanual_box")


def _add_state_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--state", choices=["phase", "sensed"], default="sensed",
                   help="what the phase model and the planner read: the sensed state (sensor "
                        "models with noise, bias and bandwidth, no contact threshold; the "
                        "default) or the phase state (contact flags from the simulator's "
                        "forces)")


def _cmd_demo(args: argparse.Namespace) -> int:
    from diagrams.bimanual import (
        TrialConfig,
        cached_bundle,
        cached_demonstrations,
        default_bundle_path,
        run_trial,
    )
    from diagrams.executors import executor_kwargs

    demos = cached_demonstrations(args.demonstrations, seed=args.seed, **executor_kwargs(args))
    print(f"demonstrations: {demos}")
    path = default_bundle_path(args.state)
    bundle, cached = cached_bundle(demos, path=path, state=args.state)
    print(f"learned bundle (cached): {path}" if cached else f"learned bundle written to {path}")
    print(bundle.describe())
    trials = [TrialConfig("lift", box_y=0.08), TrialConfig("lift", box_y=-0.08),
              TrialConfig("push-left", box_y=-0.05)]
    ok = True
    for k, config in enumerate(trials):
        meshcat = _meshcat_showing_both_arms() if args.record else None
        result = run_trial(bundle, config, meshcat=meshcat, record=meshcat is not None)
        print(result.summary())
        ok &= bool(result.meta["success"])
        if meshcat is not None:
            out = Path(args.record)
            if k:
                out = out.with_name(f"{out.stem}_{k}_{config.task}{out.suffix}")
            _write_replay(meshcat, out)
    return 0 if ok else 1


def _cmd_learn(args: argparse.Namespace) -> int:
    from diagrams.bimanual import learn_from_directory

    bundle = learn_from_directory(args.demonstrations, random_state=args.seed, state=args.state)
    print(bundle.describe())
    print(f"bundle written to {bundle.save(args.out)}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from diagrams.bimanual import TrialConfig, run_trial

    bundle = _bundle(args)
    meshcat = _meshcat_showing_both_arms() if args.record else None
    result = run_trial(bundle, TrialConfig(args.task, box_y=args.box_y), meshcat=meshcat,
                       record=meshcat is not None)
    print(result.summary())
    if meshcat is not None:
        _write_replay(meshcat, Path(args.record))
    return 0 if result.meta["success"] else 1


def _cmd_evaluate(args: argparse.Namespace) -> int:
    import json

    from diagrams.bimanual import evaluate
    from diagrams.executors import executor_kwargs

    bundle = _bundle(args)
    results = evaluate(bundle, args.task, trials=args.trials, seed=args.seed,
                       **executor_kwargs(args))
    records = [r.record() for r in results]
    n_ok = sum(r["success"] for r in records)
    print(f"{args.task}: {n_ok} of {len(records)} trials succeeded")
    for r in results:
        print(r.summary())
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(records, indent=1))
        print(f"trials written to {args.json}")
    return 0


def _cmd_teach(args: argparse.Namespace) -> int:
    from diagrams.bimanual import DemonstrationConfig, run_demonstration

    meshcat = None
    if args.record:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    config = DemonstrationConfig(seed=args.seed)
    demo = run_demonstration(config, meshcat=meshcat, record=args.record is not None)
    print(demo.summary())
    if args.record:
        path = Path(args.record)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(meshcat.StaticHtml())
        print(f"replay written to {path}")
    if args.save:
        print(f"demonstration saved to {demo.save(args.save)}")
    return 0 if demo.succeeded() else 1


def _cmd_simulate(args: argparse.Namespace) -> int:
    import time

    from pydrake.systems.analysis import Simulator

    from diagrams.station import make_station

    meshcat = None
    if args.record:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    station = make_station(args.scenario, meshcat=meshcat)
    simulator = Simulator(station)
    if meshcat is not None:
        meshcat.StartRecording()
    start = time.perf_counter()
    simulator.AdvanceTo(args.duration)
    wall = time.perf_counter() - start
    print(
        f"{station.get_name()}: {args.duration:.2f} s simulated in {wall:.2f} s "
        f"(real-time factor {args.duration / wall:.2f})"
    )
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        Path(args.record).write_text(meshcat.StaticHtml())
        print(f"replay written to {args.record}")
    return 0


def _cmd_demonstrations(args: argparse.Namespace) -> int:
    from diagrams.bimanual import generate_demonstrations
    from diagrams.executors import executor_kwargs

    paths = generate_demonstrations(args.out, n=args.n, seed=args.seed, **executor_kwargs(args))
    print(f"{len(paths)} demonstrations in {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and docs)."""
    from diagrams.executors import add_executor_arguments

    parser = argparse.ArgumentParser(
        prog="multiphase",
        description="Multi-phase manipulation learning on a simulated Drake station.",
    )
    parser.add_argument("--debug", action="store_true",
                        help="show the full traceback of an error (anywhere on the line)")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="learn the bimanual task from demonstrations, run both tasks")
    p.add_argument("--demonstrations", type=_number(int, 1, 10_000), default=30,
                   help="number of demonstrations")
    p.add_argument("--seed", type=_SEED, default=0, help="seed of the first demonstration")
    p.add_argument("--record", metavar="OUT.html", help="write self-contained Meshcat replays")
    _add_state_argument(p)
    add_executor_arguments(p, default_workers=2)
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("learn", help="learn a task bundle from saved demonstrations")
    p.add_argument("demonstrations", help="directory of demonstration .npz files")
    p.add_argument("--out", required=True, metavar="BUNDLE.npz")
    p.add_argument("--seed", type=_SEED, default=0, help="learning seed")
    _add_state_argument(p)
    p.set_defaults(func=_cmd_learn)

    for name, helptext in (("run", "one closed-loop trial of a task"),
                           ("evaluate", "trials of a task, boxes left and right")):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("task", choices=["lift", "push-left"])
        p.add_argument("--model", metavar="BUNDLE.npz",
                       help="learned bundle (default: the one `make demo` learned)")
        if name == "run":
            p.add_argument("--box-y", type=_number(float, -0.5, 0.5), default=0.08,
                           help="box start y (m, left +, on the table: within +-0.5)")
            p.add_argument("--record", metavar="OUT.html", help="write a Meshcat replay")
            p.set_defaults(func=_cmd_run)
        else:
            p.add_argument("--trials", type=_number(int, 1, 100_000), default=20)
            p.add_argument("--seed", type=_SEED, default=0, help="seed of the box positions")
            p.add_argument("--json", metavar="OUT.json", help="write the trials as JSON")
            add_executor_arguments(p, default_workers=2)
            p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("teach", help="one scripted bimanual grasp-and-lift, headless")
    p.add_argument("--seed", type=_SEED, default=0,
                   help="randomisation seed (box pose, timing)")
    p.add_argument("--record", metavar="OUT.html", help="write a self-contained Meshcat replay")
    p.add_argument("--save", metavar="OUT.npz", help="save the logged demonstration")
    p.set_defaults(func=_cmd_teach)

    p = sub.add_parser("simulate", help="simulate a scenario holding its posture")
    p.add_argument("scenario", help="built-in scenario name or YAML path")
    p.add_argument("--duration", type=_number(float, 0.0, 1e5, low_inclusive=False), default=1.0,
                   help="simulated seconds (> 0)")
    p.add_argument("--record", metavar="OUT.html", help="write a self-contained Meshcat replay")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("demonstrations", help="generate scripted demonstrations (npz files)")
    p.add_argument("out", help="output directory")
    p.add_argument("-n", type=_number(int, 1, 100_000), default=30,
                   help="number of demonstrations")
    p.add_argument("--seed", type=_SEED, default=0)
    add_executor_arguments(p, default_workers=2)
    p.set_defaults(func=_cmd_demonstrations)

    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=_cmd_scenarios)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``multiphase`` console script.

    An error prints one line ``error: ...`` on stderr and returns 2 (``--debug``: the traceback);
    the arguments and the paths a command writes are checked before it starts any work.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args([a for a in argv if a != "--debug"])

    def command() -> int:
        _check_args(args)
        return int(args.func(args))

    return run_reporting_errors(command, debug="--debug" in argv)


def run_reporting_errors(command: Callable[[], int], debug: bool = False) -> int:
    """Run ``command()`` and return its exit status; an error prints one line
    ``error: <message> (<type>; --debug shows the traceback)`` on stderr and returns 2, an
    interrupt ``error: interrupted`` and 130. With ``debug`` both are raised instead."""
    try:
        return int(command())
    except KeyboardInterrupt:
        if debug:
            raise
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # one line for the user; --debug shows where it came from
        if debug:
            raise
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"error: {message} ({type(exc).__name__}; --debug shows the traceback)",
              file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
