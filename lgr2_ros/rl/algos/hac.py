"""HAC (Levy et al. 2019) with SAC levels: hindsight action, hindsight goal and subgoal-testing rows.

For every segment the higher level stores

1. a hindsight action row: the action replaced by the subgoal that was actually achieved
   (the achieved goal at the segment's end), as if the lower level were optimal, with the
   sparse reward -1{||achieved - g*|| > eps} of that reached state;
2. hindsight goal rows: the same rows drawn with g* replaced by an achieved goal from later
   in the episode and the sparse reward recomputed (HER at sample time, ``high_replay``);
3. a subgoal-testing row, on the segments chosen for a test (probability
   ``subgoal_test_prob``, the lower level then acts without exploration noise) whose
   subgoal was missed: the original action, reward -H and discount 0.

H is the higher level's horizon (its actions per episode) and its TD targets are clipped to
[-H, 0], as HAC bounds each level's Q-values by that level's time limit: the penalty is then
the worst value a subgoal can have. With the looser floor -1 / (1 - gamma) of the sparse
reward, Q-values of ordinary rows sank below -H and a missed test looked better than trying.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from lgr2_ros.rl.algos.hierarchy import Hierarchical, HierEpisode
from lgr2_ros.rl.core.high_replay import HighRows
from lgr2_ros.rl.core.replay import RewardFn


class HAC(Hierarchical):
    name: ClassVar[str] = "hac"
    rows_per_segment: ClassVar[int] = 2
    uses_subgoal_tests: ClassVar[bool] = True

    def high_reward(self) -> tuple[RewardFn | None, str, int]:
        return self.low_reward, "reached", self.high_relabel_k

    def high_reward_low(self) -> float | None:
        return -float(self.high_horizon)

    def high_return_low(self) -> float | None:
        return -float(self.high_horizon)

    def segment_reward(self, obs, reached, subgoal, goal, env_return) -> np.ndarray:
        return np.asarray(self.low_reward(reached, goal), np.float32)

    def high_rows(self, ep: HierEpisode) -> HighRows:
        s, e = ep.starts, ep.ends
        n = s.shape[0]
        reached = ep.ag[e]
        hindsight = self.space.action(reached, ep.ag[s])
        missed = ep.tested & (self.low_reward(reached, ep.subgoal[s]) < 0)
        p = np.flatnonzero(missed)
        return HighRows(
            segment=np.concatenate([np.arange(n), p]),
            obs=np.concatenate([ep.obs[s], ep.obs[s][p]]),
            next_obs=np.concatenate([ep.obs[e], ep.obs[e][p]]),
            goal=np.concatenate([ep.goal[s], ep.goal[s][p]]),
            action=np.concatenate([hindsight, ep.high_action[p]]),
            subgoal=np.concatenate([self.space.subgoal(hindsight, ep.ag[s], ep.obs[s]), ep.subgoal[s][p]]),
            reward=np.concatenate(
                [self.low_reward(reached, ep.goal[s]), np.full(p.shape[0], -float(self.high_horizon))]
            ).astype(np.float32),
            discount=np.concatenate([np.ones(n), np.zeros(p.shape[0])]).astype(np.float32),
            fixed=np.concatenate([np.zeros(n, bool), np.ones(p.shape[0], bool)]),
        )
