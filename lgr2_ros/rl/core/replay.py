"""Episode replay buffer with hindsight relabeling ('future' strategy) at sample time.

Whole episodes live in preallocated numpy ring buffers: observations and achieved goals
have T+1 entries per episode, actions and desired goals T. Relabeling happens when a
batch is drawn, so the reward is always recomputed by the *current* reward function:
the environment's sparse ``compute_reward`` by default, or any plug-in with the same
signature (the language stage's r_phi), ``reward_fn(achieved (N, G), goal (N, G), obs=(N, obs_dim))
-> (N,)``; ``obs`` is the observation the transition starts from (the maze's r_phi reads its walls).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

RewardFn = Callable[..., np.ndarray]


def env_reward_fn(env) -> RewardFn:
    """The task's own vectorised sparse reward behind the r_phi interface."""
    compute = env.unwrapped.compute_reward

    def reward(achieved: np.ndarray, goal: np.ndarray, obs: np.ndarray | None = None) -> np.ndarray:
        return np.asarray(compute(achieved, goal, {}), np.float32)

    return reward


@dataclass
class Batch:
    obs: np.ndarray
    goal: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    # Episode index, time index and the index of the achieved goal used (t+1..T when relabeled, -1 if not,
    # -2 for FinalGoalReplay's final goals);
    # kept so tests and diagnostics can check where each relabeled goal came from.
    episode: np.ndarray
    t: np.ndarray
    goal_t: np.ndarray
    # Per-sample discount factor on gamma (0: the row does not bootstrap, e.g. HAC's penalties);
    # None is 1 everywhere.
    discount: np.ndarray | None = None


class EpisodeReplay:
    def __init__(
        self,
        capacity_transitions: int,
        horizon: int,
        obs_dim: int,
        goal_dim: int,
        act_dim: int,
        reward_fn: RewardFn,
        relabel_k: int = 4,
    ) -> None:
        """``relabel_k`` future goals per real one: k/(k+1) of the samples are relabeled (0.8 for k=4)."""
        self.capacity = max(1, capacity_transitions // horizon)
        self.horizon = horizon
        self.reward_fn = reward_fn
        self.future_p = 1.0 - 1.0 / (1.0 + relabel_k) if relabel_k > 0 else 0.0
        n, h = self.capacity, horizon
        self.obs = np.zeros((n, h + 1, obs_dim), np.float32)
        self.ag = np.zeros((n, h + 1, goal_dim), np.float32)
        self.goal = np.zeros((n, h, goal_dim), np.float32)
        self.action = np.zeros((n, h, act_dim), np.float32)
        self.length = np.zeros(n, np.int64)
        self.size = 0
        self.next = 0
        self.episodes_added = 0

    @property
    def transitions(self) -> int:
        return int(self.length[: self.size].sum())

    def add_episode(self, obs: np.ndarray, ag: np.ndarray, goal: np.ndarray, action: np.ndarray) -> None:
        """Store one episode: obs/ag of length L+1, goal/action of length L (L <= horizon)."""
        length = action.shape[0]
        if not 0 < length <= self.horizon or obs.shape[0] != length + 1 or ag.shape[0] != length + 1:
            raise ValueError(
                f"episode shapes do not fit horizon {self.horizon}: obs {obs.shape}, "
                f"ag {ag.shape}, action {action.shape}"
            )
        i = self.next
        self.obs[i, : length + 1] = obs
        self.ag[i, : length + 1] = ag
        self.goal[i, :length] = goal
        self.action[i, :length] = action
        self.length[i] = length
        self.next = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.episodes_added += 1

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        if self.size == 0:
            raise RuntimeError("sampling from an empty replay buffer")
        ep, t, goal, goal_t = self._goals(batch_size, rng)
        next_ag = self.ag[ep, t + 1]
        obs = self.obs[ep, t]
        reward = np.asarray(self.reward_fn(next_ag, goal, obs=obs), np.float32)
        return Batch(
            obs=obs,
            goal=goal,
            action=self.action[ep, t],
            reward=reward,
            next_obs=self.obs[ep, t + 1],
            episode=ep,
            t=t,
            goal_t=goal_t,
        )

    def _goals(self, batch_size: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
        """(episode, t, goal, goal_t) of a batch: the stored goal, or a future achieved one (HER)."""
        ep = rng.integers(0, self.size, batch_size)
        length = self.length[ep]
        t = (rng.random(batch_size) * length).astype(np.int64)
        goal = self.goal[ep, t].copy()
        her = rng.random(batch_size) < self.future_p
        # A future achieved goal: index in t+1 .. L (ag[t+1] is the state reached by this action).
        future = t + 1 + (rng.random(batch_size) * (length - t)).astype(np.int64)
        goal[her] = self.ag[ep[her], future[her]]
        return ep, t, goal, np.where(her, future, -1)

    def state_dict(self) -> dict:
        n = self.size
        return {
            "obs": self.obs[:n].copy(),
            "ag": self.ag[:n].copy(),
            "goal": self.goal[:n].copy(),
            "action": self.action[:n].copy(),
            "length": self.length[:n].copy(),
            "size": self.size,
            "next": self.next,
            "episodes_added": self.episodes_added,
        }

    def load_state_dict(self, state: dict) -> None:
        n = int(state["size"])
        if n > self.capacity or state["obs"].shape[1:] != self.obs.shape[1:]:
            raise ValueError("replay checkpoint does not match this buffer's capacity or shapes")
        for name in ("obs", "ag", "goal", "action", "length"):
            getattr(self, name)[:n] = state[name]
        self.size, self.next, self.episodes_added = n, int(state["next"]), int(state["episodes_added"])


class FinalGoalReplay(EpisodeReplay):
    """A lower-level replay that also keeps the final goal g* of every tick.

    A share ``final_p`` of each batch is conditioned on g* (goal_t -2) in place of the subgoal
    or its hindsight goal, so the lower level keeps training on far goals even while the higher
    level asks for short hops (the lower level is goal-conditioned, so any goal is valid data).
    """

    FINAL = -2  # goal_t of a sample conditioned on g*

    def __init__(self, *args: Any, final_p: float, **kwargs: Any) -> None:
        """``args``/``kwargs`` as ``EpisodeReplay``; ``final_p`` in (0, 1)."""
        if not 0.0 < final_p < 1.0:
            raise ValueError(f"final_p must lie in (0, 1), got {final_p}")
        super().__init__(*args, **kwargs)
        self.final_p = final_p
        self.final_goal = np.zeros_like(self.goal)

    def add_episode(
        self, obs: np.ndarray, ag: np.ndarray, goal: np.ndarray, action: np.ndarray, final_goal: np.ndarray
    ) -> None:
        """As ``EpisodeReplay.add_episode``, plus ``final_goal``: g* at each of the L ticks."""
        if final_goal.shape != goal.shape:
            raise ValueError(f"final_goal {final_goal.shape} must have the goal's shape {goal.shape}")
        i = self.next
        super().add_episode(obs, ag, goal, action)
        self.final_goal[i, : action.shape[0]] = final_goal

    def _goals(self, batch_size: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
        ep, t, goal, goal_t = super()._goals(batch_size, rng)
        final = rng.random(batch_size) < self.final_p
        goal[final] = self.final_goal[ep[final], t[final]]
        return ep, t, goal, np.where(final, self.FINAL, goal_t)

    def state_dict(self) -> dict:
        return {**super().state_dict(), "final_goal": self.final_goal[: self.size].copy()}

    def load_state_dict(self, state: dict) -> None:
        if "final_goal" not in state:
            raise ValueError("replay checkpoint has no final goals: it was saved without low_final_goal_p")
        super().load_state_dict(state)
        self.final_goal[: self.size] = state["final_goal"]
