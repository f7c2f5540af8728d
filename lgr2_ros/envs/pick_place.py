"""pick_place: grasp a block from the table and deliver it to a goal in the air (and reach,
the same scene with the gripper itself as the achieved goal, for fast learning checks).

Observation (20): gripper xyz, block xyz, block - gripper, then the paper's 11-d ``e``:
finger openings (2), block linear velocity (3), block angular velocity (3), gripper
velocity (3). The block is held by finger friction only.
"""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np

from lgr2_ros.envs.fetch_frame import FINGER_OPEN, FetchFrameEnv
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.tasks import TASKS

GRIPPER_START = np.array([1.30, 0.75, 0.52])


class PickPlaceEnv(FetchFrameEnv):
    task_name: ClassVar[str] = "pick_place"
    # named slices of the observation vector, written into exported policies' metadata
    obs_layout: ClassVar[dict[str, list[int]]] = {
        "gripper_pos": [0, 3],
        "block_pos": [3, 6],
        "block_rel_gripper": [6, 9],
        "finger_opening": [9, 11],
        "block_linvel": [11, 14],
        "block_angvel": [14, 17],
        "gripper_vel": [17, 20],
    }
    goal_layout: ClassVar[str] = "block position xyz (m, world)"
    xml_file: ClassVar[str] = "pick_place.xml"
    distance_threshold: ClassVar[float] = TASKS["pick_place"].tolerance

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        obj_range: float = 0.15,
        target_range: float = 0.15,
        goal_z_range: tuple[float, float] = (0.47, 0.62),
    ) -> None:
        self.obj_range = obj_range
        self.target_range = target_range
        self.goal_z_range = goal_z_range
        super().__init__(render_mode, width, height)

    def _bind(self) -> None:
        joint = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "block")
        self._block_qpos = int(self.model.jnt_qposadr[joint])
        self._block_qvel = int(self.model.jnt_dofadr[joint])

    @property
    def block_pos(self) -> np.ndarray:
        return self.data.qpos[self._block_qpos : self._block_qpos + 3].copy()

    def _place_block(self, xy: np.ndarray) -> None:
        q = self._block_qpos
        self.data.qpos[q : q + 3] = (xy[0], xy[1], ws.WORK_Z)
        self.data.qpos[q + 3 : q + 7] = (1.0, 0.0, 0.0, 0.0)

    def _sample_block_xy(self, options: dict[str, Any]) -> np.ndarray:
        if "block" in options:
            xy = np.asarray(options["block"], dtype=float).reshape(-1)[:2]
            if not ws.in_workspace(np.array([xy[0], xy[1], ws.WORK_Z])):
                raise ValueError(f"block position {xy.tolist()} is off the table")
            return xy
        while True:
            xy = ws.TABLE_CENTER + self.np_random.uniform(-self.obj_range, self.obj_range, size=2)
            if np.linalg.norm(xy - GRIPPER_START[:2]) >= 0.1:
                return xy

    def _sample_goal(self) -> np.ndarray:
        xy = ws.TABLE_CENTER + self.np_random.uniform(-self.target_range, self.target_range, size=2)
        return np.array([xy[0], xy[1], self.np_random.uniform(*self.goal_z_range)])

    def _randomise(self, options: dict[str, Any]) -> None:
        self._set_gripper(GRIPPER_START, FINGER_OPEN)
        self._place_block(self._sample_block_xy(options))
        self.goal = self._sample_goal()

    def _state(self) -> np.ndarray:
        d = self.data
        grip = d.qpos[0:3]
        q, v = self._block_qpos, self._block_qvel
        block = d.qpos[q : q + 3]
        return np.concatenate(
            [grip, block, block - grip, d.qpos[3:5], d.qvel[v : v + 3], d.qvel[v + 3 : v + 6], d.qvel[0:3]]
        )

    def _get_obs(self) -> dict[str, np.ndarray]:
        state = self._state()
        return {"observation": state, "achieved_goal": state[3:6].copy(), "desired_goal": self.goal.copy()}


class ReachEnv(PickPlaceEnv):
    """Move the gripper itself to the goal (the block stays where it is)."""

    task_name: ClassVar[str] = "reach"
    goal_layout: ClassVar[str] = "gripper position xyz (m, world)"

    def _sample_goal(self) -> np.ndarray:
        xy = ws.TABLE_CENTER + self.np_random.uniform(-self.target_range, self.target_range, size=2)
        return np.array([xy[0], xy[1], self.np_random.uniform(ws.WORK_Z + 0.03, self.goal_z_range[1])])

    def _get_obs(self) -> dict[str, np.ndarray]:
        state = self._state()
        return {"observation": state, "achieved_goal": state[0:3].copy(), "desired_goal": self.goal.copy()}
