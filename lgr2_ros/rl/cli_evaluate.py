"""``lgr2 evaluate``: run an exported policy on seeded episodes; prints one JSON line."""

from __future__ import annotations

import argparse
import json
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", required=True, help="exported policy folder, e.g. policies/reach/sac")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1_000_000, help="episode i is reset with seed + i")


def run(args: argparse.Namespace) -> int:
    from lgr2_ros.rl.evaluation import evaluate
    from lgr2_ros.rl.policy_io import PolicyLoadError, load_policy, read_metadata
    from lgr2_ros.rl.tasks import make_env

    try:
        meta = read_metadata(args.policy)
        task = meta["task"]
        env = make_env(task)
        policy = load_policy(args.policy, env=env, task=task)
    except PolicyLoadError as exc:
        print(f"lgr2 evaluate: {exc}", file=sys.stderr)
        return 2
    result = evaluate(env, policy, args.episodes, args.seed)
    print(json.dumps({"policy": str(args.policy), "task": task, "algorithm": meta["algorithm"], **result}))
    return 0
