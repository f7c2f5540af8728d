"""evaluate: N episodes through the graph, every topic recorded to a rosbag2 MCAP bag.

Per episode: pause the bridge, set its ``seed`` parameter, reset, publish the episode's
instruction in words, wait until the planner acknowledges the goal (or the language stage
rejects it), resume, and watch ticks until the goal is reached or ``k x n`` ticks passed.
Episode windows are announced on /lgr2/status (``episode_start`` / ``episode_end``) so
``lgr2 bag-report`` recomputes the same summary from the bag. SIGINT or SIGTERM at any
point closes the bag (readable) and writes the summary of the finished episodes.
The summary is printed as one JSON line on stdout and written to ``summary`` (JSON; with a
bag, ``BAG/summary.json`` by default). It names the policy that ran (the ``policy``
parameter: "expert" or a folder, with its algorithm and the SHA-256 of its metadata.json),
as does the bag's metadata (custom data ``lgr2_policy``). Reward parameters made for another
task are refused (a ``bad_input`` status) and the episode that asked for them counts as
rejected.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_recorder, profile
from lgr2_ros.bagio.metrics import EpisodeData, episode_metrics, round_episode, summarize
from lgr2_ros.bagio.recorder import BagRecorder
from lgr2_ros.graph.episodes import instruction_for, max_ticks
from lgr2_ros.graph.state import required_inputs
from lgr2_ros.nodes._common import Lgr2Node
from lgr2_ros.nodes._sim_client import SimClient, StopRequestedError
from lgr2_ros.rl.core.records import dumps, policy_identity
from lgr2_ros.rl.core.reward_task import check_reward_task

# After pausing the bridge, how long to let messages already sent arrive before scoring.
SETTLE_S = 0.1


class Evaluate(Lgr2Node):
    def __init__(self, stop: threading.Event) -> None:
        super().__init__("evaluate")
        self.stop = stop
        self.task = self.param("task")
        self.policy = policy_identity(self.param("policy"))
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._statuses: list[data.Status] = []
        self._episode: EpisodeData | None = None
        self._window_start = 0
        self._done_stamp: int | None = None
        self._max_ticks = 0
        self._needs_object = "object" in required_inputs(self.task) and self.task not in ("maze", "reach")
        self._ee: dict[int, np.ndarray] = {}
        self._object: dict[int, np.ndarray] = {}
        self._ticks: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._refused: dict[str, str] = {}  # instruction -> why its reward params were refused
        bag = self.param("bag")
        self.bag = BagRecorder(bag) if bag else None
        self._subs: dict[str, object] = {}
        for spec in names.TOPICS:
            if spec.type.startswith("sensor_msgs/msg/Image") and not self.param("record_images"):
                continue
            msg_type = convert.message_class(spec.type)
            if self.bag is not None:
                self.bag.add_topic(spec.name, spec.type, spec.qos)
            self._subs[spec.name] = self.create_subscription(
                msg_type,
                spec.name,
                lambda raw, s=spec, t=msg_type: self._on_raw(s, t, raw),
                for_recorder(spec.qos),
                raw=True,
            )
        self.instruction_pub = self.create_publisher(String, names.INSTRUCTION, profile(names.RELIABLE))
        self.sim = SimClient(self, timeout=10.0, stop=stop)
        self.results: list[dict] = []

    # -- recording and live tracking (executor thread) ------------------------------------------
    def _on_raw(self, spec: names.TopicSpec, msg_type: type, raw: bytes) -> None:
        with self._lock:
            if self.bag is not None:
                self.bag.write(spec.name, time.time_ns(), raw)
            if spec.name == names.STATUS:
                self._statuses += convert.status_from_msg(deserialize_message(raw, DiagnosticArray))
                self._wake.notify_all()
            elif spec.name == names.REWARD_PARAMS:
                self._check_params(deserialize_message(raw, String).data)
            elif self._episode is not None and spec.name in (names.EE_POSE, names.OBJECT_POSE):
                p = convert.pose_from_msg(deserialize_message(raw, PoseStamped), check=False)
                if p.stamp_ns >= self._window_start:
                    halves = self._ee if spec.name == names.EE_POSE else self._object
                    halves[p.stamp_ns] = p.position
                    self._on_half(p.stamp_ns)
            elif self._episode is not None and spec.name == names.GRIPPER_CMD:
                m = deserialize_message(raw, JointState)
                s = convert.stamp_ns(m.header.stamp)
                ep = self._episode
                if (
                    s >= self._window_start
                    and len(m.position) == 4
                    and m.header.frame_id != names.WATCHDOG_FRAME
                    and s not in ep.command_stamps_ns
                ):
                    ep.add_command(s, np.array(m.position, dtype=float))

    def _check_params(self, text: str) -> None:
        """Refuse reward parameters made for another task (under the lock)."""
        p: object = None
        try:
            p = json.loads(text)
            check_reward_task(p, self.task)
        except ValueError as e:
            instruction = p.get("instruction", "") if isinstance(p, dict) else ""
            self._refused[str(instruction)] = f"reward params: {e}"
            self.status("bad_input", f"reward params: {e}", level=1, instruction=instruction)
            self._wake.notify_all()

    def _on_half(self, stamp: int) -> None:
        """A tick is complete when all its poses are in, in whatever order DDS delivered them.

        Nothing is dropped for arriving late, so the live metrics see exactly the ticks the
        bag holds; the episode ends at the earliest complete tick that reaches the goal.
        """
        ep = self._episode
        if ep is None or stamp in self._ticks or stamp not in self._ee:
            return
        if self._needs_object and stamp not in self._object:
            return
        ee = self._ee[stamp]
        achieved = self._object[stamp] if self._needs_object else ee
        self._ticks[stamp] = (ee, achieved)
        if float(np.linalg.norm(achieved - ep.goal)) <= ep.tolerance:
            self._done_stamp = stamp if self._done_stamp is None else min(self._done_stamp, stamp)
        elif self._done_stamp is None and len(self._ticks) >= self._max_ticks:
            self._done_stamp = max(self._ticks)
        if self._done_stamp is not None:
            self._wake.notify_all()

    # -- episode driver (main thread) ---------------------------------------------------------
    def _wait(self, pred, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        with self._lock:
            while True:
                if self.stop.is_set():
                    raise StopRequestedError
                got = pred()
                if got:
                    return got
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
                self._wake.wait(min(left, 0.05))

    def wait_for_graph(self, timeout: float = 60.0) -> None:
        """Until the language and planner nodes listen to instructions (publishing earlier loses
        them) and every per-tick topic the episode metrics read has a matched publisher here.

        Seeing a node in the graph is not being matched to it: under load, DDS can match the
        controller to sim_bridge well before to us, and a short episode would then be scored
        and recorded without its commands.
        """
        metric_topics = [names.EE_POSE, names.GRIPPER_CMD]  # status: our own events suffice
        if self._needs_object:
            metric_topics.append(names.OBJECT_POSE)
        deadline = time.monotonic() + timeout
        while True:
            listeners = {i.node_name for i in self.get_subscriptions_info_by_topic(names.INSTRUCTION)}
            missing = [
                f"{n} subscribing to {names.INSTRUCTION}"
                for n in ("language", "planner")
                if n not in listeners
            ]
            missing += [
                f"a publisher of {t}" for t in metric_topics if self._subs[t].get_publisher_count() == 0
            ]
            if not missing:
                return
            if self.stop.is_set():
                raise StopRequestedError
            if time.monotonic() > deadline:
                raise TimeoutError(f"after {timeout:g} s the graph still lacks {', '.join(missing)}")
            time.sleep(0.02)

    def run_episode(self, index: int) -> dict:
        self.sim.pause(True)
        self.sim.set_parameters({"seed": int(self.param("seed")) + index})
        ep = self.sim.reset()
        text = instruction_for(self.task, ep)
        with self._lock:
            seen = len(self._statuses)
        self.instruction_pub.publish(String(data=text))

        def answer():
            if text in self._refused:
                return data.Status(self.get_name(), "rejected", self._refused.pop(text))
            for s in self._statuses[seen:]:
                if s.values.get("instruction") == text and (
                    (s.node == "planner" and s.event == "goal")
                    or (s.node == "language" and s.event == "rejected")
                ):
                    return s
            return None

        ack = self._wait(answer, float(self.param("ack_timeout")), f"the planner to take {text!r}")
        if ack.event == "rejected":
            return {
                "episode": index,
                "seed": ep["seed"],
                "success": False,
                "ticks": 0,
                "rejected": ack.message,
                "time_to_success_s": None,
                "path_length_m": 0.0,
                "command_jerk_rms": None,
            }
        goal = np.array([float(v) for v in ack.values["goal"].split(",")])
        start = int(ep["stamp_ns"])
        with self._lock:
            self._episode = EpisodeData(goal=goal, tolerance=float(ack.values["tolerance"]))
            self._window_start, self._done_stamp = start, None
            self._max_ticks = int(self.param("max_ticks")) or max_ticks(self.task)
            self._ee, self._object, self._ticks = {}, {}, {}
        self.status(
            "episode_start",
            f"episode {index}: {text}",
            episode=index,
            seed=ep["seed"],
            start_ns=start,
            instruction=text,
            task=self.task,
            goal=ack.values["goal"],  # what the live metrics use, so the bag report needs no
            tolerance=ack.values["tolerance"],  # other topic to have arrived first
        )
        self.sim.pause(False)
        try:
            self._wait(
                lambda: self._done_stamp is not None, float(self.param("episode_timeout")), "the episode"
            )
        finally:
            self.sim.pause(True)
        time.sleep(SETTLE_S)  # halves of ticks already in flight still land (and may end it earlier)
        with self._lock:
            epd, end = self._episode, self._done_stamp
            for stamp in sorted(t for t in self._ticks if t <= end):
                epd.add_tick(stamp, *self._ticks[stamp])
            self._episode = None
        epd.keep_commands_before(end)  # the same window the bag report uses
        m = {"episode": index, "seed": ep["seed"], **episode_metrics(epd)}
        self.status(
            "episode_end",
            f"episode {index}: {'success' if m['success'] else 'failure'}",
            episode=index,
            start_ns=start,
            end_ns=end,
            success=m["success"],
        )
        return m

    def summary(self) -> dict:
        return {
            "task": self.task,
            **self.policy,
            **summarize(self.results),
            "bag": self.param("bag") or None,
            "episode_results": [round_episode(r) for r in self.results],
        }

    def close(self) -> None:
        with self._lock:
            if self.bag is not None:
                self.bag.set_custom_data("lgr2_summary", dumps(summarize(self.results)))
                self.bag.set_custom_data("lgr2_policy", dumps({"task": self.task, **self.policy}))
                self.bag.close()


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=sys.argv if args is None else args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = Evaluate(stop)
    node.serve()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    code = 0
    try:
        n = int(node.param("episodes"))
        if n > 0:
            node.wait_for_graph(float(node.param("graph_timeout")))
        for i in range(n):
            node.results.append(node.run_episode(i))
    except StopRequestedError:
        code = 130
    except (TimeoutError, RuntimeError, ValueError) as e:
        print(f"evaluate: {e}", file=sys.stderr)
        code = 1
    finally:
        summary = node.summary()
        summary["interrupted"] = code == 130
        time.sleep(0.1)
        node.close()
        path = node.param("summary") or (
            str(Path(node.param("bag")) / "summary.json") if node.param("bag") else ""
        )
        if path:
            Path(path).write_text(dumps(summary, indent=2) + "\n")
        print(dumps({k: v for k, v in summary.items() if k != "episode_results"}), flush=True)
        executor.shutdown(timeout_sec=2.0)
        spinner.join(timeout=2.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if code == 130 else code


if __name__ == "__main__":
    raise SystemExit(main())
