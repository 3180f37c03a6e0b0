"""The ``multiphase`` command line: run the demo, simulate a scenario, make demonstrations."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["main"]


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from diagrams.scenario import scenario_names

    print("\n".join(scenario_names()))
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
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

    paths = generate_demonstrations(args.out, n=args.n, seed=args.seed, processes=args.processes)
    print(f"{len(paths)} demonstrations in {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and docs)."""
    parser = argparse.ArgumentParser(
        prog="multiphase",
        description="Multi-phase manipulation learning on a simulated Drake station.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="scripted bimanual grasp-and-lift, headless")
    p.add_argument("--seed", type=int, default=0, help="randomisation seed (box pose, timing)")
    p.add_argument("--record", metavar="OUT.html", help="write a self-contained Meshcat replay")
    p.add_argument("--save", metavar="OUT.npz", help="save the logged demonstration")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("simulate", help="simulate a scenario holding its posture")
    p.add_argument("scenario", help="built-in scenario name or YAML path")
    p.add_argument("--duration", type=float, default=1.0, help="simulated seconds")
    p.add_argument("--record", metavar="OUT.html", help="write a self-contained Meshcat replay")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("demonstrations", help="generate scripted demonstrations (npz files)")
    p.add_argument("out", help="output directory")
    p.add_argument("-n", type=int, default=30, help="number of demonstrations")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--processes", type=int, default=2)
    p.set_defaults(func=_cmd_demonstrations)

    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=_cmd_scenarios)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``multiphase`` console script."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
