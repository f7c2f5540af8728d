"""``lgr2 demo``: run every task with its scripted expert and render it from the task camera.

For each task it runs seeded episodes, prints one JSON line with the success rate, and
writes ``<out>/<task>.png``: frames of the first episode (start to end) from the
RealSense-like camera, side by side, labelled with the step and the outcome.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

import lgr2_ros.envs as lgr2_envs
from lgr2_ros.argtypes import at_least
from lgr2_ros.envs.experts import make_expert
from lgr2_ros.rl.core.records import dumps
from lgr2_ros.world.tasks import TASKS

DEMO_TASKS = ("maze", "pick_place", "bin", "kitchen")
# Smallest camera image side: the frame labels need room.
MIN_SIZE = 32


def run_task(
    task: str, episodes: int, seed: int, frames: int, size: tuple[int, int]
) -> tuple[float, np.ndarray]:
    """Success rate over ``episodes`` seeded expert episodes and a strip of frames of the first."""
    env = lgr2_envs.make(task, width=size[0], height=size[1])
    expert = make_expert(env)
    limit = env.spec.max_episode_steps if env.spec else 0
    keep = set(np.linspace(0, limit, frames).round().astype(int)[:-1].tolist())
    successes, strip = [], []
    for ep in tqdm(range(episodes), desc=task, unit="ep", leave=False):
        obs, _ = env.reset(seed=seed + ep)
        expert.reset()
        t = 0
        while True:
            if ep == 0 and t in keep:
                strip.append(_label(env.unwrapped.render_rgbd()[0], f"t={t}"))
            obs, _, terminated, truncated, info = env.step(expert.act(obs))
            t += 1
            if terminated or truncated:
                break
        if ep == 0:
            strip.append(
                _label(
                    env.unwrapped.render_rgbd()[0],
                    f"t={t} " + ("success" if info["is_success"] else "goal not reached"),
                )
            )
        successes.append(float(info["is_success"]))
    env.close()
    return float(np.mean(successes)), np.concatenate(strip, axis=1)


def _label(rgb: np.ndarray, text: str) -> np.ndarray:
    img = np.ascontiguousarray(rgb)
    for colour, thickness in (((0, 0, 0), 4), ((255, 255, 255), 2)):  # outlined: readable on any scene
        cv2.putText(img, text, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, colour, thickness, cv2.LINE_AA)
    return img


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="folder for the PNGs")
    parser.add_argument(
        "--tasks", nargs="+", default=list(DEMO_TASKS), choices=list(TASKS), help="tasks to run, in order"
    )
    parser.add_argument("--episodes", type=at_least(1), default=10, help="seeded episodes per task")
    parser.add_argument("--seed", type=at_least(0), default=0, help="episode i is reset with seed + i")
    parser.add_argument(
        "--frames", type=at_least(1), default=4, help="frames of the first episode in each PNG"
    )
    parser.add_argument(
        "--size",
        type=at_least(MIN_SIZE),
        nargs=2,
        default=(320, 240),
        metavar=("W", "H"),
        help="camera image width and height in pixels",
    )


def run(args: argparse.Namespace) -> int:
    if args.out.exists() and not args.out.is_dir():
        raise SystemExit(f"lgr2 demo: --out {args.out} is a file; it must be a folder")
    args.out.mkdir(parents=True, exist_ok=True)
    for task in args.tasks:
        rate, strip = run_task(task, args.episodes, args.seed, args.frames, tuple(args.size))
        path = args.out / f"{task}.png"
        if not cv2.imwrite(str(path), cv2.cvtColor(strip, cv2.COLOR_RGB2BGR)):
            raise SystemExit(f"lgr2 demo: could not write {path}")
        print(dumps({"task": task, "expert_success_rate": rate, "episodes": args.episodes, "png": str(path)}))
    return 0
