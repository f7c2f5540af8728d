"""Goal-conditioned Franka kitchen (the paper's microwave + bottom-burner task).

The simulation is gymnasium-robotics' FrankaKitchen-v1: its MJCF model, its start state,
its control period (40 substeps of 2 ms = 0.08 s) and its observation noise. What we add:

* a flat goal vector ``[microwave, bottom-burner knob, bottom-burner slide]`` (the joints
  behind FrankaKitchen's "microwave" and "bottom burner" tasks) so HER can relabel it;
* a Cartesian 4-d action like the Fetch-frame tasks, ``[dx, dy, dz, gripper]`` in [-1, 1]
  (clipped; NaN/inf raise ``ValueError``). ``a[:3] * action_scale`` (default 0.03 m, i.e.
  0.375 m/s at the 0.08 s period; the scripted expert needs ~165 of the 289 steps) moves a
  persistent end-effector target, like Fetch's mocap target; the target stays within
  ``max_target_lead`` of the hand and inside a box around the microwave and stove, so pushing
  against the door or the panel cannot wind it up.
  Damped-least-squares IK on the 7 arm joints (warm-started, limit-aware, with a null-space
  pull to the start posture) turns the target plus the start orientation (held softly: the
  hand tilts up to ~13 deg at the knob panel) into joint goals for the model's own position
  actuators. Gripper ``+1`` opens, ``-1`` closes. The arm links are gravity compensated
  (``gravcomp``), as the real Franka's controller does, so the servos hold still at rest;
* start-state diversity: the 7 arm joints start at FrankaKitchen's pose plus uniform noise
  of ``init_joint_noise`` rad, so the expert and the learner see different starts per seed;
* a RealSense D435 camera over the robot's shoulder that sees the microwave and the stove.
"""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.utils.ezpickle import EzPickle
from gymnasium_robotics.core import GoalEnv
from gymnasium_robotics.envs.franka_kitchen.franka_env import FrankaRobot
from gymnasium_robotics.envs.franka_kitchen.kitchen_env import OBS_ELEMENT_GOALS

from lgr2_ros.envs.camera import D435_FOVY_DEG, CameraRenderMixin, RealSenseCamera
from lgr2_ros.envs.fetch_frame import SIM_STATE, sim_state
from lgr2_ros.world.kitchen_target import next_target
from lgr2_ros.world.tasks import KITCHEN_ACTION_SCALE, KITCHEN_GOAL_JOINTS, TASKS

KITCHEN_MODEL = "../assets/kitchen_franka/kitchen_assets/kitchen_env_model.xml"
CAMERA_NAME = "d435"
# Over the robot's right shoulder, looking at the microwave handle / bottom-left knob area.
CAMERA_POS = np.array([-0.2, -0.5, 2.9])
CAMERA_TARGET = np.array([-0.55, 0.55, 1.95])

# FrankaKitchen-v1's start state (gymnasium_robotics KitchenEnv.__init__ sets this qpos).
# fmt: off
FRANKA_KITCHEN_INIT_QPOS = np.array([
    1.48388023e-01, -1.76848573e00, 1.84390296e00, -2.47685760e00, 2.60252026e-01, 7.12533105e-01,
    1.59515394e00, 4.79267505e-02, 3.71350919e-02, -2.66279850e-04, -5.18043486e-05, 3.12877220e-05,
    -4.51199853e-05, -3.90842156e-06, -4.22629655e-05, 6.28065475e-05, 4.04984708e-05, 4.62730939e-04,
    -2.26906415e-04, -4.65501369e-04, -6.44129196e-03, -1.77048263e-03, 1.08009684e-03, -2.69397440e-01,
    3.50383255e-01, 1.61944683e00, 1.00618764e00, 4.06395120e-03, -6.62095997e-03, -2.68278933e-04,
])
# fmt: on

GOAL_JOINTS = KITCHEN_GOAL_JOINTS
DEFAULT_GOAL = np.concatenate([OBS_ELEMENT_GOALS["microwave"], OBS_ELEMENT_GOALS["bottom burner"]])
ARM_DOF = 7
N_ROBOT = 9
ARM_BODIES = (*(f"panda0_link{i}" for i in range(1, 8)), "panda0_leftfinger", "panda0_rightfinger")
EE_SITE = "end_effector"
DEFAULT_ACTION_SCALE = KITCHEN_ACTION_SCALE
IK_ITERATIONS = 3
IK_DAMPING = 0.03
IK_MAX_STEP = 0.1
NULL_GAIN = 0.1
# Orientation rows weigh less than position rows: where the start orientation cannot be held
# (near the knob panel) the hand tilts a little instead of missing its position.
ROT_WEIGHT = 0.3


def _look_at_quat(pos: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Quaternion of a MuJoCo camera at ``pos`` whose -z looks at ``target`` with world z up."""
    fwd = (target - pos) / np.linalg.norm(target - pos)
    x = np.cross(fwd, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, fwd)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, y, -fwd]).ravel())
    return quat


def rotation_error(rot: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Half the sum of the column cross products ``rot[:, i] x goal[:, i]``: the small-angle
    rotation from ``rot`` to ``goal``. Written as the vee of ``goal rot^T - rot goal^T`` (equal
    to 1e-15), since ``np.cross`` costs a third of the IK's time in its axis handling."""
    m = goal @ rot.T - rot @ goal.T
    return 0.5 * np.array([m[2, 1], m[0, 2], m[1, 0]])


class _KitchenRobot(FrankaRobot):
    """FrankaKitchen-v1's robot simulation on the kitchen model plus our camera and gravcomp.

    The model cannot gain a camera once compiled, so the kitchen MJCF is edited as an MjSpec
    before compiling; everything else (assets, joints, actuators, config) is theirs.
    """

    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        spec = mujoco.MjSpec.from_file(self.fullpath)
        spec.worldbody.add_camera(
            name=CAMERA_NAME,
            pos=CAMERA_POS,
            quat=_look_at_quat(CAMERA_POS, CAMERA_TARGET),
            fovy=D435_FOVY_DEG,
        )
        for name in ARM_BODIES:
            spec.body(name).gravcomp = 1.0
        model = spec.compile()
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, mujoco.MjData(model)


class KitchenEnv(CameraRenderMixin, GoalEnv, EzPickle):
    """Open the microwave and turn the bottom-burner knob, with a Cartesian 4-d action.

    Observation (65,): end-effector xyz (3), end-effector target xyz (3), robot qpos (9) and
    qvel (9) with FrankaKitchen's observation noise, kitchen object qpos (21) and qvel (20),
    with FrankaKitchen's object noise. The goals are noise-free joint values
    ``[microwave, knob, burner slide]``; success when the microwave is within
    ``distance_threshold`` of its goal and the (knob, slide) pair is within it too.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 12}
    task_name = "kitchen"
    # reset(options={"state": ...}) restores a state from ``sim_state()`` (demonstration starts)
    accepts_start_state: ClassVar[bool] = True
    goal_layout: ClassVar[str] = "joint values [microwave hinge, bottom knob, bottom burner slide]"

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        action_scale: float = DEFAULT_ACTION_SCALE,
        init_joint_noise: float = 0.05,
        robot_noise_ratio: float = 0.01,
        object_noise_ratio: float = 0.0005,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        EzPickle.__init__(
            self,
            render_mode,
            width,
            height,
            action_scale,
            init_joint_noise,
            robot_noise_ratio,
            object_noise_ratio,
        )
        self.robot_env = _KitchenRobot(
            model_path=KITCHEN_MODEL, robot_noise_ratio=robot_noise_ratio, width=width, height=height
        )
        self.robot_env.init_qpos = FRANKA_KITCHEN_INIT_QPOS.copy()
        self.robot_env.init_qvel = np.zeros(self.robot_env.model.nv)
        self.model = self.robot_env.model
        self.data = self.robot_env.data
        self.render_mode = render_mode
        self.action_scale = float(action_scale)
        self.max_target_lead = 2.0 * self.action_scale
        self.init_joint_noise = float(init_joint_noise)
        self.object_noise_ratio = float(object_noise_ratio)
        # FrankaKitchen-v1's observation noise amplitudes (its table, with its index offsets).
        robot = self.robot_env
        self._robot_q_noise = robot.robot_noise_ratio * robot.robot_pos_noise_amp[:N_ROBOT]
        self._robot_v_noise = robot.robot_noise_ratio * robot.robot_vel_noise_amp[:N_ROBOT]
        self._object_noise = self.object_noise_ratio * np.concatenate(
            [robot.robot_pos_noise_amp[N_ROBOT - 1 :], robot.robot_vel_noise_amp[N_ROBOT:]]
        )
        self.distance_threshold = TASKS["kitchen"].tolerance
        self.dt = self.robot_env.dt
        self.frame_skip = self.robot_env.frame_skip

        m = self.model
        self._ee_site = m.site(EE_SITE).id
        self._goal_qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in GOAL_JOINTS])
        self.subgoal_low = np.array([m.jnt_range[m.joint(j).id][0] for j in GOAL_JOINTS])
        self.subgoal_high = np.array([m.jnt_range[m.joint(j).id][1] for j in GOAL_JOINTS])
        self._q_low = m.jnt_range[:ARM_DOF, 0].copy()
        self._q_high = m.jnt_range[:ARM_DOF, 1].copy()
        self._finger_open = m.actuator_ctrlrange[ARM_DOF:N_ROBOT, 1].copy()
        self._ik_data = mujoco.MjData(m)
        self._damping = IK_DAMPING**2 * np.eye(6)
        self._q_goal = FRANKA_KITCHEN_INIT_QPOS[:ARM_DOF].copy()
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        self._q_home = FRANKA_KITCHEN_INIT_QPOS[:ARM_DOF].copy()
        mujoco.mj_resetData(m, self.data)
        self.data.qpos[:] = FRANKA_KITCHEN_INIT_QPOS
        mujoco.mj_forward(m, self.data)
        self._ee_rot0 = self.data.site_xmat[self._ee_site].reshape(3, 3).copy()
        self.goal = DEFAULT_GOAL.copy()
        self.camera = RealSenseCamera(m, CAMERA_NAME, width, height)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float64)
        n_obs = 6 + 2 * N_ROBOT + (m.nq - N_ROBOT) + (m.nv - N_ROBOT)
        sizes = {"ee_pos": 3, "ee_target": 3, "robot_qpos": N_ROBOT, "robot_qvel": N_ROBOT}
        sizes |= {"object_qpos": m.nq - N_ROBOT, "object_qvel": m.nv - N_ROBOT}
        ends = np.cumsum(list(sizes.values()))
        self.obs_layout = {k: [int(e - n), int(e)] for (k, n), e in zip(sizes.items(), ends, strict=True)}
        goal_box = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float64)
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float64),
                "achieved_goal": goal_box,
                "desired_goal": goal_box,
            }
        )

    @property
    def ee_position(self) -> np.ndarray:
        """World xyz of the end-effector site (between the fingers)."""
        return self.data.site_xpos[self._ee_site].copy()

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        """0 where both the microwave and the burner are within the threshold, else -1 (batched)."""
        return self._success(achieved_goal, desired_goal).astype(np.float64) - 1.0

    def compute_terminated(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> bool:
        """Never terminates on success: the goal-reaching episodes run to the time limit, as in Fetch."""
        return False

    def compute_truncated(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> bool:
        """Time limits come from the TimeLimit wrapper (289 = 17 x 17 steps at registration)."""
        return False

    def _success(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        diff = np.asarray(achieved_goal, dtype=float) - np.asarray(desired_goal, dtype=float)
        micro_ok = np.abs(diff[..., 0]) <= self.distance_threshold
        burner_ok = np.linalg.norm(diff[..., 1:3], axis=-1) <= self.distance_threshold
        return micro_ok & burner_ok

    def _get_obs(self) -> dict[str, np.ndarray]:
        d, rng = self.data, self.robot_env.np_random
        robot_q = d.qpos[:N_ROBOT] + self._robot_q_noise * rng.uniform(-1.0, 1.0, N_ROBOT)
        robot_v = d.qvel[:N_ROBOT] + self._robot_v_noise * rng.uniform(-1.0, 1.0, N_ROBOT)
        obj = np.concatenate([d.qpos[N_ROBOT:], d.qvel[N_ROBOT:]])
        obj += self._object_noise * rng.uniform(-1.0, 1.0, obj.shape)
        return {
            "observation": np.concatenate(
                [d.site_xpos[self._ee_site], self._ee_target, robot_q, robot_v, obj]
            ),
            "achieved_goal": d.qpos[self._goal_qadr].copy(),
            "desired_goal": self.goal.copy(),
        }

    def _info(self, obs: dict[str, np.ndarray]) -> dict[str, Any]:
        return {"is_success": float(self._success(obs["achieved_goal"], obs["desired_goal"]))}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self.robot_env.reset(seed=seed)
        rng = self.robot_env.np_random
        goal = (options or {}).get("goal")
        self.goal = DEFAULT_GOAL.copy() if goal is None else np.asarray(goal, dtype=np.float64)
        if self.goal.shape != (3,) or not np.all(np.isfinite(self.goal)):
            raise ValueError(
                f"KitchenEnv goal must be 3 finite numbers [microwave, knob, slide], got {goal!r}"
            )
        qpos = FRANKA_KITCHEN_INIT_QPOS.copy()
        qpos[:ARM_DOF] = np.clip(
            qpos[:ARM_DOF] + rng.uniform(-self.init_joint_noise, self.init_joint_noise, ARM_DOF),
            self._q_low,
            self._q_high,
        )
        self.robot_env.set_state(qpos, np.zeros(self.model.nv))
        self.data.ctrl[:N_ROBOT] = qpos[:N_ROBOT]
        self._ee_target = self.data.site_xpos[self._ee_site].copy()
        self._q_goal = qpos[:ARM_DOF].copy()
        if (options or {}).get("state") is not None:
            self._restore(options["state"])
        obs = self._get_obs()
        return obs, self._info(obs)

    def sim_state(self) -> np.ndarray:
        """MuJoCo's integration state, then the end-effector target (3) and the IK's joint goal (7).

        The last two are the Cartesian controller's memory: without them a restored episode's
        first action would move from the wrong target and warm-start the IK on another branch.
        """
        return np.concatenate([sim_state(self.model, self.data), self._ee_target, self._q_goal])

    def _restore(self, state: Any) -> None:
        s = np.asarray(state, dtype=np.float64).reshape(-1)
        size = mujoco.mj_stateSize(self.model, SIM_STATE)
        if s.shape != (size + 3 + ARM_DOF,) or not np.all(np.isfinite(s)):
            raise ValueError(
                f"state must be {size + 3 + ARM_DOF} finite numbers from kitchen's sim_state(), "
                f"got shape {np.shape(state)}"
            )
        mujoco.mj_setState(self.model, self.data, s[:size], SIM_STATE)
        mujoco.mj_forward(self.model, self.data)
        self._ee_target = s[size : size + 3].copy()
        self._q_goal = s[size + 3 :].copy()

    def _solve_ik(self, target: np.ndarray) -> np.ndarray:
        """Joint goal that puts the end-effector at ``target`` with its start orientation.

        A few damped-least-squares iterations on a scratch copy of the kinematics, warm-started
        from the previous goal: the goal then moves smoothly along one IK branch and does not
        inherit the servos' tracking lag, as a one-shot step from the measured joints would.
        """
        m, k = self.model, self._ik_data
        q = self._q_goal.copy()
        for _ in range(IK_ITERATIONS):
            k.qpos[:ARM_DOF] = q
            mujoco.mj_kinematics(m, k)
            mujoco.mj_comPos(m, k)
            mujoco.mj_jacSite(m, k, self._jacp, self._jacr, self._ee_site)
            jac = np.vstack([self._jacp[:, :ARM_DOF], ROT_WEIGHT * self._jacr[:, :ARM_DOF]])
            rot = k.site_xmat[self._ee_site].reshape(3, 3)
            rot_err = rotation_error(rot, self._ee_rot0)
            err = np.concatenate([target - k.site_xpos[self._ee_site], ROT_WEIGHT * rot_err])
            dq = self._dls(jac, err, q)
            # A joint pinned at its limit cannot help: drop it from the Jacobian and solve again,
            # so the other joints take over instead of the step being lost to the clip.
            pinned = ((q + dq <= self._q_low) & (dq < 0)) | ((q + dq >= self._q_high) & (dq > 0))
            if pinned.any():
                jac[:, pinned] = 0.0
                dq = self._dls(jac, err, q)
                dq[pinned] = 0.0
            q = np.clip(q + np.clip(dq, -IK_MAX_STEP, IK_MAX_STEP), self._q_low, self._q_high)
        self._q_goal = q
        return q

    def _dls(self, jac: np.ndarray, err: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Damped least squares step plus a null-space pull towards the start posture.

        ``z + J+ (err - J z)`` equals ``J+ err + (I - J+ J) z`` with one 6x6 solve.
        """
        z = NULL_GAIN * (self._q_home - q)
        return z + jac.T @ np.linalg.solve(jac @ jac.T + self._damping, err - jac @ z)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise ValueError(
                f"KitchenEnv action must be 4 finite numbers [dx, dy, dz, gripper], got {action!r}"
            )
        a = np.clip(a, -1.0, 1.0)
        ee = self.data.site_xpos[self._ee_site]
        self._ee_target = next_target(self._ee_target, ee, self.action_scale * a[:3], self.max_target_lead)
        ctrl = np.empty(N_ROBOT)
        ctrl[:ARM_DOF] = self._solve_ik(self._ee_target)
        ctrl[ARM_DOF:] = 0.5 * (a[3] + 1.0) * self._finger_open
        self.robot_env.do_simulation(ctrl, self.frame_skip)
        obs = self._get_obs()
        info = self._info(obs)
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        return obs, reward, False, False, info

    def close(self) -> None:
        self.camera.close()
        self.robot_env.close()
