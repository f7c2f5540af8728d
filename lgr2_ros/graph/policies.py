"""Policies the planner and the controller run: the scripted expert or an exported folder.

Both nodes take a ``policy`` parameter: ``expert`` or a policy folder (lgr2_ros.rl.core.policy_io).
A hierarchical folder's policy object (lgr2_ros.rl.algos.hierarchy) has ``subgoal(obs) -> xyz``
(higher level), ``low_level.act(obs) -> 4-d`` (lower level, ``desired_goal`` = the subgoal)
and its ``k``. A flat policy has only
``act``: the planner then passes the final goal through as the subgoal, which is exactly
the goal such a policy was trained on. The scripted planner does the same, except in the
maze, where it emits the cell k steps ahead on the shortest path (real intermediate goals).
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Protocol

import numpy as np

from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import MazeLayout, grid_path


class HighLevel(Protocol):
    def reset(self) -> None: ...
    def subgoal(self, obs: dict[str, np.ndarray]) -> np.ndarray: ...


class LowLevel(Protocol):
    def reset(self) -> None: ...
    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray: ...


class PassThroughPlanner:
    """Subgoal = the final goal (for the scripted expert and flat policies)."""

    def reset(self) -> None:
        """Stateless."""

    def subgoal(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.asarray(obs["desired_goal"], dtype=float).copy()


class MazePathPlanner:
    """The centre of the cell ``k`` steps ahead on a shortest path (the goal itself at the end)."""

    def __init__(self, k: int) -> None:
        self.k = k
        self.layout: MazeLayout | None = None

    def reset(self) -> None:
        """Stateless: the path is replanned from the observation each time."""

    def subgoal(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        goal = np.asarray(obs["desired_goal"], dtype=float)
        if self.layout is None:
            return goal.copy()
        lay = self.layout
        here = lay.cell_of(*obs["achieved_goal"][:2])
        there = lay.cell_of(*goal[:2])
        try:
            path = grid_path(lay.grid, here, there)
        except ValueError:
            return goal.copy()
        if len(path) - 1 <= self.k:
            return goal.copy()
        x, y = lay.cell_center(*path[self.k])
        return np.array([x, y, ws.WORK_Z])


def _load(spec: str, task: str):
    # torch is imported only for policy folders
    from lgr2_ros.rl.algos.registry import load_policy

    return load_policy(spec, task=task)


def make_high_level(spec: str, task: str, k: int) -> tuple[HighLevel, int]:
    """The higher level and its k; ``k`` = 0 asks for the policy's own k (0 if it has none)."""
    if spec == "expert":
        return (MazePathPlanner(k) if task == "maze" else PassThroughPlanner()), k
    policy = _load(spec, task)
    k = k or int(getattr(policy, "k", 0))
    return (policy if hasattr(policy, "subgoal") else PassThroughPlanner()), k


def make_low_level(spec: str, task: str) -> LowLevel:
    if spec == "expert":
        from lgr2_ros.envs.experts import make_expert

        return make_expert(
            SimpleNamespace(task_name=task, grid_width=ws.MAZE_CELLS, grid_height=ws.MAZE_CELLS)
        )
    policy = _load(spec, task)
    return getattr(policy, "low_level", policy)  # a hierarchical policy's lower level alone
