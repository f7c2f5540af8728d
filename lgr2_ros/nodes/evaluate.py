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

A node's death (``fault_log``: the supervisor's one JSON line per death, restart and respawn;
``lgr2 bringup`` writes them to this node's stdin) ends the episode in progress as faulted: the
bridge is paused (unless it is the one that died: a respawned bridge starts paused), a
``fault`` status names the node, the episode and its last tick, the episode's ``episode_end``
and its result carry ``fault``, and the next episode starts once every dead node is back
(respawned and heard on /diagnostics). The summary lists the deaths (``faults``) and leaves
faulted episodes out of its counts and means (``faulted`` counts them).
"""

from __future__ import annotations

import json
import math
import os
import signal
import stat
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
from lgr2_ros.bagio.metrics import (
    JERK_KEY,
    EpisodeData,
    episode_metrics,
    fault_from_values,
    round_episode,
    summarize,
)
from lgr2_ros.bagio.recorder import BagRecorder
from lgr2_ros.graph.episodes import instruction_for, max_ticks
from lgr2_ros.graph.state import KITCHEN_GOAL_INDEX, required_inputs
from lgr2_ros.nodes._common import Lgr2Node
from lgr2_ros.nodes._matched import matched_peers
from lgr2_ros.nodes._sim_client import SimClient, StopRequestedError
from lgr2_ros.rl.core.records import dumps, policy_identity
from lgr2_ros.rl.core.reward_task import check_reward_task
from lgr2_ros.world.tasks import spec as task_spec

# After pausing the bridge, how long to let messages already sent arrive before scoring.
SETTLE_S = 0.1


class NodeFaultError(Exception):
    """A node of the graph died: the episode in progress ends as faulted."""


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
        self.spec = task_spec(self.task)
        # the per-tick topic of the achieved goal: the block's pose, the kitchen's device joints,
        # or none (maze, reach: the gripper's own position)
        block = "object" in required_inputs(self.task) and self.task not in ("maze", "reach")
        self._achieved_topic = (
            names.KITCHEN_DEVICES if self.task == "kitchen" else names.OBJECT_POSE if block else None
        )
        self._needs_object = self._achieved_topic is not None
        self._ee: dict[int, np.ndarray] = {}
        self._object: dict[int, np.ndarray] = {}
        self._ticks: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._refused: dict[str, str] = {}  # instruction -> why its reward params were refused
        self._faults: list[dict] = []  # every death the supervisor reported, in order
        self._unhandled: list[dict] = []  # deaths the episode driver has not answered yet
        self._down: dict[str, float] = {}  # dead node -> monotonic time of its respawn (inf: not yet)
        self._heard: dict[str, float] = {}  # node -> its last /diagnostics (while a node is down)
        self._current: int | None = None  # the episode being run, from its reset to its end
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
            elif spec.name == names.DIAGNOSTICS and self._down:
                now = time.monotonic()
                for st in deserialize_message(raw, DiagnosticArray).status:
                    self._heard[st.hardware_id] = now
                self._wake.notify_all()
            elif self._episode is not None and spec.name in (names.EE_POSE, names.OBJECT_POSE):
                p = convert.pose_from_msg(deserialize_message(raw, PoseStamped), check=False)
                if p.stamp_ns >= self._window_start:
                    halves = self._ee if spec.name == names.EE_POSE else self._object
                    halves[p.stamp_ns] = p.position
                    self._on_half(p.stamp_ns)
            elif self._episode is not None and spec.name == self._achieved_topic == names.KITCHEN_DEVICES:
                self._on_devices(deserialize_message(raw, JointState))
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

    def _on_devices(self, m: JointState) -> None:
        """The kitchen's achieved goal of a tick: its goal joints' readings (under the lock)."""
        try:
            j = convert.joints_from_msg(m, names.KITCHEN_DEVICE_JOINTS, check=False)
        except ValueError:
            return  # the planner and controller report a malformed state
        if j.stamp_ns >= self._window_start:
            self._object[j.stamp_ns] = j.position[KITCHEN_GOAL_INDEX]
            self._on_half(j.stamp_ns)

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
        if float(ep.error(achieved)) <= ep.tolerance:
            self._done_stamp = stamp if self._done_stamp is None else min(self._done_stamp, stamp)
        elif self._done_stamp is None and len(self._ticks) >= self._max_ticks:
            self._done_stamp = max(self._ticks)
        if self._done_stamp is not None:
            self._wake.notify_all()

    # -- node deaths (the fault log's thread) -------------------------------------------------
    def follow_faults(self) -> None:
        """Read ``fault_log`` on a thread of its own, each line as it is written (no-op if empty)."""
        path = self.param("fault_log")
        if not path:
            return
        try:
            log = open(path, encoding="utf-8")  # noqa: SIM115 - the reading thread closes it
        except OSError as e:
            raise ValueError(f"fault_log {path}: {e.strerror}") from None
        threading.Thread(target=self._follow, args=(log,), name="fault_log", daemon=True).start()

    def _follow(self, log) -> None:
        pipe = stat.S_ISFIFO(os.fstat(log.fileno()).st_mode)
        part = ""
        with log:
            while True:
                line = log.readline()
                if not line:
                    if pipe:  # the supervisor closed it
                        return
                    time.sleep(0.05)  # a file: wait for the next line
                    continue
                part += line
                if part.endswith("\n"):
                    self._on_fault_record(part)
                    part = ""

    def _on_fault_record(self, text: str) -> None:
        """A node died (charged to the episode being run), was stopped to restart with one that
        died, or was started again."""
        try:
            rec = json.loads(text)
            event, node = rec["event"], str(rec["node"])
            if event not in ("died", "restarted", "respawned"):
                raise ValueError(f"unknown event {event!r}")
            numbers = {k: int(rec[k]) for k in (("returncode", "time_ns") if event == "died" else ())}
        except (ValueError, KeyError, TypeError) as e:
            self.status("bad_input", f"fault log: {e}", level=1)
            return
        with self._lock:
            self._wake.notify_all()
            if event == "respawned":
                if node in self._down:
                    self._down[node] = time.monotonic()
                return
            if event == "restarted":  # stopped along with a dead node: down, but no fault
                self._down[node] = math.inf
                return
            episode = self._current
            values = {
                "node": node,
                "reason": str(rec.get("reason", "")),
                **numbers,
                "episode": "" if episode is None else episode,
                "stamp_ns": max(self._ee, default="") if self._episode is not None else "",
            }
            fault = fault_from_values({k: str(v) for k, v in values.items()})
            self._faults.append(fault)
            self._unhandled.append(fault)
            self._down[node] = math.inf
        if not self.stop.is_set():  # a crash loop's last death comes with the SIGINT
            during = "between episodes" if episode is None else f"during episode {episode}"
            self.status("fault", f"{node} {fault['reason']} {during}", level=2, **values)

    def recover(self) -> None:
        """Until every node that died is back: started again and heard on /diagnostics since."""
        with self._lock:
            self._unhandled.clear()  # what died by now is answered by this wait
            nodes = sorted(self._down)
        if not nodes:
            return
        t0 = time.monotonic()

        def back() -> bool:
            return all(self._heard.get(n, -math.inf) > since for n, since in self._down.items())

        what = f"{', '.join(nodes)} to be respawned and report on {names.DIAGNOSTICS}"
        self._wait(back, float(self.param("graph_timeout")), what, faults=False)
        with self._lock:
            nodes = sorted(self._down)
            self._down, self._heard, self._unhandled = {}, {}, []
        self.status(
            "recovered", f"{', '.join(nodes)} back after {time.monotonic() - t0:.1f} s", nodes=",".join(nodes)
        )

    # -- episode driver (main thread) ---------------------------------------------------------
    def _wait(self, pred, timeout: float, what: str, faults: bool = True):
        deadline = time.monotonic() + timeout
        with self._lock:
            while True:
                if self.stop.is_set():
                    raise StopRequestedError
                if faults and self._unhandled:
                    raise NodeFaultError
                got = pred()
                if got:
                    return got
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
                self._wake.wait(min(left, 0.05))

    def wait_for_graph(self, timeout: float = 60.0) -> None:
        """Until the language and planner nodes listen to instructions, matched to our publisher
        (publishing earlier loses them), and every per-tick topic the episode metrics read has a
        matched publisher here.

        Seeing a node in the graph is not being matched to it: under load, DDS can match the
        controller to sim_bridge well before to us, and a short episode would then be scored
        and recorded without its commands.
        """
        metric_topics = [names.EE_POSE, names.GRIPPER_CMD]  # status: our own events suffice
        if self._needs_object:
            metric_topics.append(self._achieved_topic)
        deadline = time.monotonic() + timeout
        while True:
            listeners = matched_peers(self, self.instruction_pub) or set()
            missing = [
                f"{n} subscribing to {names.INSTRUCTION} (and matched to us)"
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
        """Episode ``index``; a node's death during it ends it as faulted once the graph is whole."""
        self.recover()  # a node that died between episodes is back first
        with self._lock:
            self._current = index
        info: dict = {}
        try:
            return self._run_episode(index, info)
        except (NodeFaultError, TimeoutError):
            with self._lock:
                faulted = bool(self._unhandled)
            if not faulted:  # a timeout of its own: the evaluation fails
                raise
            return self._faulted(index, info)
        finally:
            with self._lock:
                self._current = None

    def _faulted(self, index: int, info: dict) -> dict:
        with self._lock:
            dead = sorted({f["node"] for f in self._unhandled})
            self._episode = None
            ticks, last = len(self._ticks), max(self._ticks, default=None)
        if "sim_bridge" not in dead:  # hold the arm still until the graph is whole again
            self.sim.pause(True)
        nodes = ",".join(dead)
        if "start" in info:
            self.status(
                "episode_end",
                f"episode {index}: faulted ({nodes} died)",
                episode=index,
                start_ns=info["start"],
                end_ns=info["start"] if last is None else last,
                success=False,
                fault=nodes,
            )
        self.recover()
        return {
            "episode": index,
            "seed": info.get("seed"),
            "success": False,
            "ticks": ticks,
            "fault": nodes,
            "time_to_success_s": None,
            "path_length_m": None,
            JERK_KEY: None,
        }

    def _run_episode(self, index: int, info: dict) -> dict:
        """The episode itself; ``info`` gets its seed and start stamp as they become known."""
        self.sim.pause(True)
        ep = self.sim.reset(int(self.param("seed")) + index)
        info["seed"] = ep["seed"]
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
            self._episode = EpisodeData(
                goal=goal, tolerance=float(ack.values["tolerance"]), groups=self.spec.groups
            )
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
        info["start"] = start
        self.sim.pause(False)
        faulted = False
        try:
            self._wait(
                lambda: self._done_stamp is not None, float(self.param("episode_timeout")), "the episode"
            )
        except NodeFaultError:
            faulted = True  # _faulted pauses, if the bridge is alive to hear it
            raise
        finally:
            if not faulted:
                self.sim.pause(True)
        time.sleep(SETTLE_S)  # halves of ticks already in flight still land (and may end it earlier)
        with self._lock:
            epd, end = self._episode, self._done_stamp
            for stamp in sorted(t for t in self._ticks if t <= end):
                epd.add_tick(stamp, *self._ticks[stamp])
            self._episode = None
        epd.keep_commands_before(end)  # the same window the bag report uses
        metrics = episode_metrics(epd, self.spec.control_dt, self.spec.action_scale)
        m = {"episode": index, "seed": ep["seed"], **metrics}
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
            "faults": list(self._faults),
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
        node.follow_faults()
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
        time.sleep(0.1)  # messages in flight land in the bag, a death told with the SIGINT in the summary
        summary = node.summary()
        summary["interrupted"] = code == 130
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
