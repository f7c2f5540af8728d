"""The L2R baseline: single-level SAC + HER that optimises the language reward r_phi.

The paper's L2R optimises the translated reward with MuJoCo MPC; here, as in the paper's
comparison (section 5), an RL agent replaces the MPC. The reward parameters come from the
language stage (``RewardParams`` JSON, e.g. written by ``lgr2 translate``) given as
the ``reward_params`` option (a path or a dict), refused when they were made for another
task; HER replaces g* per sample while the instruction's tolerance, waypoints and weights
stay. Without parameters, r_phi is the task's sparse reward, which is also what default
RewardParams compile to.
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
import numpy as np

from lgr2_ros.rl.algos.options import L2ROptions
from lgr2_ros.rl.algos.sac_her import SACHER
from lgr2_ros.rl.core.replay import RewardFn, env_reward_fn
from lgr2_ros.rl.core.reward_task import load_reward_params


def language_reward(
    env: gym.Env, reward_params: str | dict | None, task: str
) -> tuple[RewardFn, dict | None]:
    """r_phi as ``(achieved (N, G), goal (N, G), obs=(N, obs_dim)) -> (N,)`` and its parameters.

    Parameters made for another task than ``task`` raise ``RewardParamsError`` (a ValueError).
    """
    if reward_params is None:
        return env_reward_fn(env), None
    from lgr2_ros.language import RewardFunction

    params = load_reward_params(reward_params, task)
    r_phi = RewardFunction(params)

    def reward(achieved: np.ndarray, goal: np.ndarray, obs: np.ndarray | None = None) -> np.ndarray:
        return np.asarray(r_phi(achieved, goal, obs=obs), np.float32)

    return reward, params.to_dict()


def reward_floor(reward_params: dict | None) -> float | None:
    """The most negative one-step r_phi: -1 for the sparse reward, None (unbounded) with dense terms,
    so that TD targets are clipped to the sparse return range only when that is the range."""
    if reward_params is None:
        return -1.0
    from lgr2_ros.language import RewardParams

    return -1.0 if RewardParams.from_dict(reward_params).sparse else None


class L2R(SACHER):
    name: ClassVar[str] = "l2r"
    Options: ClassVar[type] = L2ROptions

    def reward(self) -> tuple[RewardFn, float | None]:
        reward_fn, self.reward_params = language_reward(self.env, self.opts.reward_params, self.task)
        return reward_fn, reward_floor(self.reward_params)

    def metadata(self, info: dict) -> dict:
        return {
            **super().metadata(info),
            "reward_params": self.reward_params,
            "reward": "r_phi" if self.reward_params else "task sparse reward (no reward params given)",
        }
