"""The planner's core: a subgoal in force at every tick, a new one every k ticks, success once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgr2_ros.graph.policies import HighLevel
from lgr2_ros.graph.state import ObservationBuilder, Snapshot
from lgr2_ros.world.tasks import spec, subgoal_bounds


@dataclass(frozen=True)
class PlannerStep:
    subgoal: np.ndarray
    new: bool  # chosen at this tick (every k ticks)
    success: bool  # the goal was reached at this tick for the first time
    distance: float  # the task's goal error: the largest sub-task's (one for the xyz tasks)


class PlannerCore:
    def __init__(self, task: str, k: int, high: HighLevel, builder: ObservationBuilder) -> None:
        if k < 1:
            raise ValueError(f"k must be at least 1 tick, got {k}")
        self.task, self.k, self.high, self.builder = task, k, high, builder
        self.spec = spec(task)
        self.goal: np.ndarray | None = None
        self.tolerance = 0.05
        self._ticks = 0
        self._subgoal: np.ndarray | None = None
        self._succeeded = False
        self._last_stamp, self._last_distance = -1, float("inf")

    def set_goal(self, goal: np.ndarray, tolerance: float) -> None:
        """A new episode: the next tick chooses a subgoal at once."""
        self.goal = np.asarray(goal, dtype=float).copy()
        self.tolerance = float(tolerance)
        self._ticks, self._subgoal, self._succeeded = 0, None, False
        self._last_stamp = -1
        self.high.reset()
        self.builder.reset()

    def clear_goal(self) -> None:
        self.goal, self._subgoal = None, None

    def on_tick(self, s: Snapshot) -> PlannerStep | None:
        """None when there is no goal (the planner then publishes nothing)."""
        if self.goal is None:
            return None
        if s.stamp_ns == self._last_stamp and self._subgoal is not None:  # a re-sent tick: same answer
            return PlannerStep(self._subgoal.copy(), False, False, self._last_distance)
        obs = self.builder.build(s, self.goal)
        new = self._ticks % self.k == 0 or self._subgoal is None
        if new:
            low, high = subgoal_bounds(self.task, self.builder.layout)
            sg = np.asarray(self.high.subgoal(obs), dtype=float).reshape(-1)
            if sg.shape != (3,) or not np.all(np.isfinite(sg)):
                raise ValueError(f"the higher-level policy returned an invalid subgoal {sg.tolist()}")
            self._subgoal = np.clip(sg, low, high)
        self._ticks += 1
        d = float(self.spec.goal_error(obs["achieved_goal"], self.goal))
        self._last_stamp, self._last_distance = s.stamp_ns, d
        success = d <= self.tolerance and not self._succeeded
        self._succeeded |= success
        assert self._subgoal is not None
        return PlannerStep(self._subgoal.copy(), new, success, d)
