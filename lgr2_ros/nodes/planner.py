"""planner: the higher-level policy; a subgoal per tick (a new one every k ticks) toward g*.

g* and its tolerance come from /lgr2/reward_params (latched; /lgr2/goal carries the same
point for foreign nodes); parameters made for another task are refused with a ``bad_input``
status. A new /lgr2/instruction or a new episode (/lgr2/episode) drops
the goal at once: without a goal the planner publishes nothing. Reports ``goal`` and
``success`` (first tick within the tolerance) on /lgr2/status, and g* (a sphere of the tolerance's
radius) and the subgoal on /lgr2/markers whenever either changes (not for the kitchen: its goals
and subgoals are joint values, published in the frame ``names.KITCHEN_GOAL_FRAME``).
"""

from __future__ import annotations

import json

import numpy as np
from geometry_msgs.msg import PointStamped
from std_msgs.msg import String

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_publisher, for_topic
from lgr2_ros.graph.markers import GoalMarkers
from lgr2_ros.graph.planner import PlannerCore
from lgr2_ros.graph.policies import make_high_level
from lgr2_ros.graph.state import ObservationBuilder, Snapshot, snapshot_is_finite
from lgr2_ros.nodes._common import Lgr2Node, main_of
from lgr2_ros.nodes._state_inputs import StateInputs, fixed_velocity
from lgr2_ros.rl.core.reward_task import check_reward_task
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import MazeLayout
from lgr2_ros.world.tasks import spec as task_spec


class Planner(Lgr2Node):
    def __init__(self) -> None:
        super().__init__("planner")
        self.task = self.param("task")
        spec, k = self.param("policy"), int(self.param("k"))
        if spec == "expert":
            k = k or task_spec(self.task).k
        self.high, k = make_high_level(spec, self.task, k)  # k = 0: the policy's own k
        k = k or task_spec(self.task).k
        self.builder = ObservationBuilder(self.task, fixed_velocity=fixed_velocity(self))
        # the kitchen's goals are joint values, not places: labelled so, and no goal markers
        self.goal_frame = names.KITCHEN_GOAL_FRAME if self.task == "kitchen" else names.WORLD_FRAME
        self.core = PlannerCore(self.task, k, self.high, self.builder)
        self._params: dict | None = None
        self._bin: np.ndarray | None = None
        self._seen_episode = False
        self.inputs = StateInputs(
            self,
            self.task,
            self.param("poses"),
            self._on_tick,
            self._on_layout,
            pose_source=self.param("pose_source"),
            tool_frame=self.param("tool_frame"),
        )
        self.pub = self.create_publisher(PointStamped, names.SUBGOAL, for_publisher(names.SUBGOAL))
        self.markers = GoalMarkers()
        self.markers_pub = self.create_publisher(
            convert.MarkerArray, names.MARKERS, for_publisher(names.MARKERS)
        )
        # A reset or an instruction is seen before the params it caused: the events executor
        # takes messages as they arrive (the params come a language round trip later), and the
        # single-threaded one takes several ready at once in this creation order.
        self.create_subscription(String, names.EPISODE, self._on_episode, for_topic(names.EPISODE))
        self.create_subscription(
            String, names.INSTRUCTION, self._on_instruction, for_topic(names.INSTRUCTION)
        )
        self.create_subscription(String, names.REWARD_PARAMS, self._on_params, for_topic(names.REWARD_PARAMS))

    def _on_layout(self, layout: MazeLayout) -> None:
        self.builder.layout = layout
        if hasattr(self.high, "layout"):
            self.high.layout = layout

    def _on_episode(self, msg: String) -> None:
        # The first episode this planner hears of is the one in progress (latched, possibly
        # delivered after a goal when the bridge starts last): only later ones are new episodes.
        if self._seen_episode:
            self._drop_goal("a new episode")
        self._seen_episode = True

    def _on_instruction(self, msg: String) -> None:
        if self._params is not None and self._params.get("instruction") == msg.data:
            return  # its params were already taken (they can overtake the instruction)
        self._drop_goal("a new instruction")

    def _drop_goal(self, why: str) -> None:
        if self.core.goal is not None:
            self.status("goal_dropped", f"{why} preempts the goal")
        self.core.clear_goal()
        self._params = None
        self.inputs.assembler.reset()
        self._show_markers(None)

    def _on_params(self, msg: String) -> None:
        p: object = None
        try:
            p = json.loads(msg.data)
            check_reward_task(p, self.task)  # also: p is a JSON object
            goal = np.asarray(p["goal"], dtype=float)
            tol = float(p["tolerance"])
            if goal.shape != (3,) or not np.all(np.isfinite(goal)):
                raise ValueError(f"goal {p['goal']} is not 3 finite numbers")
        except (ValueError, KeyError, TypeError) as e:
            made_for = p.get("instruction", "") if isinstance(p, dict) else ""
            self.status("bad_input", f"reward params: {e}", level=1, instruction=made_for)
            return
        self._params = p
        if p.get("goal_source") == "env":
            if self._bin is None:
                self.status("waiting", "goal from the bin pose: waiting for /lgr2/bin_pose", level=1)
                return
            goal = np.array([self._bin[0], self._bin[1], ws.BIN_GOAL_Z])
        self.core.set_goal(goal, tol)
        self._show_markers(None)
        self.status(
            "goal",
            f"goal {np.round(goal, 4).tolist()} tolerance {tol:g}",
            goal=",".join(f"{v:.6f}" for v in goal),
            tolerance=tol,
            instruction=p.get("instruction", ""),
        )

    def _on_tick(self, s: Snapshot) -> None:
        if s.bin_pos is not None:
            self._bin = s.bin_pos
        if not snapshot_is_finite(s):
            self.status("bad_input", f"non-finite state at stamp {s.stamp_ns}: no subgoal", level=1)
            return
        try:
            step = self.core.on_tick(s)
        except ValueError as e:
            self.status("error", str(e), level=2)
            return
        if step is None:
            return
        self.pub.publish(convert.point_to_msg(data.Point(s.stamp_ns, step.subgoal, self.goal_frame)))
        self._show_markers(step.subgoal, s.stamp_ns)
        if step.success:
            self.status(
                "success",
                f"goal reached within {self.core.tolerance:g}",
                distance=f"{step.distance:.4f}",
                stamp_ns=s.stamp_ns,
            )

    def _show_markers(self, subgoal: np.ndarray | None, stamp_ns: int | None = None) -> None:
        """g* and the subgoal on /lgr2/markers, when they differ from what was last sent."""
        if self.goal_frame != names.WORLD_FRAME:
            return
        stamp = self.now_ns() if stamp_ns is None else stamp_ns
        shown = self.markers.update(self.core.goal, self.core.tolerance, subgoal, stamp)
        if shown is not None:
            self.markers_pub.publish(convert.markers_to_msg(shown))


def main(args: list[str] | None = None) -> int:
    return main_of(Planner, args)


if __name__ == "__main__":
    raise SystemExit(main())
