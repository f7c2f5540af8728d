"""The sim bridge's core: a task stepped by commands, on a simulated clock.

Sim time advances by one control period (the task's: 0.04 s, the kitchen's 0.08 s) per step
and by one period at a reset, so every tick (state publication) has a new, unique stamp; the
lockstep gate accepts exactly one command per tick: the one stamped with that tick.

The kitchen's snapshot is the environment's own observation of the tick, cut into the topics'
parts: the arm's and the devices' readings carry FrankaKitchen's sensor noise, as a real arm's
encoders would, so a graph rebuilds exactly the observation the policy was trained on.
"""

from __future__ import annotations

import json
from collections import deque
from typing import Any

import numpy as np

import lgr2_ros.envs as lgr2_envs
from lgr2_ros.graph.state import Snapshot, check_task
from lgr2_ros.world.tasks import spec


def _rot_to_quat(r: np.ndarray) -> np.ndarray:
    """xyzw quaternion of a rotation matrix."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=float).reshape(-1))
    return np.array([q[1], q[2], q[3], q[0]])


class SimBridgeCore:
    def __init__(self, task: str, seed: int = 0, width: int = 640, height: int = 480) -> None:
        check_task(task)
        self.task = task
        self.env = lgr2_envs.make(task, width=width, height=height).unwrapped
        self.dt = spec(task).control_dt
        self.dt_ns = round(self.dt * 1e9)
        self.seed = seed
        self.time_ns = 0
        self.episode: dict[str, Any] = {}
        self.steps = 0
        self.obs: dict[str, np.ndarray] = {}  # the environment's last observation

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> dict[str, Any]:
        """A new episode; returns its description (what the reset service answers)."""
        seed = self.seed if seed is None else int(seed)
        self.obs, _ = self.env.reset(seed=seed, options=options or {})
        self.time_ns += self.dt_ns
        self.steps = 0
        e = self.env
        ep: dict[str, Any] = {
            "task": self.task,
            "seed": seed,
            "goal": e.goal.tolist(),
            "stamp_ns": self.time_ns,
        }
        if hasattr(e, "block_pos"):
            ep["block"] = e.block_pos.tolist()
        if hasattr(e, "bin_pos"):
            ep["bin"] = e.bin_pos.tolist()
        if getattr(e, "layout", None) is not None:
            ep["layout"] = e.layout.to_dict()
        self.episode = ep
        return ep

    def step(self, action: np.ndarray) -> None:
        self.obs = self.env.step(np.asarray(action, dtype=float))[0]
        self.time_ns += self.dt_ns
        self.steps += 1

    def snapshot(self) -> Snapshot:
        e = self.env
        if self.task == "kitchen":
            o = self.obs["observation"]
            part = {k: o[a:b].copy() for k, (a, b) in e.obs_layout.items()}
            return Snapshot(
                self.time_ns,
                part["ee_pos"],
                robot_q=part["robot_qpos"],
                robot_v=part["robot_qvel"],
                ee_target=part["ee_target"],
                object_q=part["object_qpos"],
                object_v=part["object_qvel"],
            )
        obj_pos = obj_quat = bin_pos = fingers = None
        if self.task != "maze":
            fingers = e.finger_opening
            q = e._block_qpos
            obj_pos = e.data.qpos[q : q + 3].copy()
            w, x, y, z = e.data.qpos[q + 3 : q + 7]
            obj_quat = np.array([x, y, z, w])
        if self.task == "bin":
            bin_pos = e.bin_pos
        return Snapshot(self.time_ns, e.grip_pos, fingers, obj_pos, obj_quat, bin_pos)

    def render(self) -> tuple[np.ndarray, np.ndarray, Any]:
        """rgb8 (H, W, 3), depth (H, W) uint16 millimetres (0 = no return), camera info."""
        rgb, depth = self.env.render_rgbd()
        mm = np.where(np.isfinite(depth) & (depth > 0), np.round(depth * 1000.0), 0).clip(0, 65535)
        return rgb, mm.astype(np.uint16), self.env.camera_info()

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        info = self.env.camera_info()
        return info.position.copy(), _rot_to_quat(info.rotation)

    def episode_json(self) -> str:
        return json.dumps(self.episode, sort_keys=True)

    def close(self) -> None:
        self.env.close()


class LockstepGate:
    """Which tick waits for its command; a command for any other stamp is ignored."""

    def __init__(self) -> None:
        self.pending: int | None = None

    def publish(self, stamp_ns: int) -> None:
        self.pending = stamp_ns

    def accept(self, stamp_ns: int) -> bool:
        if self.pending is not None and stamp_ns == self.pending:
            self.pending = None
            return True
        return False


class LatencyMeter:
    """Wall time from a tick's state publication to the first command answering it."""

    def __init__(self, keep: int = 4096) -> None:
        self._sent: dict[int, float] = {}
        self._order: deque[int] = deque()
        self.samples: deque[float] = deque(maxlen=keep)
        self.keep = keep
        self._window: list[float] = []

    def sent(self, stamp_ns: int, wall: float) -> None:
        self._sent[stamp_ns] = wall
        self._order.append(stamp_ns)
        while len(self._order) > 64:
            self._sent.pop(self._order.popleft(), None)

    def received(self, stamp_ns: int, wall: float) -> float | None:
        t0 = self._sent.pop(stamp_ns, None)
        if t0 is None:
            return None
        self.samples.append(wall - t0)
        self._window.append(wall - t0)
        return wall - t0

    def window_ms(self) -> list[float]:
        """The samples since the last call (a reader can then drop a warm-up and pool the rest)."""
        out, self._window = [x * 1e3 for x in self._window], []
        return out

    def percentiles_ms(self) -> dict[str, float]:
        if not self.samples:
            return {}
        a = np.asarray(self.samples) * 1e3
        return {
            "latency_ms_p50": float(np.percentile(a, 50)),
            "latency_ms_p99": float(np.percentile(a, 99)),
            "latency_samples": len(a),
        }
