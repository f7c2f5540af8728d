"""Flat (single-level) goal-conditioned SAC + HER, optionally with demonstrations + BC.

The reward used for learning is a plug-in ``reward_fn(achieved, goal, obs=)``: the task's
sparse reward by default, r_phi for the L2R baseline. Exploration follows appendix A.1:
a uniformly random action with probability ``random_eps``, otherwise the SAC sample plus
Gaussian noise of std ``noise_eps``; with ``goal_explore_eps`` it also acts toward random goals
for k ticks at a time, as a hierarchy's random subgoals do (``goal_exploration``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch

from lgr2_ros.envs import horizon
from lgr2_ros.rl.algos.base import Algorithm
from lgr2_ros.rl.algos.demos import (
    collect_demonstrations,
    demo_arrays,
    demo_buffer,
    demonstration_metadata,
    demonstration_weights,
)
from lgr2_ros.rl.algos.goal_exploration import GoalExploration
from lgr2_ros.rl.algos.options import FlatOptions
from lgr2_ros.rl.core import policy_io
from lgr2_ros.rl.core.config import Config
from lgr2_ros.rl.core.replay import Batch, EpisodeReplay, RewardFn, env_reward_fn
from lgr2_ros.rl.core.rollout import Episode, rollout
from lgr2_ros.rl.core.sac import METRICS, Acting, ActingCopy, SACAgent


class AgentPolicy:
    """The agent's deterministic actor as an evaluation ``Policy`` (batch of one)."""

    def __init__(self, agent: SACAgent) -> None:
        self.agent = agent

    def reset(self) -> None:
        """Stateless between steps."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.agent.act(obs["observation"][None], obs["desired_goal"][None], deterministic=True)[0]


class SACHER(Algorithm):
    name: ClassVar[str] = "sac"
    Options: ClassVar[type] = FlatOptions

    def __init__(self, env: gym.Env, task: str, cfg: Config, seed: int) -> None:
        super().__init__(env, task, cfg, seed)
        self.horizon = horizon(env)
        self.reward_fn, reward_low = self.reward()
        self.rng = np.random.default_rng(seed)
        self.goal_explore = GoalExploration.from_options(self.opts, env, self.horizon)
        self.agent = SACAgent(
            self.obs_dim, self.goal_dim, self.act_dim, cfg, self.act_low, self.act_high, reward_low
        )
        self.replay = EpisodeReplay(
            cfg.buffer_size,
            self.horizon,
            self.obs_dim,
            self.goal_dim,
            self.act_dim,
            self.reward_fn,
            cfg.relabel_k,
        )
        self.demos = None
        self.demo_episodes: list[Episode] = []
        if cfg.demo_episodes > 0:
            self.demo_episodes = collect_demonstrations(env, cfg.demo_episodes, seed)
            self.demos = demo_buffer(self.demo_episodes, self.horizon, self.reward_fn, cfg.relabel_k)
            self.agent.update_normalizers(*demo_arrays(self.demo_episodes))

    def reward(self) -> tuple[RewardFn, float | None]:
        """The reward HER relabels with, and its most negative one-step value (None: unbounded)."""
        return env_reward_fn(self.env), -1.0

    @property
    def updates(self) -> int:
        return self.agent.updates

    # ---- acting -----------------------------------------------------------------------------------
    def _explore(self, obs: dict[str, np.ndarray], agent: Acting, rng: np.random.Generator) -> np.ndarray:
        if rng.random() < self.cfg.random_eps:
            return rng.uniform(self.act_low, self.act_high)
        a = agent.act(obs["observation"][None], obs["desired_goal"][None])[0]
        if self.cfg.noise_eps > 0:
            scale = self.cfg.noise_eps * (self.act_high - self.act_low) / 2
            a = a + scale * rng.standard_normal(self.act_dim)
        return np.clip(a, self.act_low, self.act_high)

    def rollout_episode(
        self, env: gym.Env, seed: int, random_actions: bool, agent: Acting, rng: np.random.Generator
    ) -> tuple[Episode, dict[str, float]]:
        """One exploration episode acted by ``agent`` with ``rng``, not stored: ``collect_episode``
        with the learner's own, or the trainer's collector thread with an ``acting_copy``."""

        def act(obs: dict[str, np.ndarray]) -> np.ndarray:
            if random_actions:
                return rng.uniform(self.act_low, self.act_high)
            return self._explore(obs, agent, rng)

        goals = None
        if self.goal_explore is not None:
            act, goals = self.goal_explore.wrap(act, rng, warmup=random_actions)
        ep = rollout(env, act, seed)
        if goals is not None:  # the goals the actor was conditioned on, not g*
            ep = dataclasses.replace(ep, goal=np.asarray(goals, np.float32))
        return ep, {"steps": ep.steps, "success": ep.success, "return": ep.reward}

    def store_episode(self, ep: Episode) -> None:
        """Into the replay and the normalisers."""
        self.replay.add_episode(ep.obs, ep.ag, ep.goal, ep.action)
        self.agent.update_normalizers(ep.obs, np.concatenate([ep.goal, ep.ag]))

    def acting_copy(self, seed: int) -> ActingCopy:
        """A copy of the actor and normalisers for ``rollout_episode`` in another thread (``sync`` it)."""
        return ActingCopy(self.agent, seed)

    def collect_episode(self, env: gym.Env, seed: int, random_actions: bool) -> dict[str, float]:
        ep, stats = self.rollout_episode(env, seed, random_actions, self.agent, self.rng)
        self.store_episode(ep)
        return stats

    # ---- learning ---------------------------------------------------------------------------------
    def update(self, n: int) -> dict[str, float]:
        if n <= 0 or self.replay.size == 0:
            return {}
        total = torch.zeros(len(METRICS))
        if self.cfg.update_threads == 1:
            for _ in range(n):
                total += self.agent.update(*self._sample())
        else:  # chunks whose two halves exchange weights once (sac._SplitUpdate)
            for start in range(0, n, self.cfg.thread_sync_every):
                size = min(self.cfg.thread_sync_every, n - start)
                total += self.agent.update_chunk([self._sample() for _ in range(size)])
        means = (total / n).tolist()
        return {f"train/{k}": v for k, v in zip(METRICS, means, strict=True)}

    def _sample(self) -> tuple[Batch, Batch | None]:
        batch = self.replay.sample(self.cfg.batch_size, self.rng)
        return batch, None if self.demos is None else self.demos.sample(self.cfg.demo_batch, self.rng)

    def eval_policy(self) -> AgentPolicy:
        return AgentPolicy(self.agent)

    # ---- state ------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "agent": self.agent.state_dict(),
            "replay": self.replay.state_dict(),
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict) -> None:
        self.agent.load_state_dict(state["agent"])
        self.replay.load_state_dict(state["replay"])
        self.rng.bit_generator.state = state["rng"]

    def metadata(self, info: dict) -> dict:
        a, cfg = self.agent, self.cfg
        return {
            **self.task_metadata(),
            "network": {"hidden": cfg.hidden, "layers": cfg.layers, "activation": cfg.activation},
            "obs_encoding": a.encoding.name,
            "normalizer": {
                "obs_mean": a.obs_norm.mean.tolist(),
                "obs_std": a.obs_norm.std.tolist(),
                "goal_mean": a.goal_norm.mean.tolist(),
                "goal_std": a.goal_norm.std.tolist(),
                "clip": cfg.norm_clip,
                "clip_obs": cfg.clip_obs,
            },
            "action_scale": a.action_scale.tolist(),
            "action_bias": a.action_bias.tolist(),
            "k": 1,
            "horizon": self.horizon,
            "preset": cfg.preset,
            "seed": self.seed,
            "demonstration": demonstration_metadata(self.demo_episodes, cfg.demo_start_prob),
            **info,
        }

    def export(self, folder: Path, info: dict) -> Path:
        weights = {"actor": self.agent.actor.state_dict()}
        weights |= demonstration_weights(self.demo_episodes)
        return policy_io.write_policy_folder(folder, self.metadata(info), weights)
