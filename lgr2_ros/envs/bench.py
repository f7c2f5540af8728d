"""Control steps per second of every task against gymnasium-robotics FetchPickAndPlace-v4.

Random actions, resets included (each episode runs to its time limit), one process on
one core. The tasks and the reference run in alternating rounds in the same process
and each figure is the median over rounds, so machine noise hits both sides alike.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import lgr2_ros.envs as lgr2_envs

REFERENCE = "FetchPickAndPlace-v4"


def _make_reference() -> gym.Env:
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    return gym.make(REFERENCE)


def steps_per_second(env: gym.Env, steps: int, seed: int) -> float:
    """Step ``env`` with seeded random actions for ``steps`` control steps, resetting at episode end."""
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    actions = rng.uniform(low, high, size=(steps, *env.action_space.shape)).astype(env.action_space.dtype)
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def run_bench(tasks: list[str], steps: int, rounds: int, seed: int = 0) -> dict:
    makers: dict[str, Callable[[], gym.Env]] = {
        t: (lambda t=t: lgr2_envs.make(t, width=64, height=48)) for t in tasks
    }
    makers[REFERENCE] = _make_reference
    envs = {name: make() for name, make in makers.items()}
    samples: dict[str, list[float]] = {name: [] for name in envs}
    for env in envs.values():
        steps_per_second(env, min(steps, 200), seed)  # warm-up: caches, lazy allocations
    for r in range(rounds):
        for name, env in envs.items():
            samples[name].append(steps_per_second(env, steps, seed + r))
    for env in envs.values():
        env.close()
    ref = statistics.median(samples[REFERENCE])
    return {
        "tasks": {
            t: {
                "steps_per_s": round(statistics.median(samples[t]), 1),
                "ratio_vs_reference": round(statistics.median(samples[t]) / ref, 2),
            }
            for t in tasks
        },
        "reference": {REFERENCE: {"steps_per_s": round(ref, 1)}},
        "steps_per_round": steps,
        "rounds": rounds,
        "machine": {"cpu_count": os.cpu_count(), "processor": platform.processor() or platform.machine()},
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--tasks", nargs="+", default=["maze", "pick_place", "bin", "kitchen"], choices=list(lgr2_envs.TASKS)
    )
    parser.add_argument("--steps", type=int, default=2000, help="control steps per task per round")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds; medians are reported")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    print(json.dumps(run_bench(args.tasks, args.steps, args.rounds, args.seed)))
    return 0
