"""``lgr2 train``: train one algorithm on one task with one seed; resumes an interrupted run."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from lgr2_ros.argtypes import at_least
from lgr2_ros.rl.algos.registry import ALGORITHMS
from lgr2_ros.rl.core.config import PRESETS, Config, load_config, make_config, parse_overrides
from lgr2_ros.rl.core.records import dumps


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--task", required=True, help="maze, pick_place, bin, kitchen, reach, easy_maze or a gymnasium id"
    )
    parser.add_argument("--algo", required=True, help=f"one of {', '.join(sorted(ALGORITHMS))}")
    parser.add_argument(
        "--seed", type=at_least(0), default=0, help="the run's seed (networks, exploration, episodes)"
    )
    parser.add_argument(
        "--steps",
        type=at_least(1),
        default=None,
        help="total environment steps, rounded up to whole episodes "
        f"(default: the preset's total_steps, {Config().total_steps})",
    )
    parser.add_argument("--preset", choices=sorted(PRESETS), default="cpu", help="base configuration")
    parser.add_argument(
        "--config", default=None, help="YAML file of config overrides, applied on the preset (default: none)"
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
        help="RewardParams JSON file from the language stage, made for --task: r_phi for l2r and "
        "the hierarchies (default: none; r_phi is then the task's sparse reward)",
    )
    parser.add_argument(
        "--out", default=None, help="run folder (default: runs/<task>/<algo>/seed<N>); resumes a run there"
    )
    parser.add_argument(
        "--export",
        default=None,
        help="also copy the trained policy folder here, e.g. policies/<task>/<algo> (default: no copy)",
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
    try:
        cfg = load_config(args.config, args.preset) if args.config else make_config(args.preset)
        overrides = cfg.to_dict() | parse_overrides(args.set)
        if args.steps is not None:
            overrides["total_steps"] = args.steps
        if args.reward_params:
            overrides["extra"] = {
                **(overrides.get("extra") or {}),
                "reward_params": str(Path(args.reward_params).resolve()),
            }
        overrides.pop("preset")
        return make_config(args.preset, overrides)
    except (ValueError, TypeError) as e:
        raise SystemExit(f"lgr2 train: {e}") from e


def _check_paths(args: argparse.Namespace, out: Path) -> None:
    """Refuse, before any work, what would fail at the start or at the end of a run."""
    for flag, path in (("--out", out), ("--export", Path(args.export) if args.export else None)):
        if path is not None and path.exists() and not path.is_dir():
            raise SystemExit(f"lgr2 train: {flag} {path} is a file; it must be a folder")
    if args.reward_params:
        from lgr2_ros.rl.core.reward_task import RewardParamsError, load_reward_params

        try:
            load_reward_params(args.reward_params, args.task)
        except RewardParamsError as e:
            raise SystemExit(f"lgr2 train: {e}") from e


def run(args: argparse.Namespace) -> int:
    if args.algo not in ALGORITHMS:
        raise SystemExit(f"lgr2 train: unknown --algo {args.algo!r}; choose from {sorted(ALGORITHMS)}")
    cfg = build_config(args)
    out = Path(args.out or f"runs/{args.task}/{args.algo}/seed{args.seed}")
    _check_paths(args, out)

    from lgr2_ros.rl.training.trainer import Trainer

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
    except KeyboardInterrupt:
        print(
            f"lgr2 train: interrupted at step {trainer.counters['steps']}; the same command resumes "
            f"{out} from its last checkpoint",
            file=sys.stderr,
        )
        return 130
    finally:
        trainer.close()
    if args.export:
        dest = Path(args.export)
        if dest.exists():
            shutil.rmtree(dest)
        shutil.copytree(out / "policy", dest)
    final = {k: v for k, v in result.items() if k not in ("seed", "step")}
    summary = {"task": args.task, "algo": args.algo, "seed": args.seed, "out": str(out)}
    # steps: what ran (whole episodes, so at least total_steps); total_steps: what was asked
    steps = {"steps": trainer.counters["steps"], "total_steps": cfg.total_steps}
    print(dumps({**summary, **steps, **final}))
    return 0
