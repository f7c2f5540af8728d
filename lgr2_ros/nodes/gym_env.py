"""A Gymnasium goal environment whose physics is the ROS graph: reset service, state topics in,
command topic out. Training through it uses exactly the interface a deployed policy sees.

Run sim_bridge alone with it (mode ``lockstep`` in sim: each step publishes one command
answering the current tick and waits for the next tick; ``realtime`` on hardware: the next
tick comes from the arm's own clock). The observation is rebuilt from the topics by the
same ObservationBuilder the planner and controller use, so velocities are finite
differences of poses, as on a real arm. Spaces and the sparse reward are the task's own.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

import lgr2_ros.envs as lgr2_envs
from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_publisher
from lgr2_ros.graph.state import ObservationBuilder, Snapshot
from lgr2_ros.graph.supervisor import Graph
from lgr2_ros.nodes._common import Lgr2Node
from lgr2_ros.nodes._sim_client import SimClient
from lgr2_ros.nodes._state_inputs import StateInputs
from lgr2_ros.world.maze_layout import MazeLayout
from lgr2_ros.world.tasks import spec as task_spec


class _AdapterNode(Lgr2Node):
    def __init__(self, task: str, timeout: float) -> None:
        super().__init__("gym_adapter", {})
        self.cond = threading.Condition()
        self.latest: Snapshot | None = None
        self.layout: MazeLayout | None = None
        self.inputs = StateInputs(self, task, "ground_truth", self._on_tick, self._on_layout)
        self.cmd = self.create_publisher(JointState, names.GRIPPER_CMD, for_publisher(names.GRIPPER_CMD))
        self.sim = SimClient(self, timeout=timeout)

    def _on_tick(self, s: Snapshot) -> None:
        with self.cond:
            self.latest = s
            self.cond.notify_all()

    def _on_layout(self, layout: MazeLayout) -> None:
        with self.cond:
            self.layout = layout
            self.cond.notify_all()


class RosGraphEnv(gym.Env):
    """``RosGraphEnv("pick_place")`` against a running sim_bridge (or an arm driver + perception)."""

    metadata = {"render_modes": []}  # noqa: RUF012  (gymnasium's own convention)

    def __init__(self, task: str, timeout: float = 10.0) -> None:
        self.task, self.timeout = task, timeout
        wrapped = lgr2_envs.make(task, width=16, height=16)
        reference = wrapped.unwrapped
        self.spec = wrapped.spec  # the task's registration, so its TimeLimit (horizon) is known
        self.observation_space, self.action_space = reference.observation_space, reference.action_space
        self.distance_threshold = reference.distance_threshold
        self.compute_reward = reference.compute_reward
        for name in ("subgoal_low", "subgoal_high"):  # the hierarchies' subgoal box
            if hasattr(reference, name):
                setattr(self, name, getattr(reference, name))
        wrapped.close()
        self._own_context = not rclpy.ok()
        if self._own_context:
            rclpy.init()
        self.node = _AdapterNode(task, timeout)
        self.node.serve()
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._spin = threading.Thread(target=self.executor.spin, daemon=True)
        self._spin.start()
        self.builder = ObservationBuilder(task)
        self.goal = np.zeros(3)
        self._tick: Snapshot | None = None

    def _wait_tick(self, after: int) -> Snapshot:
        n = self.node
        with n.cond:
            ok = n.cond.wait_for(lambda: n.latest is not None and n.latest.stamp_ns > after, self.timeout)
            if not ok:
                raise TimeoutError(f"no state tick after stamp {after} within {self.timeout:g} s")
            return n.latest

    def _obs(self, s: Snapshot) -> dict[str, np.ndarray]:
        if self.task == "maze":
            with self.node.cond:
                self.node.cond.wait_for(lambda: self.node.layout is not None, self.timeout)
            self.builder.layout = self.node.layout
        return self.builder.build(s, self.goal)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if options:
            raise ValueError("reset options do not travel over the graph; use the bridge's seed")
        super().reset(seed=seed)
        before = self.node.latest.stamp_ns if self.node.latest is not None else -1
        ep = self.node.sim.reset(None if seed is None else int(seed))
        self.goal = np.asarray(ep["goal"], dtype=float)
        self.builder.reset()
        self._tick = self._wait_tick(max(before, int(ep["stamp_ns"]) - 1))
        obs = self._obs(self._tick)
        return obs, {"is_success": self._success(obs), "episode": ep}

    def _success(self, obs: dict[str, np.ndarray]) -> float:
        error = task_spec(self.task).goal_error(obs["achieved_goal"], self.goal)  # per sub-task: kitchen
        return float(error <= self.distance_threshold)

    def step(self, action):
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 4 finite numbers, got {np.asarray(action).tolist()}")
        assert self._tick is not None, "call reset() first"
        self.node.cmd.publish(convert.command_to_msg(data.Command(self._tick.stamp_ns, np.clip(a, -1, 1))))
        self._tick = self._wait_tick(self._tick.stamp_ns)
        obs = self._obs(self._tick)
        info = {"is_success": self._success(obs)}
        reward = float(self.compute_reward(obs["achieved_goal"], self.goal, info))
        return obs, reward, False, False, info

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self._spin.join(timeout=2.0)
        self.node.destroy_node()
        if self._own_context:
            rclpy.try_shutdown()


class _WithBridge(gym.Wrapper):
    """Closing the env also stops the sim_bridge process it started."""

    def __init__(self, env: gym.Env, graph: Any) -> None:
        super().__init__(env)
        self.graph = graph

    def close(self) -> None:
        try:
            super().close()
        finally:
            self.graph.stop()


def graph_env(
    task: str, start_bridge: bool = True, log_dir: str | None = None, timeout: float = 60.0
) -> gym.Env:
    """The task through the graph, with the task's episode length (``lgr2 train --through-ros``).

    ``start_bridge``: run a lockstep sim_bridge for it (closed with the env); without, the
    state topics and the reset service must already be there (an arm driver in realtime).
    """
    graph = None
    if start_bridge:
        graph = Graph(Path(log_dir) if log_dir else None)
        graph.start("sim_bridge", {"task": task, "mode": "lockstep"})
    try:
        env = RosGraphEnv(task, timeout=timeout)
    except BaseException:
        if graph is not None:
            graph.stop()
        raise
    limited = gym.wrappers.TimeLimit(env, max_episode_steps=int(env.spec.max_episode_steps))
    return _WithBridge(limited, graph) if graph is not None else limited
