"""What a trained two-level policy does, segment by segment: does the higher level decompose the task?

Runs an exported hierarchical policy (``policies/<task>/<algo>`` or a run's ``policy/``) on the
trainer's seeded evaluation episodes and reports, over all k-tick segments: how far each
subgoal is from the final goal g* (near 0: the higher level only passes g* on, and the
hierarchy is a flat goal-conditioned policy in disguise), how far it asks the lower level to
go, and how often the lower level gets there (within the task's eps), by requested distance.
On the maze it also splits the successes by whether the straight line from start to goal
crosses a wall (any maze policy, flat ones too: they get only this part), and each
distance bin of asked hops by whether the straight line from the segment's start to its
subgoal crosses one: a far hop that fails only through walls is infeasible in k ticks, not
a weak lower level. Episodes run to their time limit, so the segments that start with the
gripper already at g* (holding it there with tiny hops) are counted apart from those en route:
short hops there are the task solved, not a higher level that creeps.

    .venv/bin/python benchmarks/hier_diagnose.py runs/compare_u01/maze/lgr2/seed0/policy --task maze
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import torch

from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.algos import hierarchy, registry
from lgr2_ros.rl.core.evaluation import run_episode
from lgr2_ros.rl.core.seeds import EVAL_SEED
from lgr2_ros.world.maze_route import Mazes

BINS = (0.0, 0.05, 0.1, 0.2, 0.4, np.inf)


def line_of_sight(obs: dict, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the straight segment a -> b crosses no wall cell of this maze episode's layout."""
    mazes = Mazes.from_obs(obs["observation"])
    return bool(mazes.line_of_sight(a[None], b[None])[0])


def run_segments(env, policy: hierarchy.HierarchicalPolicy, obs: dict, rows: dict, maze: bool) -> bool:
    """Play one episode from ``obs``; per segment append the asked hop, the miss, the
    subgoal's distance from g* and (maze) whether the hop is in line of sight to ``rows``;
    True on success."""
    policy.reset()
    done, t, info = False, 0, {}
    while not done:
        if t % policy.k == 0:
            subgoal, start = policy.subgoal(obs), obs["achieved_goal"].copy()
            rows["asked"].append(np.linalg.norm(subgoal - start))
            rows["to_goal"].append(np.linalg.norm(subgoal - obs["desired_goal"]))
            rows["from_goal"].append(np.linalg.norm(start - obs["desired_goal"]))
            if maze:
                rows["clear"].append(line_of_sight(obs, start, subgoal))
        obs, _, terminated, truncated, info = env.step(policy.low(obs["observation"], subgoal))
        t += 1
        done = terminated or truncated
        if t % policy.k == 0 or done:
            rows["missed"].append(np.linalg.norm(obs["achieved_goal"] - subgoal))
    return float(info.get("is_success", 0.0)) > 0


def sight_split(m: np.ndarray, clear: np.ndarray, reached: np.ndarray) -> dict:
    """Segments of mask ``m`` in and out of line of sight, and the reached fraction of each."""
    out = {}
    for name, part in (("line_of_sight", m & clear), ("through_walls", m & ~clear)):
        out[f"segments_{name}"] = int(part.sum())
        out[f"reached_fraction_{name}"] = round(float(reached[part].mean()), 3) if part.any() else None
    return out


def hop_summary(asked: np.ndarray, missed: np.ndarray, eps: float) -> dict:
    """Count, mean asked hop, share under 5 cm and share reached of a set of segments."""
    if not asked.size:
        return {"segments": 0}
    return {
        "segments": int(asked.size),
        "asked_distance_mean_m": round(float(asked.mean()), 4),
        "under_5cm_fraction": round(float(np.mean(asked < BINS[1])), 3),
        "reached_fraction": round(float(np.mean(missed <= eps)), 3),
    }


def diagnose(folder: Path, task: str, episodes: int) -> dict:
    env = make_env(task)
    policy = registry.load_policy(folder, env=env, task=task)
    two_level = isinstance(policy, hierarchy.HierarchicalPolicy)
    eps = float(env.unwrapped.distance_threshold)
    maze = task == "maze"
    rows: dict[str, list] = {"asked": [], "missed": [], "to_goal": [], "from_goal": [], "clear": []}
    episode_of: list[int] = []
    clear, solved = [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + i)
        if maze:
            clear.append(line_of_sight(obs, obs["achieved_goal"], obs["desired_goal"]))
        if two_level:
            solved.append(run_segments(env, policy, obs, rows, maze))
            episode_of += [i] * (len(rows["asked"]) - len(episode_of))
        else:
            solved.append(run_episode(env, policy, EVAL_SEED + i)["success"] > 0)
    out: dict = {"policy": str(folder), "task": task, "episodes": episodes}
    out["success_rate"] = float(np.mean(solved))
    if clear:
        clear_a, solved_a = np.asarray(clear), np.asarray(solved)
        out |= {
            "episodes_line_of_sight": int(clear_a.sum()),
            "solved_line_of_sight": int((solved_a & clear_a).sum()),
            "episodes_walls_in_the_way": int((~clear_a).sum()),
            "solved_walls_in_the_way": int((solved_a & ~clear_a).sum()),
        }
    if not two_level:
        return out
    asked, missed, to_goal = (np.asarray(rows[k]) for k in ("asked", "missed", "to_goal"))
    hop_clear = np.asarray(rows["clear"], dtype=bool)
    by_distance = []
    for lo, hi in itertools.pairwise(BINS):
        m = (asked >= lo) & (asked < hi)
        if m.any():
            row = {
                "asked_m": [lo, None if np.isinf(hi) else hi],
                "segments": int(m.sum()),
                "reached_fraction": round(float(np.mean(missed[m] <= eps)), 3),
                "mean_miss_m": round(float(missed[m].mean()), 4),
            }
            if maze:
                row |= sight_split(m, hop_clear, missed <= eps)
            by_distance.append(row)
    if maze:
        out["hops_through_walls_fraction"] = round(float(np.mean(~hop_clear)), 3)
    en_route = np.asarray(rows["from_goal"]) > eps
    in_solved = np.asarray(solved)[np.asarray(episode_of)]
    parts = {"all": en_route, "solved": en_route & in_solved, "failed": en_route & ~in_solved}
    out["en_route"] = {name: hop_summary(asked[m], missed[m], eps) for name, m in parts.items()}
    return out | {
        "segments": int(asked.size),
        "eps_m": eps,
        "subgoal_goal_distance_mean_m": round(float(to_goal.mean()), 4),
        "subgoal_at_goal_fraction": round(float(np.mean(to_goal <= eps)), 3),
        "asked_distance_mean_m": round(float(asked.mean()), 4),
        "reached_fraction": round(float(np.mean(missed <= eps)), 3),
        "by_asked_distance": by_distance,
    }


def emit(records: list[dict], out: Path | None) -> None:
    """Print one JSON line per record and, with ``out``, write the same lines there."""
    lines = "\n".join(json.dumps(r) for r in records)
    print(lines)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(lines + "\n")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("policy", nargs="+", type=Path, help="exported policy folders")
    p.add_argument("--task", required=True)
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--out", type=Path, default=None, help="also write the JSON lines here")
    args = p.parse_args()
    torch.set_num_threads(1)
    emit([diagnose(f, args.task, args.episodes) for f in args.policy], args.out)


if __name__ == "__main__":
    main()
