"""HIER: vanilla hierarchical SAC, the paper's baseline for non-stationarity.

The higher level learns from the reward it stored, the sum of the k lower (environment)
rewards collected by whatever lower policy ran then, with no relabeling of any kind: as
the lower policy improves, old rows describe a lower level that no longer exists.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from lgr2_ros.rl.algos.hierarchy import Hierarchical
from lgr2_ros.rl.core.replay import RewardFn


class HIER(Hierarchical):
    name: ClassVar[str] = "hier"

    def high_reward(self) -> tuple[RewardFn | None, str, int]:
        return None, "reached", 0

    def high_reward_low(self) -> float | None:
        return -float(self.k)

    def segment_reward(self, obs, reached, subgoal, goal, env_return) -> np.ndarray:
        return np.asarray(env_return, np.float32)
