"""One episode in a goal environment, recorded as the arrays the episode replay buffer stores."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np


@dataclass
class Episode:
    obs: np.ndarray  # (L+1, obs_dim)
    ag: np.ndarray  # (L+1, goal_dim) achieved goals
    goal: np.ndarray  # (L, goal_dim) desired goals
    action: np.ndarray  # (L, act_dim)
    reward: float  # the environment's return
    success: float  # info["is_success"] at the last step
    states: np.ndarray | None = None  # (L, state_dim) simulator state before each action, if recorded

    @property
    def steps(self) -> int:
        return self.action.shape[0]


def rollout(
    env: gym.Env, act: Callable[[dict[str, np.ndarray]], np.ndarray], seed: int, record_states: bool = False
) -> Episode:
    """Run ``act`` from ``env.reset(seed=seed)`` until the episode ends; with ``record_states`` also
    keep the simulator state before each action (``env.unwrapped.sim_state()``)."""
    obs, _ = env.reset(seed=seed)
    o, ag, g, a, states = [obs["observation"]], [obs["achieved_goal"]], [], [], []
    total, info = 0.0, {}
    while True:
        if record_states:
            states.append(env.unwrapped.sim_state())
        action = np.asarray(act(obs), np.float32)
        g.append(obs["desired_goal"])
        obs, reward, terminated, truncated, info = env.step(action)
        o.append(obs["observation"])
        ag.append(obs["achieved_goal"])
        a.append(action)
        total += float(reward)
        if terminated or truncated:
            break
    return Episode(
        np.asarray(o, np.float32),
        np.asarray(ag, np.float32),
        np.asarray(g, np.float32),
        np.asarray(a, np.float32),
        total,
        float(info.get("is_success", 0.0)),
        np.asarray(states) if record_states else None,
    )
