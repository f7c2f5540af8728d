"""sim_bridge: MuJoCo stands in for the arm and the RealSense, on the topics they use.

Publishes per tick /clock, /lgr2/ee_pose, /lgr2/gripper_state, /lgr2/object_pose and
/lgr2/bin_pose (ground truth, one stamp per tick); the kitchen instead /joint_states,
/lgr2/ee_target, /lgr2/kitchen/devices and /lgr2/kitchen/kettle (the env's noisy readings,
12.5 Hz ticks); camera topics every ``round(tick rate / camera_rate_hz)`` ticks,
and latched /lgr2/episode, /lgr2/maze_layout,
/lgr2/camera_pose. TF (lgr2_ros.graph.tf_tree): ``base_frame`` -> ``tool_frame`` on /tf with
every tick (re-sent ticks too: a late consumer needs it), world -> ``base_frame`` and
``base_frame`` -> camera_color_optical_frame on /tf_static at the first reset and whenever a
reset moves them. Obeys /lgr2/gripper_cmd, or with ``command_interface`` ``servo`` (read-only)
the standard arm command instead: a MoveIt Servo twist on ``servo_twist_topic`` (m/s in
``servo_frame``, the world's axes; another frame or an angular velocity is refused) and the
gripper value on ``gripper_command_topic`` (-1 closed .. +1 open), turned back into the action
(lgr2_ros.control.servo). Realtime steps with the latest of each; lockstep steps on a twist
stamped with the pending tick joined with a gripper value sent since the last step (the
controller sends one per answer, before the twist); a twist stamped
``names.WATCHDOG_STAMP_NS`` (a watchdog stop) never answers a tick.

mode ``realtime``: a wall timer at ``rate_hz`` steps with the latest command, or holds
still when none arrived within ``cmd_timeout`` (what an arm driver does). mode
``lockstep``: one step per command answering the pending tick (equal stamps), so runs are
deterministic and as fast as the graph; the pending tick (with its camera frame, if it has
one) is re-sent every ``lockstep_resend`` s of wall time while nobody answers.
/lgr2/markers (maze walls and gates, bin, recent gripper and block paths; ``delete_all``
first after a reset) goes out every ``markers.PUBLISH_PERIOD_S`` of wall time while ticks come.
Services: /lgr2/sim/reset (Trigger, uses parameter ``seed`` then increments it; the
answer's message is the episode JSON), /lgr2/sim/pause (SetBool). ``rt_priority`` > 0 runs
it under SCHED_FIFO, as an arm driver runs. ``lifecycle`` true (read-only) makes it a managed
node: ``configure`` builds the simulation (and its first episode) and offers the two services,
``activate`` starts ticking (the realtime timer's steps, the lockstep answers: as an unpause),
``deactivate`` holds the arm still and stops ticking (the pause request is kept apart),
``cleanup`` closes the simulation.
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import TwistStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_publisher, for_topic
from lgr2_ros.control.servo import TwistGripperJoin, action_of_twist, twist_problem
from lgr2_ros.graph import markers
from lgr2_ros.graph.bridge import LatencyMeter, LockstepGate, SimBridgeCore
from lgr2_ros.graph.state import Snapshot, split_kitchen_objects
from lgr2_ros.graph.tf_tree import SimFrames
from lgr2_ros.nodes._common import Lgr2Node, main_of
from lgr2_ros.nodes._servo_io import command_interface, servo_topics
from lgr2_ros.world.maze_layout import MazeLayout
from lgr2_ros.world.tasks import spec as task_spec


class SimBridge(Lgr2Node):
    def __init__(self) -> None:
        super().__init__("sim_bridge")
        self.mode = self.param("mode")
        if self.mode not in ("realtime", "lockstep"):
            raise ValueError(f"mode must be realtime or lockstep, got {self.mode!r}")
        if self.get_parameter("use_sim_time").value:
            raise ValueError("sim_bridge publishes /clock itself: do not give it use_sim_time:=true")
        self.core: SimBridgeCore | None = None  # built by _configure: at once without lifecycle
        self.camera_every = 0
        self._sim_services: list = []
        self.gate = LockstepGate()
        self.latency = LatencyMeter()
        self.pause_requested = bool(self.param("start_paused"))
        self._ticking = self.lifecycle is None  # managed: from activate on
        self.paused = self.pause_requested or not self._ticking  # what the tick paths read
        self._unpublished = True
        self._last_cmd: tuple[float, np.ndarray] | None = None
        self._grip = 1.0
        self.start_ticking()
        self.scene = markers.SceneMarkers()
        self._markers_at = 0.0
        self.frames = SimFrames(self.param("base_frame"), self.param("tool_frame"))
        self._static_sent: list[tuple] | None = None
        # one /tf message for base -> tool, moved to each tick (convert.move_transform)
        self._tool_tf = convert.tf_to_msg([self.frames.tool(self.frames.base_in_world, 0)])
        p = {
            n: self.create_publisher(m, n, for_publisher(n))
            for n, m in (
                (names.CLOCK, convert.Clock),
                (names.EE_POSE, convert.PoseStamped),
                (names.GRIPPER_STATE, JointState),
                (names.OBJECT_POSE, convert.PoseStamped),
                (names.BIN_POSE, convert.PoseStamped),
                (names.EPISODE, convert.String),
                (names.MAZE_LAYOUT, convert.String),
                (names.CAMERA_POSE, convert.PoseStamped),
                (names.COLOR_IMAGE, convert.Image),
                (names.DEPTH_IMAGE, convert.Image),
                (names.CAMERA_INFO, convert.CameraInfo),
                (names.MARKERS, convert.MarkerArray),
                (names.TF, convert.TFMessage),
                (names.TF_STATIC, convert.TFMessage),
                (names.JOINT_STATES, JointState),
                (names.EE_TARGET, convert.PointStamped),
                (names.KITCHEN_DEVICES, JointState),
                (names.KITCHEN_KETTLE, convert.Odometry),
            )
        }
        self.pub = p
        self.servo = servo_topics(self) if command_interface(self) == "servo" else None
        self.join = TwistGripperJoin()
        tick = task_spec(self.param("task"))  # a twist is the action's offset per control period
        self._servo_scale = (tick.control_dt, tick.action_scale)
        if self.servo is None:
            self.create_subscription(
                JointState, names.GRIPPER_CMD, self._on_command, for_topic(names.GRIPPER_CMD)
            )
        else:  # the gripper's first: with both waiting, the executor takes them in this order
            self.create_subscription(
                Float64MultiArray, self.servo.gripper, self._on_gripper, for_topic(names.GRIPPER_COMMANDS)
            )
            self.create_subscription(
                TwistStamped, self.servo.twist, self._on_twist, for_topic(names.SERVO_TWIST)
            )
            self.status(
                "command_interface",
                f"obeys the servo command: twists in {self.servo.frame!r} on {self.servo.twist}, the "
                f"gripper value on {self.servo.gripper}",
            )
        self.add_on_set_parameters_callback(self._check_params)
        if self.mode == "realtime":
            self.create_timer(1.0 / float(self.param("rate_hz")), self._realtime_tick)
        else:
            self.create_timer(float(self.param("lockstep_resend")), self._resend)
        self.create_timer(float(self.param("stats_period")), self._stats)
        self._t0 = time.monotonic()
        if self.lifecycle is None:
            self._configure()

    # -- lifecycle (lifecycle:=true; on the executor thread, between ticks) ------------------------
    def _configure(self) -> None:
        self.core = SimBridgeCore(
            self.param("task"), int(self.param("seed")), int(self.param("width")), int(self.param("height"))
        )
        cam = float(self.param("camera_rate_hz"))
        self.camera_every = max(1, round((1.0 / self.core.dt) / cam)) if cam > 0 else 0
        self._sim_services = [
            self.create_service(Trigger, names.RESET, self._on_reset),
            self.create_service(SetBool, names.PAUSE, self._on_pause),
        ]
        try:
            self._reset(self.core.seed)
        except BaseException:
            self._cleanup()
            raise

    def _activate(self) -> None:
        self._ticking = True
        self.paused = self.pause_requested
        if not self.paused:
            self._resume()

    def _deactivate(self) -> None:
        self._ticking, self.paused = False, True
        self._last_cmd = None  # realtime: no command from before moves it once active again

    def _cleanup(self) -> None:
        for srv in self._sim_services:
            self.destroy_service(srv)
        self._sim_services = []
        if self.core is not None:
            self.core.close()
            self.core = None
        self.gate.pending = None
        self._unpublished, self._static_sent = True, None

    # -- parameters and services -----------------------------------------------------------
    def _check_params(self, params: list[Parameter]) -> SetParametersResult:
        for prm in params:
            if prm.name == "seed":
                if prm.type_ != Parameter.Type.INTEGER:
                    return SetParametersResult(successful=False, reason="seed must be an integer")
                if self.core is not None:  # unconfigured: configure reads the parameter
                    self.core.seed = int(prm.value)
            elif prm.name in ("task", "mode", "width", "height", "rate_hz", "camera_rate_hz"):
                return SetParametersResult(successful=False, reason=f"{prm.name} is fixed at start-up")
        return SetParametersResult(successful=True)

    def _reset(self, seed: int) -> dict:
        ep = self.core.reset(seed)
        self.set_parameters([Parameter("seed", Parameter.Type.INTEGER, seed + 1)])
        self._last_cmd = None
        self.gate.pending = None
        self.join.reset()
        stamp = self.core.time_ns
        self.pub[names.EPISODE].publish(convert.string_msg(data.dump_json("episode", ep)))
        if "layout" in ep:
            self.pub[names.MAZE_LAYOUT].publish(
                convert.string_msg(data.dump_json("maze_layout", {"layout": ep["layout"]}))
            )
        pos, quat = self.core.camera_pose()
        self.pub[names.CAMERA_POSE].publish(convert.pose_to_msg(data.Pose(stamp, pos, quat)))
        self._publish_static(pos, quat, stamp)
        layout = MazeLayout.from_dict(ep["layout"]) if "layout" in ep else None
        scene = self.scene.reset(layout, stamp, self.core.snapshot().bin_pos)
        self.pub[names.MARKERS].publish(convert.markers_to_msg(scene))
        self._markers_at = time.monotonic()
        self._unpublished = True
        if not self.paused:
            self._publish_tick()
        return ep

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            ep = self._reset(self.core.seed)
        except (ValueError, RuntimeError) as e:
            response.success, response.message = False, str(e)
            return response
        response.success, response.message = True, data.dump_json("episode", ep)
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.pause_requested = bool(request.data)
        self.paused = self.pause_requested or not self._ticking
        if not self.paused:
            self._resume()
        response.success = True
        response.message = "paused" if self.pause_requested else "running" if self._ticking else "inactive"
        return response

    def _resume(self) -> None:
        if self._unpublished:
            self._publish_tick()
        elif self.gate.pending is not None:
            self._publish_tick(resend=True)

    # -- ticks -----------------------------------------------------------------------------
    def _publish_tick(self, resend: bool = False) -> None:
        s = self.core.snapshot()
        t = s.stamp_ns
        self.pub[names.CLOCK].publish(convert.clock_msg(t))
        if s.object_pos is not None:
            self.pub[names.OBJECT_POSE].publish(
                convert.pose_to_msg(data.Pose(t, s.object_pos, s.object_quat))
            )
        if s.bin_pos is not None:
            self.pub[names.BIN_POSE].publish(convert.pose_to_msg(data.Pose(t, s.bin_pos)))
        if s.fingers is not None:
            self.pub[names.GRIPPER_STATE].publish(
                convert.gripper_state_to_msg(data.GripperState(t, s.fingers))
            )
        if s.object_q is not None:
            self._publish_kitchen(s)
        # A camera tick's frame goes out again with its re-sent tick: in lockstep a frame the
        # perception node missed (started late, best-effort loss) would otherwise never come, and
        # a graph waiting on perceived poses would wait for it forever.
        if self.camera_every and self.core.steps % self.camera_every == 0:
            self._publish_camera(t)
        if self.mode == "lockstep":
            self.gate.publish(t)
        if not resend:
            self.latency.sent(t, time.monotonic())
        self.pub[names.EE_POSE].publish(convert.pose_to_msg(data.Pose(t, s.ee)))
        convert.move_transform(self._tool_tf.transforms[0], t, self.frames.tool_offset(s.ee))
        self.pub[names.TF].publish(self._tool_tf)
        self._unpublished = False
        if not resend:
            self.tick()
            self.scene.tick(s.ee, s.object_pos, s.bin_pos)
            if self.mode == "lockstep":  # realtime: before the next step, outside the latency
                self._publish_markers(t)

    def _publish_static(self, camera_pos: np.ndarray, camera_quat: np.ndarray, stamp: int) -> None:
        """/tf_static (one message, as tf2_ros' static broadcaster sends), when its transforms changed."""
        static = self.frames.static(camera_pos, camera_quat, stamp)
        sent = [(t.parent, t.child, *t.translation, *t.rotation) for t in static]
        if sent != self._static_sent:
            self.pub[names.TF_STATIC].publish(convert.tf_to_msg(static))
            self._static_sent = sent

    def _publish_kitchen(self, s: Snapshot) -> None:
        """The kitchen's joint-space state of one tick (the env's readings, sensor noise included)."""
        t = s.stamp_ns
        self.pub[names.JOINT_STATES].publish(
            convert.joints_to_msg(data.Joints(t, names.KITCHEN_ARM_JOINTS, s.robot_q, s.robot_v))
        )
        self.pub[names.EE_TARGET].publish(convert.point_to_msg(data.Point(t, s.ee_target)))
        dev_q, dev_v, (pos, quat, lin, ang) = split_kitchen_objects(s.object_q, s.object_v)
        self.pub[names.KITCHEN_DEVICES].publish(
            convert.joints_to_msg(data.Joints(t, names.KITCHEN_DEVICE_JOINTS, dev_q, dev_v))
        )
        kettle = data.BodyState(t, pos, quat, lin, ang, child_frame_id=names.KETTLE_FRAME)
        self.pub[names.KITCHEN_KETTLE].publish(convert.body_to_msg(kettle))

    def _publish_markers(self, stamp_ns: int) -> None:
        """The scene and paths, every PUBLISH_PERIOD_S of wall time. Building them takes 1 ms
        (pick_place) to 6 ms (the maze's walls) on an AMD EPYC: in realtime they go out at the
        start of a tick, before its step, so no command waits behind them (docs/ros.md)."""
        now = time.monotonic()
        if now - self._markers_at >= markers.PUBLISH_PERIOD_S:
            self._markers_at = now
            self.pub[names.MARKERS].publish(convert.markers_to_msg(self.scene.markers(stamp_ns)))

    def _publish_camera(self, t: int) -> None:
        rgb, depth_mm, info = self.core.render()
        self.pub[names.COLOR_IMAGE].publish(convert.color_to_msg(data.Image(t, rgb, names.OPTICAL_FRAME)))
        self.pub[names.DEPTH_IMAGE].publish(
            convert.depth_to_msg(data.Image(t, depth_mm, names.OPTICAL_FRAME))
        )
        self.pub[names.CAMERA_INFO].publish(
            convert.intrinsics_to_msg(
                data.Intrinsics(
                    t, info.width, info.height, info.fx, info.fy, info.cx, info.cy, names.OPTICAL_FRAME
                )
            )
        )

    def _on_command(self, msg: JointState) -> None:
        now = time.monotonic()
        try:
            cmd = convert.command_from_msg(msg)
        except ValueError as e:
            self.status("bad_command", str(e), level=1)
            return
        from_watchdog = cmd.frame_id == names.WATCHDOG_FRAME
        if not from_watchdog:
            self.latency.received(cmd.stamp_ns, now)
        if not np.all(np.isfinite(cmd.action)):
            self.status("bad_command", f"non-finite command {cmd.action.tolist()} ignored", level=1)
            return
        if self.mode == "realtime":
            self._last_cmd = (now, cmd.action)
        elif not self.paused and not from_watchdog and self.gate.accept(cmd.stamp_ns):
            self._step(cmd.action)
            self._publish_tick()

    def _on_twist(self, msg: TwistStamped) -> None:
        now = time.monotonic()
        try:
            t = convert.twist_from_msg(msg)
        except ValueError as e:
            self.status("bad_command", str(e), level=1)
            return
        why = twist_problem(t.frame_id, t.angular, self.servo.frame)
        if why is not None:
            self.status("bad_command", f"{why}; ignored", level=1)
            return
        from_watchdog = t.stamp_ns == names.WATCHDOG_STAMP_NS
        if not from_watchdog:
            self.latency.received(t.stamp_ns, now)
        if self.mode == "realtime":
            self._last_cmd = (now, action_of_twist(t.linear, self._grip, *self._servo_scale))
        elif not self.paused and not from_watchdog and t.stamp_ns == self.gate.pending:
            self.join.twist(t.stamp_ns, t.linear)
            self._servo_step()

    def _on_gripper(self, msg: Float64MultiArray) -> None:
        try:
            grip = float(np.clip(convert.gripper_command_from_msg(msg), -1.0, 1.0))
        except ValueError as e:
            self.status("bad_command", str(e), level=1)
            return
        if self.mode == "realtime":  # held from now on, with or without a fresh twist
            self._grip = grip
            if self._last_cmd is not None:
                t, action = self._last_cmd
                self._last_cmd = (t, np.array([*action[:3], grip]))
        else:
            self.join.gripper(grip)
            self._servo_step()

    def _servo_step(self) -> None:
        """Lockstep: step on a twist answering the pending tick once its gripper value is in."""
        answer = None if self.paused else self.join.take(*self._servo_scale)
        if answer is not None and self.gate.accept(answer[0]):
            self._step(answer[1])
            self._publish_tick()

    def _step(self, action: np.ndarray) -> None:
        self._grip = float(np.clip(action[3], -1.0, 1.0))
        self.core.step(action)

    def _realtime_tick(self) -> None:
        if self.paused:
            return
        if not self._unpublished:  # the last published tick's scene, stamped with it
            self._publish_markers(self.core.time_ns)
        now = time.monotonic()
        fresh = self._last_cmd is not None and now - self._last_cmd[0] <= float(self.param("cmd_timeout"))
        self._step(self._last_cmd[1] if fresh else np.array([0.0, 0.0, 0.0, self._grip]))
        self._publish_tick()

    def _resend(self) -> None:
        if not self.paused and self.gate.pending is not None:
            if self.join.holds(self.gate.pending):
                self.status(
                    "waiting",
                    f"tick {self.gate.pending} has its twist but no gripper value on {self.servo.gripper} "
                    "yet (lockstep steps on both)",
                    level=1,
                )
            self._publish_tick(resend=True)

    def _stats(self) -> None:
        if self.core is None:  # unconfigured (lifecycle)
            return
        wall = time.monotonic() - self._t0
        self.status(
            "stats",
            f"{self.tick_total()} ticks in {wall:.1f} s",
            log=False,
            mode=self.mode,
            ticks=self.tick_total(),
            wall_s=f"{wall:.3f}",
            steps=self.core.steps,
            latency_ms_window=",".join(f"{x:.3f}" for x in self.latency.window_ms()),
            **{k: f"{v:.4f}" for k, v in self.latency.percentiles_ms().items()},
        )

    def loop_values(self) -> dict[str, str]:
        """The command latency (state tick out -> its command in) beside the tick rate."""
        p = self.latency.percentiles_ms()
        if not p:
            return {"latency_ms_p99": "", "latency_samples": "0"}
        return {"latency_ms_p99": f"{p['latency_ms_p99']:.3f}", "latency_samples": str(p["latency_samples"])}

    def close(self) -> None:
        if self.core is not None:
            self.core.close()


def main(args: list[str] | None = None) -> int:
    return main_of(SimBridge, args)


if __name__ == "__main__":
    raise SystemExit(main())
