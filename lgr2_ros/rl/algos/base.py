"""The interface between the trainer and a learning algorithm.

The trainer only schedules: it asks an algorithm to collect an episode, to take n
gradient updates, for a policy to evaluate, for its state (checkpoints) and to export
itself. Everything algorithm-specific (one level or two, HER, r_phi, demonstrations)
lives behind this interface, so a new algorithm is one class plus one line in ``registry``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np

from lgr2_ros.rl.algos.options import NoOptions, parse_options
from lgr2_ros.rl.core.config import Config
from lgr2_ros.rl.core.evaluation import Policy


class Algorithm(ABC):
    """One trainable agent for one task. Subclasses set ``name``, ``kind`` (export format) and
    ``Options``, the dataclass of their options (parsed from ``cfg.extra`` into ``self.opts``)."""

    name: ClassVar[str]
    kind: ClassVar[str] = "flat"
    Options: ClassVar[type] = NoOptions

    def __init__(self, env: gym.Env, task: str, cfg: Config, seed: int) -> None:
        self.env, self.task, self.cfg, self.seed = env, task, cfg, seed
        self.opts = parse_options(type(self).Options, cfg.extra, self.name)
        spaces = env.observation_space
        self.obs_dim = spaces["observation"].shape[0]
        self.goal_dim = spaces["desired_goal"].shape[0]
        self.act_low = env.action_space.low.astype(np.float64)
        self.act_high = env.action_space.high.astype(np.float64)
        self.act_dim = self.act_low.shape[0]

    @abstractmethod
    def collect_episode(self, env: gym.Env, seed: int, random_actions: bool) -> dict[str, float]:
        """Run one exploration episode from ``env.reset(seed=seed)``, store it; return at least
        ``steps``, ``success`` and ``return``."""

    @abstractmethod
    def update(self, n: int) -> dict[str, float]:
        """Take ``n`` gradient updates; return their mean metrics (one host sync per call)."""

    @abstractmethod
    def eval_policy(self) -> Policy:
        """The deterministic policy to evaluate (the same one ``export`` writes)."""

    @abstractmethod
    def state_dict(self) -> dict:
        """Everything needed to continue bit for bit: networks, optimisers, replay, RNGs."""

    @abstractmethod
    def load_state_dict(self, state: dict) -> None: ...

    def task_metadata(self) -> dict:
        """The keys every exported policy starts with: what it was trained on and its sizes."""
        u = self.env.unwrapped
        return {
            "task": self.task,
            "algorithm": self.name,
            "kind": self.kind,
            "obs_dim": self.obs_dim,
            "goal_dim": self.goal_dim,
            "act_dim": self.act_dim,
            "obs_layout": getattr(u, "obs_layout", {"observation": [0, self.obs_dim]}),
            "goal_layout": getattr(u, "goal_layout", "achieved_goal"),
            "distance_threshold": float(getattr(u, "distance_threshold", float("nan"))),
        }

    @abstractmethod
    def export(self, folder: Path, info: dict) -> Path:
        """Write a deployable policy folder; ``info`` adds training steps and eval success."""
