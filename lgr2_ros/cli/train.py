"""``lgr2 train``: train one algorithm on one task with one seed; resumes an interrupted run."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from lgr2_ros.rl.algos.registry import ALGORITHMS
from lgr2_ros.rl.core.config import PRESETS, load_config, make_config, parse_overrides


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--task", required=True, help="maze, pick_place, bin, kitchen, reach or a gymnasium id"
    )
    parser.add_argument("--algo", required=True, help=f"one of {', '.join(sorted(ALGORITHMS))}")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--steps", type=int, default=None, help="total environment steps (overrides the preset)"
    )
    parser.add_argument("--preset", choices=sorted(PRESETS), default="cpu")
    parser.add_argument(
        "--config", default=None, help="YAML file of config overrides (applied on the preset)"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="one config override, YAML-typed (repeatable), e.g. --set demo_episodes=1",
    )
    parser.add_argument(
        "--reward-params",
        default=None,
        help="RewardParams JSON file from the language stage (r_phi for l2r and the hierarchies)",
    )
    parser.add_argument("--out", default=None, help="run folder (default runs/<task>/<algo>/seed<N>)")
    parser.add_argument(
        "--export", default=None, help="also copy the trained policy folder here, e.g. policies/<task>/<algo>"
    )
    parser.add_argument(
        "--through-ros",
        action="store_true",
        help="step the task through the ROS graph (a lockstep sim_bridge it starts) instead of in-process",
    )
    parser.add_argument(
        "--no-bridge",
        action="store_true",
        help="with --through-ros: use the sim_bridge or arm driver already running",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-tensorboard", action="store_true", help="CSV metrics only")


def build_config(args: argparse.Namespace):
    cfg = load_config(args.config, args.preset) if args.config else make_config(args.preset)
    try:
        overrides = cfg.to_dict() | parse_overrides(args.set)
    except ValueError as e:
        raise SystemExit(f"lgr2 train: {e}") from e
    if args.steps is not None:
        overrides["total_steps"] = args.steps
    if args.reward_params:
        overrides["extra"] = {
            **overrides.get("extra", {}),
            "reward_params": str(Path(args.reward_params).resolve()),
        }
    overrides.pop("preset")
    return make_config(args.preset, overrides)


def run(args: argparse.Namespace) -> int:
    from lgr2_ros.rl.training.trainer import Trainer

    if args.algo not in ALGORITHMS:
        raise SystemExit(f"lgr2 train: unknown --algo {args.algo!r}; choose from {sorted(ALGORITHMS)}")
    cfg = build_config(args)
    out = Path(args.out or f"runs/{args.task}/{args.algo}/seed{args.seed}")
    factory = None
    if args.through_ros:
        from lgr2_ros.nodes.gym_env import graph_env

        def factory():
            return graph_env(args.task, start_bridge=not args.no_bridge, log_dir=str(out / "ros_logs"))

    try:  # an option the algorithm refuses (a bad k, goal_explore_eps, ...) is a usage error
        trainer = Trainer(
            args.task,
            args.algo,
            args.seed,
            cfg,
            out,
            progress=not args.no_progress,
            tensorboard=not args.no_tensorboard,
            env_factory=factory,
        )
    except ValueError as e:
        raise SystemExit(f"lgr2 train: {e}") from e
    try:
        result = trainer.train()
    finally:
        trainer.close()
    if args.export:
        dest = Path(args.export)
        if dest.exists():
            shutil.rmtree(dest)
        shutil.copytree(out / "policy", dest)
    final = {k: v for k, v in result.items() if k not in ("seed", "step")}
    summary = {"task": args.task, "algo": args.algo, "seed": args.seed, "out": str(out)}
    print(json.dumps({**summary, "steps": trainer.counters["steps"], **final}))
    return 0
