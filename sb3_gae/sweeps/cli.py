"""``sb3-gae sweep run|report GRID``: the command line of :mod:`sb3_gae.sweeps`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import sb3_gae.sweeps
from sb3_gae.sweeps import runner
from sb3_gae.sweeps.grid import load_grid
from sb3_gae.sweeps.report import report


def parser() -> argparse.ArgumentParser:
    """The parser of ``sb3-gae sweep``: its ``run`` and ``report`` commands."""
    description = (sb3_gae.sweeps.__doc__ or "").strip().split("\n\n")[0]
    parser = argparse.ArgumentParser(prog="sb3-gae sweep", description=description)
    sub = parser.add_subparsers(dest="command", required=True)
    run_p = sub.add_parser("run", help="run the grid's unfinished cells")
    run_p.add_argument("grid")
    run_p.add_argument("--out", required=True)
    run_p.add_argument("--workers", type=int, default=1, help="worker processes on this machine (with --storage too)")
    run_p.add_argument("--storage", default=None, help="shared Optuna storage: journal:PATH or an RDB URL")
    run_p.add_argument("--study-name", default=None, help="name of the sweep in the storage (default sweep-<name>)")
    run_p.add_argument("--retry-failed", action="store_true", help="run the cells that failed before once more")
    run_p.add_argument("--heartbeat", type=float, default=10.0, help="seconds between heartbeats of a running cell")
    run_p.add_argument(
        "--stale", type=float, default=120.0, help="seconds without heartbeat before another host's cell is taken over"
    )
    rep_p = sub.add_parser("report", help="tables and plots from the finished runs")
    rep_p.add_argument("grid")
    rep_p.add_argument("--out", required=True)
    rep_p.add_argument("--metrics", nargs="+", default=["return_mean", "cost"], help="curve keys (cost = −return)")
    rep_p.add_argument("--x", choices=["iteration", "timesteps", "wall_s"], default="iteration")
    rep_p.add_argument("--suffix", default="", help="appended to the PNG names (e.g. _wall for a second x axis)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """
    ``sb3-gae sweep``.

    :param argv: the command line after ``sweep`` (default: ``sys.argv[1:]``)
    :return: exit status: 0 done, 1 some cells failed or unfinished (``run``) or no results (``report``), 2 a bad
        grid or a second local sweep on the same ``--out``, 130 stopped
    """
    args = parser().parse_args(None if argv is None else list(argv))
    try:
        grid = load_grid(args.grid)
    except ValueError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if args.command == "report":
        return report(grid, out, args.metrics, args.x, args.suffix)
    return runner.run(args.grid, grid, out, args)
