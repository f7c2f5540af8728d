"""LGR2 (Algorithm 1) and its LGR2-No-HER ablation.

The higher level's stored reward (the sum of the k lower rewards, which depends on the lower
policy that collected it) is never used: every sampled row is re-scored by the language reward
r_phi, and with HER its final goal is replaced by an achieved goal of the same higher-level
trajectory and r_phi recomputed for it. r_phi comes from the language stage's ``RewardParams``
(the ``reward_params`` option, a JSON path or dict, as for L2R); without one it is the task's
sparse reward, which is what default parameters compile to. ``rphi_on`` picks what r_phi scores:
the state reached k ticks later or the subgoal.
"""

from __future__ import annotations

from functools import cached_property
from typing import ClassVar

import numpy as np

from lgr2_ros.rl.algos.hierarchy import Hierarchical
from lgr2_ros.rl.algos.l2r import language_reward, reward_floor
from lgr2_ros.rl.algos.options import LGR2Options
from lgr2_ros.rl.core.replay import RewardFn


class LGR2(Hierarchical):
    name: ClassVar[str] = "lgr2"
    Options: ClassVar[type] = LGR2Options
    hindsight: ClassVar[bool] = True

    @cached_property
    def _language(self) -> tuple[RewardFn, dict | None]:
        """r_phi and its parameters, built from the options on first use (the hierarchy's replay
        asks for them while it is being built)."""
        return language_reward(self.env, self.opts.reward_params, self.task)

    @property
    def r_phi(self) -> RewardFn:
        return self._language[0]

    @property
    def reward_params(self) -> dict | None:
        return self._language[1]

    def high_reward(self) -> tuple[RewardFn | None, str, int]:
        return self.r_phi, self.opts.rphi_on, self.high_relabel_k if self.hindsight else 0

    def high_reward_low(self) -> float | None:
        return reward_floor(self.reward_params)

    def segment_reward(self, obs, reached, subgoal, goal, env_return) -> np.ndarray:
        point = reached if self.opts.rphi_on == "reached" else subgoal
        return np.asarray(self.r_phi(point, goal, obs=obs), np.float32)

    def extra_metadata(self) -> dict:
        return {
            "reward_params": self.reward_params,
            "reward": "r_phi" if self.reward_params else "task sparse reward (no reward params given)",
            "rphi_on": self.opts.rphi_on,
            "high_her": self.hindsight,
        }


class LGR2NoHER(LGR2):
    """The ablation of the paper's Figure 3: r_phi relabeling, no hindsight goals at the higher level."""

    name: ClassVar[str] = "lgr2_no_her"
    hindsight: ClassVar[bool] = False
