"""What a two-level run's higher-level critic believes at the start of each evaluation episode.

For every run folder (``runs/<...>/<task>/<algo>/seed<N>``, read from its checkpoint) it
scores subgoals at the first state of the trainer's seeded evaluation episodes: the higher
level's own deterministic ask, g* itself and the gripper's current position ("stay"); on the
maze also the first gate on the shortest route to g* (g* itself in the gripper's own room), the
ask a decomposing higher level should make. A critic that ranks g* well above "stay" where g*
can be reached in one segment, yet an actor that asks something else, is an actor problem;
near-equal values say the critic barely ranks subgoals there, so the actor has little gradient
to follow. On the maze the episodes are split by whether g* is in a straight line of sight of
the start.

It also reports the policy's mean log-probability there and ``soft_floor`` = -alpha E[logp] /
(1 - gamma): how far below the reward's own floor the entropy term alone would hold a critic that
bootstraps through every time limit, so a critic at -1/(1-gamma) can be told from one dragged
lower by its temperature.

    .venv/bin/python benchmarks/hier_critic.py "runs/reach_wall/maze/lgr2+subgoal_reach=2.0/seed0"
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from hier_diagnose import emit

from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.algos.hierarchy import Hierarchical
from lgr2_ros.rl.algos.registry import algorithm_class
from lgr2_ros.rl.core.config import load_config
from lgr2_ros.rl.core.seeds import EVAL_SEED
from lgr2_ros.rl.training.trainer import CHECKPOINT
from lgr2_ros.world.maze_route import Mazes

LOGP_DRAWS = 64  # policy samples per state for E[logp]


def load_run(run: Path) -> tuple[Hierarchical, str, gym.Env]:
    """The run's two-level learner as its last checkpoint left it, its task and an env of it."""
    ckpt = torch.load(run / CHECKPOINT, map_location="cpu", weights_only=False)
    env = make_env(ckpt["task"])
    learner = algorithm_class(ckpt["algo"])(env, ckpt["task"], load_config(run / "config.yaml"), ckpt["seed"])
    if not isinstance(learner, Hierarchical):
        raise SystemExit(f"{run}: {ckpt['algo']} has no higher level to probe")
    learner.load_state_dict(ckpt["state"])
    return learner, ckpt["task"], env


def probe(run: Path, episodes: int) -> dict:
    learner, task, env = load_run(run)
    high, space = learner.high, learner.space
    starts = [env.reset(seed=EVAL_SEED + i)[0] for i in range(episodes)]
    obs = np.stack([s["observation"] for s in starts])
    goal = np.stack([s["desired_goal"] for s in starts])
    ag = np.stack([s["achieved_goal"] for s in starts])
    asks = {
        "own": high.act(obs, goal, deterministic=True),
        "goal": space.action(goal, ag),
        "stay": space.action(ag, ag),
    }
    groups = {"all": np.ones(episodes, bool)}
    if task == "maze":
        mazes = Mazes.from_obs(obs)
        clear = mazes.line_of_sight(ag, goal)
        groups |= {"line_of_sight": clear, "walls_in_the_way": ~clear}
        gate = np.concatenate([mazes.first_gate(ag, goal), ag[:, 2:]], axis=1)
        asks["gate"] = space.action(gate, ag)
    q = {name: high.q_value(obs, goal, a) for name, a in asks.items()}
    torch.manual_seed(0)  # the log-probabilities are sampled: the same figures on every run
    with torch.no_grad():
        x = high.inputs(obs, goal).repeat(LOGP_DRAWS, 1)
        logp = high.actor(x)[1].double().numpy().reshape(LOGP_DRAWS, episodes).mean(0)
    alpha = float(high.log_alpha.detach().exp())
    out: dict = {"run": str(run), "task": task, "high_updates": high.updates, "episodes": episodes}
    out |= {"alpha": round(alpha, 4), "gamma": high.cfg.gamma}
    for name, m in groups.items():
        if m.any():
            out[name] = {"episodes": int(m.sum())} | {
                f"q_{a}": round(float(v[m].mean()), 3) for a, v in q.items()
            }
            mean_logp = float(logp[m].mean())
            out[name] |= {
                "logp": round(mean_logp, 3),
                "soft_floor": round(-alpha * mean_logp / (1.0 - high.cfg.gamma), 3),
            }
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", nargs="+", type=Path, help="run folders holding checkpoint.pt and config.yaml")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--out", type=Path, default=None, help="also write the JSON lines here")
    args = p.parse_args()
    torch.set_num_threads(1)
    emit([probe(r, args.episodes) for r in args.run], args.out)


if __name__ == "__main__":
    main()
