"""bin: pick the block and place it inside an open bin placed at random on the table.

The goal is the bin centre at the height of a block resting on the bin floor; the bin's
walls are collision geometry, so the block must be carried over them and dropped in.
Observation (23): the pick_place observation (20) followed by the bin centre (3).
"""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np

from lgr2_ros.envs.fetch_frame import FINGER_OPEN
from lgr2_ros.envs.pick_place import GRIPPER_START, PickPlaceEnv
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.tasks import TASKS

# Keep the block's footprint clear of the bin walls when both are placed.
_MIN_BLOCK_BIN_GAP = ws.BIN_INNER_HALF + ws.BIN_WALL + 2 * ws.BLOCK_HALF + 0.02


class BinEnv(PickPlaceEnv):
    task_name: ClassVar[str] = "bin"
    obs_layout: ClassVar[dict[str, list[int]]] = {**PickPlaceEnv.obs_layout, "bin_pos": [20, 23]}
    xml_file: ClassVar[str] = "bin.xml"
    distance_threshold: ClassVar[float] = TASKS["bin"].tolerance

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        obj_range: float = 0.15,
        bin_range: float = 0.18,
    ) -> None:
        self.bin_range = bin_range
        super().__init__(render_mode, width, height, obj_range=obj_range)

    def _bind(self) -> None:
        super()._bind()
        self._bin_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "bin")

    @property
    def bin_pos(self) -> np.ndarray:
        return self.model.body_pos[self._bin_body].copy()

    def _sample_bin_xy(self, options: dict[str, Any]) -> np.ndarray:
        if "bin" in options:
            xy = np.asarray(options["bin"], dtype=float).reshape(-1)[:2]
            if not (
                ws.BIN_X_RANGE[0] <= xy[0] <= ws.BIN_X_RANGE[1]
                and ws.BIN_Y_RANGE[0] <= xy[1] <= ws.BIN_Y_RANGE[1]
            ):
                raise ValueError(f"bin centre {xy.tolist()} would put the bin's walls off the table")
            return xy
        low = np.maximum(ws.TABLE_CENTER - self.bin_range, [ws.BIN_X_RANGE[0], ws.BIN_Y_RANGE[0]])
        high = np.minimum(ws.TABLE_CENTER + self.bin_range, [ws.BIN_X_RANGE[1], ws.BIN_Y_RANGE[1]])
        return self.np_random.uniform(low, high)

    def _randomise(self, options: dict[str, Any]) -> None:
        self._set_gripper(GRIPPER_START, FINGER_OPEN)
        bin_xy = self._sample_bin_xy(options)
        self.model.body_pos[self._bin_body] = (bin_xy[0], bin_xy[1], ws.TABLE_TOP_Z)
        while True:
            block_xy = self._sample_block_xy(options)
            if np.max(np.abs(block_xy - bin_xy)) >= _MIN_BLOCK_BIN_GAP:
                break
            if "block" in options:
                raise ValueError(f"block position {block_xy.tolist()} overlaps the bin at {bin_xy.tolist()}")
        self._place_block(block_xy)
        self.goal = np.array([bin_xy[0], bin_xy[1], ws.BIN_GOAL_Z])

    def _validated_goal(self, goal: Any) -> np.ndarray:
        g = super()._validated_goal(goal)
        if np.max(np.abs(g[:2] - self.bin_pos[:2])) > ws.BIN_INNER_HALF - ws.BLOCK_HALF:
            raise ValueError(
                f"goal {g.round(3).tolist()} is not inside the bin at {self.bin_pos[:2].round(3).tolist()}"
            )
        return g

    def _get_obs(self) -> dict[str, np.ndarray]:
        state = np.concatenate([self._state(), self.bin_pos])
        return {"observation": state, "achieved_goal": state[3:6].copy(), "desired_goal": self.goal.copy()}
