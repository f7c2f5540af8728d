"""Base of the Fetch-frame tasks (maze, pick_place, bin): the gripper, the 4-d action,
goal bookkeeping, the vectorised sparse reward and the RealSense renders.

Subclasses say which MJCF to load, how to randomise a reset, what the observation and
the achieved goal are. Everything on the step path indexes preallocated MuJoCo arrays
and calls ``mj_step`` once with ``nstep`` substeps, so Python overhead stays small.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from lgr2_ros.envs.camera import CameraRenderMixin, RealSenseCamera
from lgr2_ros.world import workspace as ws

ASSETS = Path(__file__).resolve().parent / "assets"
FINGER_OPEN = 0.045
# what a recorded start state holds: positions, velocities, actuator targets, time
SIM_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def sim_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """A copy of the simulator's state (``SIM_STATE``), as ``mj_setState`` restores it."""
    state = np.empty(mujoco.mj_stateSize(model, SIM_STATE))
    mujoco.mj_getState(model, data, state, SIM_STATE)
    return state


def goal_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)


def sparse_reward(achieved: np.ndarray, desired: np.ndarray, eps: float) -> np.ndarray:
    """-1 where the achieved goal is farther than eps from the desired goal, else 0 (batched)."""
    return -(goal_distance(achieved, desired) > eps).astype(np.float64)


class FetchFrameEnv(CameraRenderMixin, gym.Env):
    """A goal-conditioned task in the Fetch world frame with the paper's 4-d action.

    The interface is gymnasium-robotics' GoalEnv (dict observation, ``compute_reward``,
    ``compute_terminated``, ``compute_truncated``) without importing that package, whose
    import registers and prints about dozens of unrelated environments.

    Action: ``[dx, dy, dz, grip]`` in [-1, 1]; the xyz part times ``action_scale`` (0.05 m)
    offsets the gripper's position target from where the gripper is now, clipped to the
    task's reachable box; ``grip`` maps linearly from closed (-1) to open (+1). Values
    outside [-1, 1] are clipped; NaN or inf raise ``ValueError`` (a guard for policies).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "depth_array"], "render_fps": 25}
    task_name: ClassVar[str]
    xml_file: ClassVar[str]
    distance_threshold: ClassVar[float]
    action_scale: ClassVar[float] = ws.ACTION_SCALE
    n_substeps: ClassVar[int] = ws.N_SUBSTEPS
    # reset(options={"state": ...}) restores a recorded simulator state (demonstration starts);
    # false where the state alone does not describe the scene (the maze's walls live in the model)
    accepts_start_state: ClassVar[bool] = True

    def __init__(self, render_mode: str | None = None, width: int = 640, height: int = 480) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.model = self._build_model()
        self.data = mujoco.MjData(self.model)
        self.camera = RealSenseCamera(self.model, "realsense", width, height)
        self._goal_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "goal")
        self.goal = np.zeros(3)
        self.target_low = ws.WORKSPACE_LOW.copy()
        self.target_high = ws.WORKSPACE_HIGH.copy()
        self.subgoal_low = ws.SUBGOAL_OFFSET - ws.SUBGOAL_SCALE
        self.subgoal_high = ws.SUBGOAL_OFFSET + ws.SUBGOAL_SCALE
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self._bind()
        obs = self._reset_sim({})
        self.observation_space = spaces.Dict(
            {k: spaces.Box(-np.inf, np.inf, shape=v.shape, dtype=np.float64) for k, v in obs.items()}
        )

    # -- subclass hooks -------------------------------------------------------------------
    def _build_model(self) -> mujoco.MjModel:
        return mujoco.MjModel.from_xml_path(str(ASSETS / self.xml_file))

    def _bind(self) -> None:
        """Look up model indices once (joint addresses, geom ids) for the hot path."""

    def _randomise(self, options: dict[str, Any]) -> None:
        """Place objects and choose ``self.goal`` for a new episode (qpos already reset)."""
        raise NotImplementedError

    def _get_obs(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    # -- state accessors ------------------------------------------------------------------
    @property
    def grip_pos(self) -> np.ndarray:
        return self.data.qpos[0:3].copy()

    @property
    def finger_opening(self) -> np.ndarray:
        return self.data.qpos[3:5].copy()

    def _set_gripper(self, pos: np.ndarray, opening: float) -> None:
        self.data.qpos[0:3] = pos
        self.data.qpos[3:5] = opening
        self.data.ctrl[0:3] = pos
        self.data.ctrl[3] = opening

    # -- gymnasium API --------------------------------------------------------------------
    def _reset_sim(self, options: dict[str, Any]) -> dict[str, np.ndarray]:
        mujoco.mj_resetData(self.model, self.data)
        self._randomise(options)
        if "state" in options:
            mujoco.mj_setState(self.model, self.data, self._validated_state(options["state"]), SIM_STATE)
        if "goal" in options:
            self.goal = self._validated_goal(options["goal"])
        self.model.site_pos[self._goal_site] = self.goal
        mujoco.mj_forward(self.model, self.data)
        return self._get_obs()

    def sim_state(self) -> np.ndarray:
        """The simulator's state now, as ``reset(options={"state": ...})`` takes it."""
        return sim_state(self.model, self.data)

    def _validated_state(self, state: Any) -> np.ndarray:
        if not self.accepts_start_state:
            raise ValueError(f"{self.task_name} cannot start from a recorded simulator state")
        s = np.asarray(state, dtype=np.float64).reshape(-1)
        size = mujoco.mj_stateSize(self.model, SIM_STATE)
        if s.shape != (size,) or not np.all(np.isfinite(s)):
            raise ValueError(
                f"state must be {size} finite numbers from {self.task_name}'s sim_state(), "
                f"got shape {np.shape(state)}"
            )
        return s

    def _validated_goal(self, goal: Any) -> np.ndarray:
        g = np.asarray(goal, dtype=np.float64).reshape(-1)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"goal must be 3 finite numbers (x, y, z in metres), got {goal!r}")
        if not ws.in_workspace(g, tol=0.03):
            raise ValueError(
                f"goal {g.round(3).tolist()} is outside the workspace "
                f"{ws.WORKSPACE_LOW.tolist()}..{ws.WORKSPACE_HIGH.tolist()}"
            )
        return g

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        obs = self._reset_sim(dict(options or {}))
        return obs, {"is_success": self._is_success(obs["achieved_goal"], self.goal)}

    def _check_action(self, action: Any) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (4,):
            raise ValueError(f"action must have 4 values [dx, dy, dz, grip], got shape {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf: {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    def _apply_action(self, a: np.ndarray) -> None:
        target = self.data.qpos[0:3] + self.action_scale * a[:3]
        self.data.ctrl[0:3] = np.clip(target, self.target_low, self.target_high)
        self.data.ctrl[3] = 0.5 * (a[3] + 1.0) * FINGER_OPEN

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        a = self._check_action(action)
        self._apply_action(a)
        mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)
        obs = self._get_obs()
        info = {"is_success": self._is_success(obs["achieved_goal"], self.goal)}
        reward = float(self.compute_reward(obs["achieved_goal"], self.goal, info))
        return obs, reward, False, False, info

    def _is_success(self, achieved: np.ndarray, desired: np.ndarray) -> float:
        return float(goal_distance(achieved, desired) <= self.distance_threshold)

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        """Sparse -1/0 reward, vectorised over any leading batch shape (HER relabels with it)."""
        return sparse_reward(achieved_goal, desired_goal, self.distance_threshold)

    def compute_terminated(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> bool:
        return False

    def compute_truncated(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> bool:
        return False

    def close(self) -> None:
        self.camera.close()
