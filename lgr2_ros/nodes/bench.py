"""``lgr2 bench ros``: control ticks per second through the graph in lockstep (no cameras), and the
latency from a tick's state publication to the command answering it at 25 Hz realtime.

Both runs bring up sim_bridge, language, planner and controller (scripted policy) as processes,
send one instruction, and read the bridge's own ``stats`` on /lgr2/status: tick counts per
``stats_period`` (median over the windows) and the bridge-side latency percentiles (measured
where the command is received, with the wall time of the same tick's publication), pooled over
the steady-state windows. The realtime run is made twice: normal scheduling, and sim_bridge +
controller under SCHED_FIFO ``--rt-priority`` (how an arm driver and a control loop run; the
headline latency is that run's, the ``*_normal_sched`` keys the other). Last, the Gymnasium
adapter's env steps per second through a lockstep bridge against the same task in-process.

With ``--lifecycle`` sim_bridge and controller run as managed nodes (``lifecycle:=true``),
driven to active before each measurement: what the state machine costs a tick.

``--executor`` picks every node's executor (default: events).

The floor under the graph is measured in the same run: a bare rclpy PoseStamped ping-pong
between this process and an echo process (``pingpong_ms_p50`` / ``_p99``, round trip, normal
scheduling, at the control rate, rclpy's default executor at both ends), and the graph's figures
as multiples of it (``*_over_pingpong``); ``pingpong_events_ms_*``: the same with the
EventsExecutor at both ends.
"""

from __future__ import annotations

import argparse
import itertools
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import String

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_topic
from lgr2_ros.argtypes import at_least
from lgr2_ros.graph.defaults import EXECUTORS, GraphChoices, graph_params
from lgr2_ros.graph.episodes import instruction_for
from lgr2_ros.graph.supervisor import Graph
from lgr2_ros.nodes._common import make_executor, spin_until
from lgr2_ros.nodes._matched import matched_peers
from lgr2_ros.nodes.lifecycle import Driver
from lgr2_ros.rl.core.records import dumps
from lgr2_ros.world import workspace as ws

PING, PONG = "/lgr2_bench/ping", "/lgr2_bench/pong"
# stats windows a measurement needs: the first two are start-up, then at least two to measure
MIN_WINDOWS = 4
WINDOWS_GRACE_S = 60.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=at_least(1, float), default=12.0, help="measuring time per mode")
    parser.add_argument(
        "--task", default="pick_place", choices=["pick_place", "maze", "bin"], help="the task the graph runs"
    )
    parser.add_argument(
        "--rt-priority",
        type=at_least(0),
        default=20,
        help="SCHED_FIFO priority of sim_bridge and controller in the realtime run (0: off)",
    )
    parser.add_argument(
        "--lifecycle",
        action="store_true",
        help="sim_bridge and controller as managed (lifecycle) nodes, activated before measuring",
    )
    parser.add_argument(
        "--executor",
        default=GraphChoices.executor,
        choices=EXECUTORS,
        help="the graph's executor (every node's ``executor`` parameter)",
    )


def _measure(
    mode: str, seconds: float, log_dir: Path, choices: GraphChoices, rt_priority: int = 0
) -> list[dict[str, str]]:
    graph = Graph(log_dir / f"{mode}_{rt_priority}")
    nodes = graph_params(replace(choices, mode=mode, rt_priority=rt_priority))
    nodes["sim_bridge"]["stats_period"] = 1.0
    for node, params in nodes.items():
        graph.start(node, params)
    node = rclpy.create_node(f"bench_{os.getpid()}")
    stats: list[dict[str, str]] = []
    lock = threading.Lock()

    def on_status(m: DiagnosticArray) -> None:
        for s in convert.status_from_msg(m):
            if s.node == "sim_bridge" and s.event == "stats":
                with lock:
                    stats.append(s.values)

    episode: list[str] = []  # the bridge's latched episode: the instruction names its goal
    node.create_subscription(
        String, names.EPISODE, lambda m: episode.append(m.data), for_topic(names.EPISODE)
    )
    status = node.create_subscription(DiagnosticArray, names.STATUS, on_status, for_topic(names.STATUS))
    pub = node.create_publisher(String, names.INSTRUCTION, for_topic(names.INSTRUCTION))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    spin = threading.Thread(target=ex.spin, daemon=True)
    spin.start()
    try:
        if choices.lifecycle:
            Driver(node, 60.0).activate([n for n in ("sim_bridge", "controller") if n in nodes])
        deadline = time.monotonic() + 60
        while not (
            {"language", "planner"} <= (matched_peers(node, pub) or set())
            and "sim_bridge" in (matched_peers(node, status) or set())
            and episode
        ):
            if time.monotonic() > deadline or graph.failed():
                raise RuntimeError(f"the graph did not come up: {graph.failed()}")
            time.sleep(0.05)
        pub.publish(String(data=instruction_for(choices.task, data.load_json("episode", episode[-1]))))
        with lock:
            first = len(stats)
        _wait_for_windows(stats, first, lock, seconds, graph, mode)
        if rt_priority > 0:
            normal = [n for n in ("sim_bridge", "controller") if not _is_fifo(graph.procs[n].pid)]
            if normal:
                raise RuntimeError(f"{normal} did not get SCHED_FIFO (see their logs): use --rt-priority 0")
        with lock:
            return stats[first:]
    finally:
        ex.shutdown(timeout_sec=2.0)
        spin.join(timeout=2.0)
        node.destroy_node()
        graph.stop()


def _wait_for_windows(
    stats: list[dict[str, str]], first: int, lock: threading.Lock, seconds: float, graph: Graph, mode: str
) -> None:
    """``seconds``, and on until MIN_WINDOWS stats windows came with the graph ticking through
    them (a loaded machine is slow to start it), at most WINDOWS_GRACE_S more."""
    end = time.monotonic() + seconds
    deadline = end + WINDOWS_GRACE_S
    while True:
        with lock:
            got = stats[first:]
        ticking = len(got) >= MIN_WINDOWS and int(got[-1]["ticks"]) > int(got[0]["ticks"])
        if time.monotonic() >= end and ticking:
            return
        if time.monotonic() > deadline or graph.failed():
            ticks = int(got[-1]["ticks"]) - int(got[0]["ticks"]) if got else 0
            raise RuntimeError(
                f"the {mode} graph did not tick through {MIN_WINDOWS} stats windows in "
                f"{seconds + WINDOWS_GRACE_S:g} s ({len(got)} came, {ticks} ticks in them; "
                f"failed: {graph.failed() or 'none'})"
            )
        time.sleep(0.05)


def _adapter_steps_per_s(seconds: float, task: str, log_dir: Path, executor: str) -> tuple[float, float]:
    """Random-action env steps per second through RosGraphEnv (lockstep bridge) and in-process."""
    import lgr2_ros.envs as lgr2_envs
    from lgr2_ros.nodes.gym_env import RosGraphEnv

    def rate(env) -> float:
        rng = np.random.default_rng(0)
        env.reset(seed=0)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            env.step(rng.uniform(-1, 1, 4))
            n += 1
            if n % 50 == 0:
                env.reset()
        return n / (time.perf_counter() - t0)

    local = lgr2_envs.make(task, width=16, height=16).unwrapped
    in_process = rate(local)
    local.close()
    graph = Graph(log_dir / "adapter")
    graph.start("sim_bridge", {"task": task, "mode": "lockstep", "executor": executor})
    env = RosGraphEnv(task, timeout=60.0)
    try:
        through = rate(env)
    finally:
        env.close()
        graph.stop()
    return through, in_process


def echo_main(executor: str) -> None:
    """The other end of the ping-pong: every PoseStamped on PING back on PONG, until SIGINT."""
    rclpy.init()
    node = rclpy.create_node(f"bench_echo_{os.getpid()}", start_parameter_services=False)
    qos = for_topic(names.EE_POSE)
    pub = node.create_publisher(PoseStamped, PONG, qos)
    node.create_subscription(PoseStamped, PING, pub.publish, qos)
    ex = make_executor(executor, node.context)
    ex.add_node(node)
    try:
        spin_until(ex, node.context)
    except KeyboardInterrupt:
        pass
    finally:
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()


def _pingpong(seconds: float, executor: str, key: str = "pingpong") -> dict[str, float | int]:
    """Round trips of a PoseStamped (the state messages' type and QoS) to an echo process, ms,
    both ends on ``executor``; ``key``: the figures' prefix."""
    echo = subprocess.Popen(
        [sys.executable, "-c", f"from lgr2_ros.nodes.bench import echo_main; echo_main({executor!r})"],
        start_new_session=True,
    )
    node = rclpy.create_node(f"bench_ping_{os.getpid()}", start_parameter_services=False)
    qos = for_topic(names.EE_POSE)
    got = threading.Event()
    arrived: list[float] = []

    def on_pong(_: PoseStamped) -> None:
        arrived.append(time.perf_counter())
        got.set()

    node.create_subscription(PoseStamped, PONG, on_pong, qos)
    pub = node.create_publisher(PoseStamped, PING, qos)
    ex = make_executor(executor, node.context)
    ex.add_node(node)
    stop = threading.Event()
    spin = threading.Thread(target=spin_until, args=(ex, node.context, stop.is_set), daemon=True)
    spin.start()
    rtt: list[float] = []
    try:
        deadline = time.monotonic() + 60
        while not (pub.get_subscription_count() and node.count_publishers(PONG)):
            if time.monotonic() > deadline or echo.poll() is not None:
                raise RuntimeError("the ping-pong echo process did not come up")
            time.sleep(0.05)
        msg = PoseStamped()
        msg.header.frame_id = "world"
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            got.clear()
            t0 = time.perf_counter()
            pub.publish(msg)
            if got.wait(1.0):
                rtt.append((arrived[-1] - t0) * 1e3)
            time.sleep(ws.CONTROL_DT)
    finally:
        stop.set()
        spin.join(timeout=2.0)
        ex.shutdown(timeout_sec=2.0)
        node.destroy_node()
        echo.send_signal(2)
        try:
            echo.wait(timeout=5)
        except subprocess.TimeoutExpired:
            echo.kill()
            echo.wait()
    lat = np.array(rtt[5:])  # the first round trips include discovery and warm-up
    if not lat.size:
        return {f"{key}_samples": 0}
    return {
        f"{key}_ms_p50": round(float(np.percentile(lat, 50)), 3),
        f"{key}_ms_p99": round(float(np.percentile(lat, 99)), 3),
        f"{key}_samples": int(lat.size),
    }


def _over(a: object, b: object) -> float | None:
    return round(float(a) / float(b), 2) if isinstance(a, float) and isinstance(b, float) and b > 0 else None


def _is_fifo(pid: int) -> bool:
    return os.sched_getscheduler(pid) == os.SCHED_FIFO


def _latency(windows: list[dict[str, str]]) -> dict[str, float | int | None]:
    """Percentiles over the steady state: the windows after the first two (start-up, first
    subgoal, first policy call), pooled sample by sample."""
    lat = np.array([float(x) for w in windows[2:] for x in w.get("latency_ms_window", "").split(",") if x])
    if not lat.size:
        return {"latency_samples": 0}
    out: dict[str, float | int | None] = {
        f"latency_ms_p{q}": round(float(np.percentile(lat, q)), 3) for q in (50, 90, 99)
    }
    out["latency_ms_max"] = round(float(lat.max()), 3)
    out["latency_samples"] = int(lat.size)
    return out


def run(args: argparse.Namespace) -> int:
    if args.rt_priority > 99:
        raise SystemExit(f"lgr2 bench ros: --rt-priority must be 0-99, got {args.rt_priority}")
    rclpy.init()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            c = GraphChoices(task=args.task, lifecycle=args.lifecycle, executor=args.executor)
            lock = _measure("lockstep", args.seconds, Path(tmp), c)
            real = _measure("realtime", args.seconds, Path(tmp), c)
            rt = args.rt_priority
            real_rt = _measure("realtime", args.seconds, Path(tmp), c, rt) if rt > 0 else []
            through, in_process = _adapter_steps_per_s(args.seconds / 2, args.task, Path(tmp), args.executor)
            floor = _pingpong(max(4.0, args.seconds), "single_threaded")
            floor_events = _pingpong(max(4.0, args.seconds), "events", "pingpong_events")
    except (RuntimeError, TimeoutError) as e:  # the graph did not come up, no SCHED_FIFO, ...
        raise SystemExit(f"lgr2 bench ros: {e}") from None
    finally:
        rclpy.try_shutdown()
    rates = [
        (int(b["ticks"]) - int(a["ticks"])) / (float(b["wall_s"]) - float(a["wall_s"]))
        for a, b in itertools.pairwise(lock)
    ][1:]  # the first window includes the start
    tps = float(np.median(rates)) if rates else 0.0
    headline = _latency(real_rt or real)
    normal = _latency(real)
    ping50, ping99 = floor.get("pingpong_ms_p50"), floor.get("pingpong_ms_p99")
    ratios = {
        "latency_p50_over_pingpong": _over(headline.get("latency_ms_p50"), ping50),
        "latency_p99_over_pingpong": _over(headline.get("latency_ms_p99"), ping99),
        **(
            {
                "latency_p50_over_pingpong_normal_sched": _over(normal.get("latency_ms_p50"), ping50),
                "latency_p99_over_pingpong_normal_sched": _over(normal.get("latency_ms_p99"), ping99),
            }
            if real_rt
            else {}
        ),
        # a lockstep tick is at least one round trip (state out, command back)
        "lockstep_tick_over_pingpong_p50": _over(1e3 / tps, ping50) if tps > 0 else None,
    }
    out = {
        "task": args.task,
        "lifecycle": args.lifecycle,
        "executor": args.executor,
        "lockstep_ticks_per_s": round(tps, 1),
        "lockstep_realtime_factor": round(tps * ws.CONTROL_DT, 2),
        "lockstep_windows": len(rates),
        **headline,
        "latency_rt_priority": args.rt_priority if real_rt else 0,
        **({f"{k}_normal_sched": v for k, v in normal.items()} if real_rt else {}),
        **floor,
        **floor_events,
        **ratios,
        "realtime_rate_hz": 1.0 / ws.CONTROL_DT,
        "gym_through_ros_steps_per_s": round(through, 1),
        "gym_in_process_steps_per_s": round(in_process, 1),
        "loadavg_1min": round(os.getloadavg()[0], 2),
        "cpus": os.cpu_count(),
    }
    print(dumps(out))
    return 0
