"""Seeded evaluation of a policy: episode i is reset with seed + i, so runs are comparable."""

from __future__ import annotations

from typing import Any, Protocol

import gymnasium as gym
import numpy as np


class Policy(Protocol):
    """What evaluation and deployment need: a per-episode reset and an action per observation."""

    def reset(self) -> None: ...

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray: ...


def run_episode(env: gym.Env, policy: Policy, seed: int, options: dict[str, Any] | None = None) -> dict:
    obs, _ = env.reset(seed=seed, options=options)
    policy.reset()
    total, steps, info = 0.0, 0, {}
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        total += float(reward)
        steps += 1
        if terminated or truncated:
            break
    return {
        "success": float(info.get("is_success", 0.0)),
        "return": total,
        "steps": steps,
        "final_distance": float(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"])),
    }


def evaluate(
    env: gym.Env, policy: Policy, episodes: int, seed: int = 0, options: dict[str, Any] | None = None
) -> dict:
    """Success rate (success at the episode's last step), mean return and final goal distance.

    ``options`` go to every reset, e.g. ``{"goal": g_star}`` to evaluate an instruction's goal.
    """
    if episodes < 1:
        raise ValueError(f"an evaluation needs at least one episode, got {episodes}")
    runs = [run_episode(env, policy, seed + i, options) for i in range(episodes)]
    return {
        "success_rate": float(np.mean([r["success"] for r in runs])),
        "return_mean": float(np.mean([r["return"] for r in runs])),
        "final_distance": float(np.mean([r["final_distance"] for r in runs])),
        "episodes": episodes,
        "seed": seed,
    }
