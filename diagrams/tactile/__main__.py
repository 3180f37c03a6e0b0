"""``python -m diagrams.tactile --out PATH [--small] [--workers N | --scheduler ADDRESS]``: generate
the tactile material data set (one work unit per surface, see :mod:`diagrams.executors`).

An error prints one line ``error: ...`` on stderr and exits with status 2 (``--debug`` anywhere
on the line shows the traceback); ``--out``, ``--figure`` and ``--seed`` are checked before any
simulation starts.
"""

from __future__ import annotations

import argparse
import sys

from diagrams.cli import _check_output, _number, run_reporting_errors


def _check_args(argv: list[str]) -> None:
    """Check the output paths and the seed before the data-set builder starts any work."""
    pre = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    pre.add_argument("--out")
    pre.add_argument("--figure")
    pre.add_argument("--seed")
    known, _ = pre.parse_known_args(argv)
    if known.seed is not None:
        try:
            _number(int, 0, 2**32 - 1)(known.seed)
        except argparse.ArgumentTypeError as exc:
            raise ValueError(f"argument --seed: {exc}") from None
    if known.out:
        _check_output(known.out, "--out")
    if known.figure:
        _check_output(known.figure, "--figure")


def run(argv: list[str] | None = None) -> int:
    """Run the command line; return its exit status (0, or 2 after a one-line error)."""
    from diagrams.tactile._dataset import main

    argv = list(sys.argv[1:] if argv is None else argv)
    kept = [a for a in argv if a != "--debug"]

    def command() -> int:
        _check_args(kept)
        main(kept)
        return 0

    return run_reporting_errors(command, debug="--debug" in argv)


if __name__ == "__main__":
    sys.exit(run())
