"""Scripted experts: the single demonstration the paper allows, and the demo and test driver.

Each expert reads only the observation dict, as a policy would, so the same expert can
drive the simulator in-process or through the ROS topics. ``act`` is stateless: the
phase (approach, grasp, carry, release) is decided from the observation each tick, which
makes the experts recover by themselves when a grasp slips.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import grid_path

_CLOSED, _OPEN = -1.0, 1.0


class Expert(Protocol):
    def reset(self) -> None: ...
    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray: ...


def _toward(current: np.ndarray, target: np.ndarray, grip: float, gain: float = 1.0) -> np.ndarray:
    """The 4-d action that moves the gripper by (target - current), clipped to one step."""
    delta = np.clip(gain * (target - current) / ws.ACTION_SCALE, -1.0, 1.0)
    return np.array([delta[0], delta[1], delta[2], grip], dtype=np.float32)


class PickPlaceExpert:
    """Approach from above, descend with open fingers, close, carry to the goal and hold."""

    def reset(self) -> None:
        """Stateless: nothing to forget between episodes."""

    def _carry(self, grip: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return _toward(grip, goal, _CLOSED)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        o = obs["observation"]
        grip, block, fingers = o[0:3], o[3:6], o[9:11]
        goal = obs["desired_goal"]
        rel = block - grip
        # The block sits between the closed fingers (it may slide a little along their faces).
        between = abs(rel[0]) < 0.015 and abs(rel[1]) < 0.01 and abs(rel[2]) < 0.02
        holding = between and float(np.mean(fingers)) < ws.BLOCK_HALF + 0.002
        if holding:
            return self._carry(grip, goal)
        if np.linalg.norm(rel) < 0.008:
            return _toward(grip, block, _CLOSED)
        if np.linalg.norm(rel[:2]) > 0.008:
            return _toward(grip, block + np.array([0.0, 0.0, 0.05]), _OPEN)
        return _toward(grip, block, _OPEN)


class BinExpert(PickPlaceExpert):
    """As pick_place, but lift over the bin walls, descend inside the bin and let go."""

    carry_z = ws.TABLE_TOP_Z + ws.BIN_WALL_HEIGHT + 2 * ws.BLOCK_HALF + 0.03

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        o = obs["observation"]
        grip, block = o[0:3], o[3:6]
        goal = obs["desired_goal"]
        if np.linalg.norm(block - goal) < 0.5 * ws.BIN_INNER_HALF and block[2] < goal[2] + 0.01:
            return _toward(grip, np.array([grip[0], grip[1], self.carry_z]), _OPEN)
        return super().act(obs)

    def _carry(self, grip: np.ndarray, goal: np.ndarray) -> np.ndarray:
        if np.linalg.norm(grip[:2] - goal[:2]) > 0.006:
            if grip[2] < self.carry_z - 0.01:
                return _toward(grip, np.array([grip[0], grip[1], self.carry_z]), _CLOSED)
            return _toward(grip, np.array([goal[0], goal[1], self.carry_z]), _CLOSED)
        if grip[2] > goal[2] + 0.015:
            return _toward(grip, np.array([goal[0], goal[1], goal[2] + 0.01]), _CLOSED)
        return _toward(grip, grip, _OPEN)


class MazeExpert:
    """Breadth-first search on the observed wall grid, then cell to cell along the path.

    Moves along one axis at a time between cell centres, re-centring on the other axis,
    so the fingers never clip a wall corner.
    """

    def __init__(self, grid_width: int = ws.MAZE_CELLS, grid_height: int = ws.MAZE_CELLS) -> None:
        self.w, self.h = grid_width, grid_height
        self.sx = (ws.MAZE_X_RANGE[1] - ws.MAZE_X_RANGE[0]) / grid_width
        self.sy = (ws.MAZE_Y_RANGE[1] - ws.MAZE_Y_RANGE[0]) / grid_height

    def reset(self) -> None:
        """Stateless: the path is replanned from the observation every tick."""

    def _cell(self, p: np.ndarray) -> tuple[int, int]:
        col = int(np.clip((p[0] - ws.MAZE_X_RANGE[0]) // self.sx, 0, self.w - 1))
        row = int(np.clip((p[1] - ws.MAZE_Y_RANGE[0]) // self.sy, 0, self.h - 1))
        return row, col

    def _center(self, cell: tuple[int, int]) -> np.ndarray:
        return np.array(
            [
                ws.MAZE_X_RANGE[0] + (cell[1] + 0.5) * self.sx,
                ws.MAZE_Y_RANGE[0] + (cell[0] + 0.5) * self.sy,
                ws.WORK_Z,
            ]
        )

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        o = obs["observation"]
        grip = o[0:3]
        grid = o[3 : 3 + self.w * self.h].reshape(self.h, self.w) > 0.5
        goal = obs["desired_goal"]
        here, there = self._cell(grip), self._cell(goal)
        if here == there:
            return _toward(grip, goal, _CLOSED)
        try:
            nxt = grid_path(grid, here, there)[1]
        except ValueError:  # goal walled off (a malformed observation): stay put
            return _toward(grip, grip, _CLOSED)
        centre, target = self._center(here), self._center(nxt)
        if nxt[0] != here[0]:  # moving along y: hold x at the cell centre
            target[0] = centre[0]
        else:
            target[1] = centre[1]
        off_axis = abs(grip[0] - centre[0]) if nxt[0] != here[0] else abs(grip[1] - centre[1])
        if off_axis > 0.006:
            target = np.where(np.arange(3) == (0 if nxt[0] != here[0] else 1), centre, grip)
        return _toward(grip, target, _CLOSED)


def make_expert(env: Any) -> Expert:
    """The scripted expert of a task, from the environment (wrapped or not)."""
    base = getattr(env, "unwrapped", env)
    task = base.task_name
    if task == "maze":  # the easy maze too
        return MazeExpert(base.grid_width, base.grid_height)
    if task in ("pick_place", "reach"):
        return PickPlaceExpert() if task == "pick_place" else ReachExpert()
    if task == "bin":
        return BinExpert()
    if task == "kitchen":
        from lgr2_ros.envs.kitchen import KitchenEnv
        from lgr2_ros.envs.kitchen_expert import KitchenExpert

        # without the env (the ROS controller) it reads the same geometry from the kitchen's MJCF
        return KitchenExpert(base if isinstance(base, KitchenEnv) else None)
    raise ValueError(f"no scripted expert for task {task!r}")


class ReachExpert:
    """Fly the gripper straight to the goal."""

    def reset(self) -> None:
        """Stateless."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return _toward(obs["observation"][0:3], obs["desired_goal"], _OPEN)
