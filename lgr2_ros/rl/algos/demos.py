"""Demonstrations from the tasks' scripted experts (the paper allows one, at the lower level).

Demo episodes go to their own replay buffer (with HER, like the agent's own data) and
every update draws a small demo batch next to the regular one; the actor gets a
behaviour-cloning term on it, gated by the Q-filter (Nair et al. 2018: imitate only where
the critic rates the demonstrated action above the policy's own).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from lgr2_ros.rl.core.replay import EpisodeReplay, RewardFn
from lgr2_ros.rl.core.rollout import Episode, rollout

# Demonstration resets are seeded far from the training and evaluation episode seeds.
DEMO_SEED_OFFSET = 1_000_003


def collect_demonstrations(
    env: gym.Env, episodes: int, seed: int, successful_only: bool = True, record_states: bool = False
) -> list[Episode]:
    """Run the task's scripted expert; keep successful episodes (up to 10x tries). The same
    ``seed`` gives the same demonstrations, so a caller can ask again for their states."""
    from lgr2_ros.envs.experts import make_expert

    expert = make_expert(env)
    demos: list[Episode] = []
    for attempt in range(10 * episodes):
        if len(demos) == episodes:
            break
        expert.reset()
        ep = rollout(env, expert.act, seed + DEMO_SEED_OFFSET + attempt, record_states)
        if ep.success or not successful_only:
            demos.append(ep)
    if len(demos) < episodes:
        raise RuntimeError(
            f"the expert succeeded in only {len(demos)} of {10 * episodes} demonstration tries"
        )
    return demos


def demo_buffer(demos: list[Episode], horizon: int, reward_fn: RewardFn, relabel_k: int) -> EpisodeReplay:
    first = demos[0]
    buf = EpisodeReplay(
        horizon * len(demos),
        horizon,
        first.obs.shape[1],
        first.ag.shape[1],
        first.action.shape[1],
        reward_fn,
        relabel_k,
    )
    for ep in demos:
        buf.add_episode(ep.obs, ep.ag, ep.goal, ep.action)
    return buf


def demo_arrays(demos: list[Episode]) -> tuple[np.ndarray, np.ndarray]:
    """All demo observations and goals (desired and achieved), for the normalisers."""
    return (
        np.concatenate([d.obs for d in demos]),
        np.concatenate([np.concatenate([d.goal, d.ag]) for d in demos]),
    )


def demonstration_metadata(demos: list[Episode], start_prob: float) -> dict:
    """An exported policy's ``demonstration`` entry: how many it learned from, where they came
    from, and how often training episodes started from their states."""
    return {
        "episodes": len(demos),
        "source": "lgr2_ros.envs.experts scripted expert",
        "weights": "demonstration" if demos else None,
        "start_prob": start_prob,
    }


def demonstration_weights(demos: list[Episode]) -> dict:
    """The first demonstration's arrays as the policy folder's ``demonstration`` weights (none without)."""
    if not demos:
        return {}
    import torch

    return {
        "demonstration": {
            name: torch.from_numpy(getattr(demos[0], name)) for name in ("obs", "ag", "goal", "action")
        }
    }
