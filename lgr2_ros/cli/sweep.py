"""``lgr2 sweep``: tasks x algorithms x seeds of ``lgr2 train``'s loop, as Ray tasks; resumable.

    lgr2 sweep --tasks easy_maze reach --algos sac lgr2:k=5 --seeds 0 1 2 --steps 20000
    lgr2 sweep --grid sweep.yaml --out runs/sweep
    lgr2 sweep --grid sweep.yaml --address 10.0.0.5:6379   # a cluster started with `ray start`

Runs land in ``<out>/<task>/<method>/seed<N>/`` (metrics.csv, checkpoint.pt, policy/), with
``<out>/sweep.json`` listing them. The same command again skips finished runs and resumes the
others from their checkpoints. Progress goes to stderr; the last line on stdout is one JSON
summary. Exit status 1 when a run failed (the others still ran). docs/sweeps.md has the grid
file format.
"""

from __future__ import annotations

import argparse
import json

from lgr2_ros.argtypes import at_least
from lgr2_ros.rl.algos.registry import ALGORITHMS
from lgr2_ros.rl.core.config import PRESETS, parse_overrides


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--tasks", nargs="+", default=None, metavar="TASK", help="e.g. easy_maze reach maze")
    parser.add_argument(
        "--algos",
        nargs="+",
        default=None,
        metavar="ALGO[:OPT=VALUE,...]",
        help=f"algorithms ({', '.join(sorted(ALGORITHMS))}), each optionally with its options, "
        "e.g. lgr2:k=5,rphi_on=reached",
    )
    parser.add_argument(
        "--seeds", nargs="+", type=int, default=None, metavar="SEED", help="seeds per run (default: 0)"
    )
    parser.add_argument("--steps", type=at_least(1), default=None, help="environment steps per run")
    parser.add_argument("--grid", default=None, metavar="FILE.yaml", help="runs or a grid from a YAML file")
    parser.add_argument("--preset", choices=sorted(PRESETS), default="cpu", help="config preset of every run")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config override for every run, YAML-typed (repeatable), e.g. --set utd=0.1",
    )
    parser.add_argument("--out", default="runs/sweep", help="results folder (default runs/sweep)")
    parser.add_argument(
        "--address",
        default=None,
        help="join this Ray cluster (HOST:PORT of a `ray start --head`) instead of starting a local one",
    )
    parser.add_argument(
        "--cpus-per-run", type=at_least(0.01, float), default=1.0, help="Ray CPUs each run holds"
    )
    parser.add_argument(
        "--num-cpus", type=at_least(1), default=None, help="CPUs of the local cluster (default: all cores)"
    )
    parser.add_argument(
        "--max-retries", type=at_least(0), default=3, help="times Ray reruns a run whose worker died"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_runs(args: argparse.Namespace):
    from lgr2_ros.rl.training.sweep import grid, load_grid

    overrides = parse_overrides(args.set)
    if args.grid:
        if args.tasks or args.algos or args.seeds:
            raise ValueError("--grid lists the runs; leave out --tasks, --algos and --seeds")
        return load_grid(args.grid, args.steps, args.preset, overrides)
    if not args.tasks or not args.algos or args.steps is None:
        raise ValueError("give --tasks, --algos and --steps (and --seeds), or --grid FILE.yaml")
    return grid(args.tasks, args.algos, args.seeds or [0], args.steps, args.preset, overrides)


def run(args: argparse.Namespace) -> int:
    from lgr2_ros.rl.training.sweep import run_sweep

    if args.address and args.num_cpus is not None:
        raise SystemExit("lgr2 sweep: --num-cpus sizes a local cluster; a joined one has its own CPUs")
    try:
        runs = build_runs(args)
        summary = run_sweep(
            runs,
            args.out,
            address=args.address,
            num_cpus=args.num_cpus,
            cpus_per_run=args.cpus_per_run,
            max_retries=args.max_retries,
            progress=not args.no_progress,
        )
    except ValueError as e:  # a bad run, grid file or option; OSError is main's (path or connection)
        raise SystemExit(f"lgr2 sweep: {e}") from e
    print(json.dumps(summary))
    return 1 if summary["failed"] else 0
