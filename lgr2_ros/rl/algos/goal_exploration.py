"""Goal exploration for a flat goal-conditioned learner: now and then, act toward a random goal.

A two-level agent explores in goal space for free: with probability ``random_eps`` its higher
level emits a uniform subgoal, which the lower level then pursues for k ticks, and the lower
replay stores that subgoal as the goal. A flat SAC+HER agent only explores per action. This
gives the flat agent the same thing, so the two can be compared with the decomposition as the
only difference: at every k-th tick, with probability ``eps`` (always during warm-up, as the
hierarchy's uniform warm-up subgoals), the actor is conditioned for the next k ticks on a goal
drawn uniformly from the task's subgoal box, and that goal is what the episode stores.

Options (``FlatOptions``): ``goal_explore_eps`` (0, the default, is off: the paper's L2R) and
``goal_explore_k`` (ticks per drawn goal; default round(sqrt(horizon)), the hierarchies' k).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from lgr2_ros.rl.algos.options import FlatOptions
from lgr2_ros.world.tasks import default_k

Act = Callable[[dict[str, np.ndarray]], np.ndarray]


@dataclass(frozen=True)
class GoalExploration:
    eps: float
    k: int
    low: np.ndarray  # the subgoal box (fixed coordinates have low == high)
    high: np.ndarray

    @classmethod
    def from_options(cls, opts: FlatOptions, env: gym.Env, horizon_steps: int) -> GoalExploration | None:
        """None when off; a k longer than the episode is an error that names the option."""
        eps = opts.goal_explore_eps
        k = default_k(horizon_steps) if opts.goal_explore_k is None else opts.goal_explore_k
        if not 1 <= k <= horizon_steps:
            raise ValueError(f"goal_explore_k must be a whole number in 1..{horizon_steps}, got {k!r}")
        if eps == 0.0:
            return None
        u = env.unwrapped
        low, high = np.asarray(u.subgoal_low, np.float64), np.asarray(u.subgoal_high, np.float64)
        return cls(float(eps), k, low, high)

    def wrap(self, act: Act, rng: np.random.Generator, warmup: bool) -> tuple[Act, list[np.ndarray]]:
        """``act`` conditioned on the explored goals, and the list it fills with the goal of every tick."""
        used: list[np.ndarray] = []
        drawn: np.ndarray | None = None

        def explored(obs: dict[str, np.ndarray]) -> np.ndarray:
            nonlocal drawn
            if len(used) % self.k == 0:
                draw = warmup or rng.random() < self.eps
                drawn = rng.uniform(self.low, self.high).astype(np.float32) if draw else None
            g = obs["desired_goal"] if drawn is None else drawn
            used.append(g)
            return act({**obs, "desired_goal": g})

        return explored, used
