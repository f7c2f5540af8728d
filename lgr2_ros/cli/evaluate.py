"""``lgr2 evaluate``: run an exported policy on seeded episodes; prints one JSON line.

The line names the policy that ran: its folder, task, algorithm and ``policy_sha256``, the
SHA-256 of its ``metadata.json`` (which lists the checksum of every weights file).
"""

from __future__ import annotations

import argparse
import sys

from lgr2_ros.argtypes import at_least
from lgr2_ros.rl.core.seeds import HELD_OUT_SEED


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--policy", required=True, help="exported policy folder, e.g. policies/reach/sac or runs/<...>/policy"
    )
    parser.add_argument("--episodes", type=at_least(1), default=100, help="seeded episodes to run")
    parser.add_argument(
        "--seed",
        type=at_least(0),
        default=HELD_OUT_SEED,
        help=f"episode i is reset with seed + i (default: {HELD_OUT_SEED}, held out from training "
        "and its evaluations)",
    )
    parser.add_argument(
        "--reward-params",
        default=None,
        help="RewardParams JSON made for the policy's task: evaluate on its goal g* (reset option "
        "'goal') instead of random goals",
    )
    parser.add_argument(
        "--controller-limits",
        action="store_true",
        help="pass every action through the controller node's default speed/acceleration limits",
    )
    parser.add_argument(
        "--sim-to-real",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="give the episodes a camera's faults or randomized dynamics (repeatable; the options of "
        "lgr2_ros.envs.sim_to_real, as the config's sim_to_real mapping), e.g. block_noise_m=0.006",
    )
    parser.add_argument(
        "--through-ros",
        action="store_true",
        help="run the episodes through a lockstep sim_bridge it starts (observations as deployed)",
    )


def run(args: argparse.Namespace) -> int:
    from lgr2_ros.envs import make as make_env
    from lgr2_ros.envs.limits import ControllerLimits, LimitConfig
    from lgr2_ros.envs.sim_to_real import SimToReal, SimToRealOptions
    from lgr2_ros.rl.algos.registry import load_policy
    from lgr2_ros.rl.core.config import parse_overrides
    from lgr2_ros.rl.core.evaluation import evaluate
    from lgr2_ros.rl.core.policy_io import PolicyLoadError, read_metadata
    from lgr2_ros.rl.core.records import dumps, policy_identity
    from lgr2_ros.rl.core.reward_task import load_reward_params

    if args.through_ros and args.sim_to_real:
        print(
            "lgr2 evaluate: --sim-to-real models the camera in-process; through the graph run perception "
            "instead (lgr2 bringup --perception --poses perceived)",
            file=sys.stderr,
        )
        return 2
    if args.through_ros and args.reward_params:
        print(
            "lgr2 evaluate: --reward-params sets the goal by a reset option, which does not travel "
            "over the graph; publish the instruction to the graph instead (lgr2 bringup --evaluate)",
            file=sys.stderr,
        )
        return 2
    try:
        meta = read_metadata(args.policy)
        task = meta["task"]
        g_star = load_reward_params(args.reward_params, task).g_star() if args.reward_params else None
        if args.through_ros:
            from lgr2_ros.nodes.gym_env import graph_env

            env = graph_env(task)
        else:
            env = make_env(task)
        faults = parse_overrides(args.sim_to_real)
        if faults:
            env = SimToReal(env, SimToRealOptions.from_dict(faults))
        if args.controller_limits:
            env = ControllerLimits(env, LimitConfig.for_task(task))
        policy = load_policy(args.policy, env=env, task=task)
    except (PolicyLoadError, ValueError) as exc:  # RewardParamsError and an unknown task included
        print(f"lgr2 evaluate: {exc}", file=sys.stderr)
        return 2
    options = None if g_star is None else {"goal": g_star}
    try:
        result = evaluate(env, policy, args.episodes, args.seed, options)
    finally:
        env.close()
    limits = {"controller_limits": True} if args.controller_limits else {}
    if faults:
        limits["sim_to_real"] = faults
    sha = policy_identity(args.policy)["policy_sha256"]  # which policy ran, to the byte
    ran = {"policy": str(args.policy), "task": task, "algorithm": meta["algorithm"], "policy_sha256": sha}
    print(dumps({**ran, **limits, **result}))
    return 0
