"""How often a two-level maze run's own training episodes got past a wall: the data its
higher-level values behind walls are learnt from.

For every run folder (read from its checkpoint, as ``hier_critic.py`` does) the higher-level
replay still holds every training episode (it keeps ~4,400 maze episodes; a 300k-step run
collects ~1,330). Per episode: whether the straight line from the start to g* crosses a wall,
whether the gripper came within eps of g* at any tick (and after how many k-tick segments it
first did), and whether it ever left its start room. Episodes are counted in ``--bins`` slices of
training order, so the counts show whether arrivals behind a wall grow as training goes on. They
tell a critic that lacks the data apart from one that has it and still does not rank the asks
(~200 arrivals per run, a median of 8 segments each).

    .venv/bin/python benchmarks/hier_replay_census.py "runs/reach_wall/maze/lgr2+subgoal_reach=2.0/seed0"
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from hier_critic import load_run
from hier_diagnose import emit

from lgr2_ros.world.maze_route import Mazes


def counts(walls: np.ndarray, arrived: np.ndarray, segments: np.ndarray, left: np.ndarray) -> dict:
    """Episode counts of one slice; ``segments``: the segment in which each episode first arrived."""
    out = {
        "episodes": int(walls.size),
        "walls_in_the_way": int(walls.sum()),
        "walls_arrived": int((walls & arrived).sum()),
        "line_of_sight": int((~walls).sum()),
        "line_of_sight_arrived": int((~walls & arrived).sum()),
        "left_start_room": int(left.sum()),
    }
    for name, m in (("walls", walls & arrived), ("line_of_sight", ~walls & arrived)):
        out[f"{name}_arrival_segment_median"] = float(np.median(segments[m])) if m.any() else None
    return out


def census(run: Path, bins: int) -> dict:
    learner, task, env = load_run(run)
    if task != "maze":
        raise SystemExit(f"{run}: the census counts maze walls; this run's task is {task}")
    buf = learner.high_replay
    n = buf.size
    order = (np.arange(n) + (buf.next if n == buf.capacity else 0)) % buf.capacity  # oldest first
    ag, length, goal = buf.ag[order], buf.length[order], buf.goal[order, 0]
    mazes = Mazes.from_obs(buf.obs[order, 0])
    walls = ~mazes.line_of_sight(ag[:, 0], goal)
    ticks = np.arange(ag.shape[1])[None] <= length[:, None]
    near = (np.linalg.norm(ag - goal[:, None], axis=-1) <= env.unwrapped.distance_threshold) & ticks
    arrived = near.any(axis=1)
    segments = near.argmax(axis=1) // learner.k + 1  # only read where the episode arrived
    start = mazes.room(ag[:, 0])
    away = np.stack([mazes.room(ag[:, t]) != start for t in range(ag.shape[1])], axis=1)
    left = (away & ticks).any(axis=1)
    out: dict = {"run": str(run), "task": task, "all": counts(walls, arrived, segments, left)}
    out["by_training_order"] = [
        counts(walls[s], arrived[s], segments[s], left[s]) for s in np.array_split(np.arange(n), bins)
    ]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", nargs="+", type=Path, help="run folders holding checkpoint.pt and config.yaml")
    p.add_argument("--bins", type=int, default=4, help="slices of training order to count apart")
    p.add_argument("--out", type=Path, default=None, help="also write the JSON lines here")
    args = p.parse_args()
    if args.bins < 1:
        p.error("--bins must be at least 1")
    torch.set_num_threads(1)
    emit([census(r, args.bins) for r in args.run], args.out)


if __name__ == "__main__":
    main()
