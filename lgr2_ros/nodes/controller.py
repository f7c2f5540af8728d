"""controller: the lower-level policy toward the subgoal, then speed/acceleration limits.

A command is stamped with the state tick it answers. ``subgoal_sync`` says which subgoal:
``stamp`` waits for the planner's subgoal of the same tick (lockstep, deterministic),
``latest`` answers at once with the newest subgoal at most 1.5 ticks old (realtime and
hardware: the planner is off the critical path; a new subgoal acts one tick later).
A watchdog (wall clock, period ``watchdog_period``) sends zero motion (gripper held) while
the state or the subgoal is older than ``watchdog_timeout`` s (0 disables it: in lockstep
nothing moves without a command anyway); non-finite states, subgoals or policy outputs
also give zero motion. ``fixed_velocity``
(with ``use_fixed_velocity``) replaces the velocity part of the observation.
``rt_priority`` > 0 runs the node under SCHED_FIFO (the control loop's latency, see README).
``command_interface`` ``servo`` (read-only) adds the standard arm command to /lgr2/gripper_cmd,
which stays the graph's record of the command (bags, evaluate's metrics): per answer first the
gripper value (std_msgs/Float64MultiArray on ``gripper_command_topic``, -1 closed .. +1 open),
then MoveIt Servo's twist (geometry_msgs/TwistStamped on ``servo_twist_topic``, the limited
velocity in m/s in ``servo_frame``, stamped with the tick); a watchdog stop sends a zero twist
stamped ``names.WATCHDOG_STAMP_NS`` and no gripper value (lgr2_ros.control.servo).
``max_speed``, ``max_accel`` and ``watchdog_timeout`` may be set while the node runs
(``ros2 param set /controller max_speed 0.5``): the next tick obeys them; a value out of the
declared range is refused with the reason and the old value stays.
``lifecycle`` true (read-only) makes it a managed node (``ros2 lifecycle set /controller ...``):
it starts unconfigured; ``configure`` loads and checks the policy (a bad one refuses it with the
reason, on /lgr2/status as ``lifecycle``), ``activate`` starts commanding, ``deactivate`` sends
the watchdog's zero motion on every command interface and stops, ``cleanup`` drops the policy,
``shutdown`` ends the process. Not active it takes states in and sends nothing out.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from geometry_msgs.msg import PointStamped, TwistStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_publisher, for_topic
from lgr2_ros.control.servo import servo_twist
from lgr2_ros.control.watchdog import Watchdog
from lgr2_ros.envs.limits import CommandLimiter, LimitConfig
from lgr2_ros.graph.controller import ControllerCore, SubgoalPairing
from lgr2_ros.graph.policies import make_low_level
from lgr2_ros.graph.state import ObservationBuilder, Snapshot
from lgr2_ros.nodes._common import Lgr2Node, main_of
from lgr2_ros.nodes._servo_io import command_interface, servo_topics
from lgr2_ros.nodes._state_inputs import StateInputs, fixed_velocity
from lgr2_ros.world.maze_layout import MazeLayout
from lgr2_ros.world.tasks import spec as task_spec


class Controller(Lgr2Node):
    def __init__(self) -> None:
        self.watchdog_stops = 0  # before the diagnostics timer can read it
        super().__init__("controller")
        task = self.param("task")
        self.builder = ObservationBuilder(task, fixed_velocity=fixed_velocity(self))
        tick = task_spec(task)
        limits = LimitConfig.for_task(
            task, max_speed=self.param("max_speed"), max_accel=self.param("max_accel")
        )
        self.limiter = CommandLimiter(limits)
        self.core: ControllerCore | None = None
        if self.lifecycle is None:
            self._configure()  # a bad policy: the error main_of reports
        self._commanding = self.lifecycle is None
        timeout = float(self.param("watchdog_timeout"))
        self.watchdog = Watchdog({"state": timeout, "subgoal": timeout})
        self.pairing = SubgoalPairing(self.param("subgoal_sync"), round(1.5 * tick.control_dt * 1e9))
        self._last: list[tuple[object, object]] = []  # (publisher, message) of the last answer
        self._stopped = False
        on_tick, on_subgoal = self._on_tick, self._on_subgoal
        if self.lifecycle is not None:  # states in, nothing out while not active
            on_tick, on_subgoal = self._while_active(on_tick), self._while_active(on_subgoal)
        self.inputs = StateInputs(
            self,
            task,
            self.param("poses"),
            on_tick,
            self._on_layout,
            pose_source=self.param("pose_source"),
            tool_frame=self.param("tool_frame"),
        )
        self.create_subscription(PointStamped, names.SUBGOAL, on_subgoal, for_topic(names.SUBGOAL))
        self.create_subscription(String, names.EPISODE, self._new_episode, for_topic(names.EPISODE))
        self.pub = self.create_publisher(JointState, names.GRIPPER_CMD, for_publisher(names.GRIPPER_CMD))
        self.servo = servo_topics(self) if command_interface(self) == "servo" else None
        if self.servo is not None:
            self.grip_pub = self.create_publisher(
                Float64MultiArray, self.servo.gripper, for_publisher(names.GRIPPER_COMMANDS)
            )
            self.twist_pub = self.create_publisher(
                TwistStamped, self.servo.twist, for_publisher(names.SERVO_TWIST)
            )
        self._watchdog_timer = None
        if timeout > 0:
            self._start_watchdog()
        self.add_on_set_parameters_callback(self._check_params)
        self.add_post_set_parameters_callback(self._apply_params)

    _LIVE = ("max_speed", "max_accel", "watchdog_timeout")

    # -- lifecycle (lifecycle:=true; on the executor thread, between ticks) ------------------------
    def _configure(self) -> None:
        self.core = ControllerCore(
            make_low_level(self.param("policy"), self.param("task")), self.limiter, self.builder
        )

    def _activate(self) -> None:
        now = time.monotonic()  # the watchdog counts its inputs' age from now
        for name in self.watchdog.timeouts:
            self.watchdog.feed(name, now)
        self._commanding = True

    def _deactivate(self) -> None:
        if self._commanding:
            self._commanding = False
            self._send_stop()
        self._last = []

    def _cleanup(self) -> None:
        self.core = None
        self.pairing.reset()

    def _while_active(self, callback: Callable[[Any], None]) -> Callable[[Any], None]:
        def gated(arg: Any) -> None:
            if self._commanding:
                callback(arg)

        return gated

    def _start_watchdog(self) -> None:
        if self._watchdog_timer is None:
            self._watchdog_timer = self.create_timer(
                float(self.param("watchdog_period")), self._check_watchdog
            )

    def _check_params(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse limits the limiter would refuse (the descriptors' ranges are checked before)."""
        limits = {p.name: p.value for p in params if p.name in ("max_speed", "max_accel")}
        try:
            LimitConfig(
                max_speed=float(limits.get("max_speed", self.limiter.config.max_speed)),
                max_accel=float(limits.get("max_accel", self.limiter.config.max_accel)),
            )
        except ValueError as e:
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _apply_params(self, params: list[Parameter]) -> None:
        """The accepted limits, for the next tick on (runs on the parameter services' thread)."""
        live = {p.name: float(p.value) for p in params if p.name in self._LIVE}
        limits = {k: v for k, v in live.items() if k != "watchdog_timeout"}
        if limits:
            self.limiter.configure(**limits)
        if "watchdog_timeout" in live:
            self.watchdog.set_timeout(live["watchdog_timeout"])
            if live["watchdog_timeout"] > 0:
                now = time.monotonic()  # a watchdog switched on counts its inputs' age from now
                for name in self.watchdog.timeouts:
                    self.watchdog.feed(name, now)
                self._start_watchdog()
        if live:
            self.status("limits", ", ".join(f"{k} {v:g}" for k, v in live.items()))

    def _new_episode(self, _: String) -> None:
        if self.core is not None:  # unconfigured (lifecycle): nothing to reset
            self.core.reset()
        self.pairing.reset()
        self._last = []

    def _on_layout(self, layout: MazeLayout) -> None:
        self.builder.layout = layout

    def _on_tick(self, s: Snapshot) -> None:
        self.watchdog.feed("state", time.monotonic())
        if self.pairing.is_repeat(s.stamp_ns):  # a re-sent tick: the same answer again
            for pub, msg in self._last:
                pub.publish(msg)
            return
        self._answer(self.pairing.add_state(s))

    def _on_subgoal(self, msg: PointStamped) -> None:
        t = convert.stamp_ns(msg.header.stamp)
        self.watchdog.feed("subgoal", time.monotonic())
        self._answer(self.pairing.add_subgoal(t, np.array([msg.point.x, msg.point.y, msg.point.z])))

    def _answer(self, pair: tuple[Snapshot, np.ndarray] | None) -> None:
        if pair is None:
            return
        s, sg = pair
        action, reasons = self.core.on_tick(s, sg)
        self._last = []
        if self.servo is not None:  # the gripper value first: the lockstep bridge joins it to the twist
            twist = data.Twist(s.stamp_ns, servo_twist(self.core.limiter, action), self.servo.frame)
            self._last += [
                (self.grip_pub, convert.gripper_command_to_msg(action[3])),
                (self.twist_pub, convert.twist_to_msg(twist)),
            ]
        self._last.append((self.pub, convert.command_to_msg(data.Command(s.stamp_ns, action))))
        for pub, msg in self._last:
            pub.publish(msg)
        if self._stopped and not reasons:
            self._stopped = False
            self.status("resumed", "state and subgoal are fresh again")
        if any(r.startswith(("nan", "observation_error", "policy_error", "shape")) for r in reasons):
            self.status("guard", f"zero motion at stamp {s.stamp_ns}: {', '.join(reasons)}", level=1)

    def loop_values(self) -> dict[str, str]:
        return {**super().loop_values(), "watchdog_stops": str(self.watchdog_stops)}

    def _send_stop(self) -> None:
        """Zero motion (the limiter's stop: gripper held) on every command interface."""
        action = self.limiter.stop()
        if self.servo is not None:
            stop = data.Twist(names.WATCHDOG_STAMP_NS, np.zeros(3), self.servo.frame)
            self.twist_pub.publish(convert.twist_to_msg(stop))
        self.pub.publish(convert.command_to_msg(data.Command(self.now_ns(), action, names.WATCHDOG_FRAME)))

    def _check_watchdog(self) -> None:
        if not self._commanding:  # not active (lifecycle): nothing goes out
            return
        stale = self.watchdog.stale(time.monotonic())
        if not stale:
            return
        self._send_stop()
        if not self._stopped:
            self._stopped = True
            self.watchdog_stops += 1
            self.status(
                "watchdog",
                f"zero motion: {' and '.join(stale)} older than {self.watchdog.timeouts['state']:g} s",
                level=1,
            )


def main(args: list[str] | None = None) -> int:
    return main_of(Controller, args)


if __name__ == "__main__":
    raise SystemExit(main())
