"""Control steps per second of every task against gymnasium-robotics FetchPickAndPlace-v4.

Random actions, resets included (each episode runs to its time limit), one process on
one core. The tasks and the references run in alternating rounds in the same process;
each figure is the median over rounds and each ratio the median of per-round ratios, so
machine noise hits both sides alike. The kitchen is also compared with FrankaKitchen-v1.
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
from lgr2_ros.argtypes import at_least
from lgr2_ros.world.tasks import TASKS

REFERENCE = "FetchPickAndPlace-v4"
# The kitchen is also compared with the gymnasium-robotics environment it wraps.
KITCHEN_REFERENCE = "FrankaKitchen-v1"


def _make_reference(env_id: str) -> gym.Env:
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    if env_id == KITCHEN_REFERENCE:
        return gym.make(env_id, tasks_to_complete=["microwave", "bottom burner"])
    return gym.make(env_id)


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
    """Medians over alternating rounds; each ratio is the median of the per-round ratios."""
    makers: dict[str, Callable[[], gym.Env]] = {
        t: (lambda t=t: lgr2_envs.make(t, width=64, height=48)) for t in tasks
    }
    refs = [REFERENCE] + ([KITCHEN_REFERENCE] if "kitchen" in tasks else [])
    for r in refs:
        makers[r] = lambda r=r: _make_reference(r)
    envs = {name: make() for name, make in makers.items()}
    samples: dict[str, list[float]] = {name: [] for name in envs}
    for env in envs.values():
        steps_per_second(env, min(steps, 200), seed)  # warm-up: caches, lazy allocations
    for r in range(rounds):
        for name, env in envs.items():
            samples[name].append(steps_per_second(env, steps, seed + r))
    for env in envs.values():
        env.close()

    def ratio(a: str, b: str) -> float:
        return round(statistics.median(x / y for x, y in zip(samples[a], samples[b], strict=True)), 2)

    out_tasks: dict[str, dict] = {}
    for t in tasks:
        out_tasks[t] = {
            "steps_per_s": round(statistics.median(samples[t]), 1),
            "ratio_vs_reference": ratio(t, REFERENCE),
        }
        if t == "kitchen":
            out_tasks[t][f"ratio_vs_{KITCHEN_REFERENCE}"] = ratio(t, KITCHEN_REFERENCE)
    return {
        "tasks": out_tasks,
        "reference": {r: {"steps_per_s": round(statistics.median(samples[r]), 1)} for r in refs},
        "steps_per_round": steps,
        "rounds": rounds,
        "machine": {"cpu_count": os.cpu_count(), "processor": platform.processor() or platform.machine()},
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--tasks",
        nargs="+",
        default=["maze", "pick_place", "bin", "kitchen"],
        choices=list(TASKS),
        help="tasks to time against the reference",
    )
    parser.add_argument("--steps", type=at_least(1), default=2000, help="control steps per task per round")
    parser.add_argument(
        "--rounds", type=at_least(1), default=3, help="alternating rounds; medians are reported"
    )
    parser.add_argument("--seed", type=at_least(0), default=0, help="seed of the random actions")


def run(args: argparse.Namespace) -> int:
    print(json.dumps(run_bench(args.tasks, args.steps, args.rounds, args.seed)))
    return 0
