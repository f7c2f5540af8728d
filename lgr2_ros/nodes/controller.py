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
``max_speed``, ``max_accel`` and ``watchdog_timeout`` may be set while the node runs
(``ros2 param set /controller max_speed 0.5``): the next tick obeys them; a value out of the
declared range is refused with the reason and the old value stays.
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_publisher, for_topic
from lgr2_ros.control.limits import CommandLimiter, LimitConfig, Watchdog
from lgr2_ros.graph.controller import ControllerCore, SubgoalPairing
from lgr2_ros.graph.policies import make_low_level
from lgr2_ros.graph.state import ObservationBuilder, Snapshot
from lgr2_ros.nodes._common import Lgr2Node, main_of
from lgr2_ros.nodes._state_inputs import StateInputs
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import MazeLayout


class Controller(Lgr2Node):
    def __init__(self) -> None:
        self.watchdog_stops = 0  # before the diagnostics timer can read it
        super().__init__("controller")
        task = self.param("task")
        fixed = float(self.param("fixed_velocity")) if self.param("use_fixed_velocity") else None
        self.builder = ObservationBuilder(task, fixed_velocity=fixed)
        limits = LimitConfig(
            max_speed=float(self.param("max_speed")), max_accel=float(self.param("max_accel"))
        )
        self.core = ControllerCore(
            make_low_level(self.param("policy"), task), CommandLimiter(limits), self.builder
        )
        timeout = float(self.param("watchdog_timeout"))
        self.watchdog = Watchdog({"state": timeout, "subgoal": timeout})
        self.pairing = SubgoalPairing(self.param("subgoal_sync"), round(1.5 * ws.CONTROL_DT * 1e9))
        self._last: JointState | None = None
        self._stopped = False
        self.inputs = StateInputs(self, task, self.param("poses"), self._on_tick, self._on_layout)
        self.create_subscription(PointStamped, names.SUBGOAL, self._on_subgoal, for_topic(names.SUBGOAL))
        self.create_subscription(String, names.EPISODE, self._new_episode, for_topic(names.EPISODE))
        self.pub = self.create_publisher(JointState, names.GRIPPER_CMD, for_publisher(names.GRIPPER_CMD))
        self._watchdog_timer = None
        if timeout > 0:
            self._start_watchdog()
        self.add_on_set_parameters_callback(self._check_params)
        self.add_post_set_parameters_callback(self._apply_params)

    _LIVE = ("max_speed", "max_accel", "watchdog_timeout")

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
                max_speed=float(limits.get("max_speed", self.core.limiter.config.max_speed)),
                max_accel=float(limits.get("max_accel", self.core.limiter.config.max_accel)),
            )
        except ValueError as e:
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _apply_params(self, params: list[Parameter]) -> None:
        """The accepted limits, for the next tick on (runs on the parameter services' thread)."""
        live = {p.name: float(p.value) for p in params if p.name in self._LIVE}
        limits = {k: v for k, v in live.items() if k != "watchdog_timeout"}
        if limits:
            self.core.limiter.configure(**limits)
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
        self.core.reset()
        self.pairing.reset()
        self._last = None

    def _on_layout(self, layout: MazeLayout) -> None:
        self.builder.layout = layout

    def _on_tick(self, s: Snapshot) -> None:
        self.watchdog.feed("state", time.monotonic())
        if self.pairing.is_repeat(s.stamp_ns):  # a re-sent tick: the same answer again
            if self._last is not None:
                self.pub.publish(self._last)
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
        self._last = convert.command_to_msg(data.Command(s.stamp_ns, action))
        self.pub.publish(self._last)
        if self._stopped and not reasons:
            self._stopped = False
            self.status("resumed", "state and subgoal are fresh again")
        if any(r.startswith(("nan", "policy_error", "shape")) for r in reasons):
            self.status("guard", f"zero motion at stamp {s.stamp_ns}: {', '.join(reasons)}", level=1)

    def loop_values(self) -> dict[str, str]:
        return {**super().loop_values(), "watchdog_stops": str(self.watchdog_stops)}

    def _check_watchdog(self) -> None:
        stale = self.watchdog.stale(time.monotonic())
        if not stale:
            return
        action = self.core.limiter.stop()
        self.pub.publish(convert.command_to_msg(data.Command(self.now_ns(), action, names.WATCHDOG_FRAME)))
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
