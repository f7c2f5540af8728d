"""Subscriptions that feed a TickAssembler with the arm's state topics (planner, controller, evaluate)."""

from __future__ import annotations

import json
from collections.abc import Callable

from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_tf_listener, for_topic
from lgr2_ros.graph.state import (
    PERCEPTION_SYNCS,
    CameraSchedule,
    Snapshot,
    TickAssembler,
    camera_period_ticks,
    required_inputs,
)
from lgr2_ros.graph.tf_tree import FramePoses, Transform
from lgr2_ros.nodes._common import Lgr2Node
from lgr2_ros.world.maze_layout import MazeLayout
from lgr2_ros.world.tasks import spec as task_spec


def fixed_velocity(node: Lgr2Node) -> float | None:
    """The velocity every observation entry gets (``use_fixed_velocity``, the paper's hardware
    trick), or None: planner and controller build the same observation."""
    return float(node.param("fixed_velocity")) if node.param("use_fixed_velocity") else None


class StateInputs:
    """Per-tick snapshots of the task's state topics; ``poses`` picks ground truth or perception.

    ``pose_source`` picks the gripper's pose: ``topic`` (/lgr2/ee_pose) or ``tf`` (world ->
    ``tool_frame`` composed from /tf_static and /tf, at the stamp of each tool transform).
    With perceived poses the node's ``perception_sync`` parameter (when it declares one) picks how
    they join a tick: ``latest`` (the newest) or ``stamp`` (a tick with a camera frame, by the
    node's ``camera_rate_hz`` and /lgr2/episode, waits for the pose of its own stamp).
    A maze consumer (``on_layout`` given) holds its newest tick until the first layout has come:
    the layout is latched, but under load DDS can match the tick topics first, and the maze's
    observation cannot be built without it (lockstep re-sends the tick anyway).
    """

    def __init__(
        self,
        node: Lgr2Node,
        task: str,
        poses: str,
        on_tick: Callable[[Snapshot], None],
        on_layout: Callable[[MazeLayout], None] | None = None,
        pose_source: str = "topic",
        tool_frame: str = names.TOOL_FRAME,
    ) -> None:
        if poses not in ("ground_truth", "perceived"):
            raise ValueError(f"poses must be ground_truth or perceived, got {poses!r}")
        if pose_source not in ("topic", "tf"):
            raise ValueError(f"pose_source must be topic or tf, got {pose_source!r}")
        need = required_inputs(task)
        perceived = tuple(n for n in ("object", "bin") if n in need) if poses == "perceived" else ()
        synced = tuple(n for n in need if n not in perceived)
        self.assembler = self._assembler(node, task, synced, perceived)
        self.node, self.on_tick, self.on_layout = node, on_tick, on_layout
        self._layout_known = on_layout is None or task != "maze"
        self._held: Snapshot | None = None  # the newest tick that came before the layout
        obj_topic = names.PERCEIVED_OBJECT_POSE if poses == "perceived" else names.OBJECT_POSE
        bin_topic = names.PERCEIVED_BIN_POSE if poses == "perceived" else names.BIN_POSE
        sub = node.create_subscription
        if pose_source == "tf":
            self.tool = FramePoses(names.WORLD_FRAME, tool_frame)
            for topic in (names.TF_STATIC, names.TF):
                sub(TFMessage, topic, self._tf, for_tf_listener(topic))
        else:
            sub(PoseStamped, names.EE_POSE, lambda m: self._pose("ee", m), for_topic(names.EE_POSE))
        if "fingers" in need:
            sub(JointState, names.GRIPPER_STATE, self._fingers, for_topic(names.GRIPPER_STATE))
        if "object" in need:
            sub(PoseStamped, obj_topic, lambda m: self._pose("object", m), for_topic(names.OBJECT_POSE))
        if "bin" in need:
            sub(PoseStamped, bin_topic, lambda m: self._pose("bin", m), for_topic(names.BIN_POSE))
        if task == "maze":
            sub(String, names.MAZE_LAYOUT, self._layout, for_topic(names.MAZE_LAYOUT))
        if "joints" in need:  # the kitchen: joint space
            self._kitchen_inputs()
        if self.assembler.framed:
            sub(String, names.EPISODE, self._episode, for_topic(names.EPISODE))
        self.bad_inputs = 0
        node.start_ticking()  # a node with state inputs has a loop: its ``loop`` part shows from the start

    @staticmethod
    def _assembler(
        node: Lgr2Node, task: str, synced: tuple[str, ...], perceived: tuple[str, ...]
    ) -> TickAssembler:
        sync = str(node.param("perception_sync")) if node.has_parameter("perception_sync") else "latest"
        if sync not in PERCEPTION_SYNCS:
            raise ValueError(f"perception_sync must be one of {', '.join(PERCEPTION_SYNCS)}, got {sync!r}")
        if sync == "latest" or not perceived:
            return TickAssembler(synced, perceived)
        tick_s = task_spec(task).control_dt
        period = camera_period_ticks(tick_s, float(node.param("camera_rate_hz")))
        if period < 1:
            raise ValueError(
                "perception_sync stamp needs the bridge's camera_rate_hz (> 0): which ticks have a frame"
            )
        return TickAssembler(synced, framed=perceived, schedule=CameraSchedule(period, round(tick_s * 1e9)))

    def _episode(self, msg: String) -> None:
        try:
            stamp = int(data.load_json("episode", msg.data)["stamp_ns"])
        except (ValueError, KeyError, TypeError) as e:
            self.node.status("bad_input", f"episode: {e}", level=1)
            return
        self._deliver(self.assembler.start_episode(stamp))

    def _emit(self, name: str, stamp_ns: int, value: object) -> None:
        self._deliver(self.assembler.add(name, stamp_ns, value))

    def _deliver(self, snap: Snapshot | None) -> None:
        if snap is None:
            return
        if not self._layout_known:
            if self._held is None:
                self.node.status(
                    "waiting", f"a tick before the maze layout ({names.MAZE_LAYOUT}): held", level=1
                )
            self._held = snap
            return
        self.node.tick()
        self.on_tick(snap)

    def _pose(self, name: str, msg: PoseStamped) -> None:
        p = convert.pose_from_msg(msg, check=False)  # NaN is passed on: the core's guard reacts
        value = (p.position, p.orientation) if name == "object" else p.position
        self._emit(name, p.stamp_ns, value)

    def _tf(self, msg: TFMessage) -> None:
        try:
            joined = self.tool.add([Transform(**f) for f in convert.tf_from_msg(msg)])
        except ValueError as e:
            self.bad_inputs += 1
            self.node.status("bad_input", f"TF: {e}", level=1)
            return
        for pose in joined:
            self._emit("ee", pose.stamp_ns, pose.translation)

    def _fingers(self, msg: JointState) -> None:
        try:
            g = convert.gripper_state_from_msg(msg)
        except ValueError as e:
            self.bad_inputs += 1
            self.node.status("bad_input", str(e), level=1)
            return
        self._emit("fingers", g.stamp_ns, g.fingers)

    def _kitchen_inputs(self) -> None:
        sub = self.node.create_subscription
        for name, topic, labels in (
            ("joints", names.JOINT_STATES, names.KITCHEN_ARM_JOINTS),
            ("devices", names.KITCHEN_DEVICES, names.KITCHEN_DEVICE_JOINTS),
        ):
            sub(JointState, topic, lambda m, n=name, j=labels: self._joints(n, j, m), for_topic(topic))
        sub(PointStamped, names.EE_TARGET, self._ee_target, for_topic(names.EE_TARGET))
        sub(Odometry, names.KITCHEN_KETTLE, self._kettle, for_topic(names.KITCHEN_KETTLE))

    def _joints(self, name: str, labels: tuple[str, ...], msg: JointState) -> None:
        try:
            j = convert.joints_from_msg(msg, labels, check=False)  # NaN: the core's guard reacts
        except ValueError as e:
            self.bad_inputs += 1
            self.node.status("bad_input", f"{name}: {e}", level=1)
            return
        self._emit(name, j.stamp_ns, (j.position, j.velocity))

    def _ee_target(self, msg: PointStamped) -> None:
        p = msg.point
        self._emit("ee_target", convert.stamp_ns(msg.header.stamp), (p.x, p.y, p.z))

    def _kettle(self, msg: Odometry) -> None:
        b = convert.body_from_msg(msg, check=False)
        self._emit("kettle", b.stamp_ns, (b.position, b.orientation, b.linear, b.angular))

    def _layout(self, msg: String) -> None:
        try:
            d = data.load_json("maze_layout", msg.data)
            layout = MazeLayout.from_dict(d["layout"])
        except (ValueError, KeyError, TypeError, json.JSONDecodeError) as e:
            self.node.status("bad_input", f"maze layout: {e}", level=1)
            return
        if self.on_layout is not None:
            self.on_layout(layout)
        self._layout_known = True
        held, self._held = self._held, None
        self._deliver(held)
