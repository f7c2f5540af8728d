"""``lgr2 bringup --task TASK``: the graph as processes, without ros2 launch.

Starts sim_bridge, language, planner and controller (and perception with --perception)
with ``--ros-args -p`` parameters, each in its own process group; Ctrl-C (or SIGTERM)
sends SIGINT to every child, waits, and kills what is still alive after ``--grace`` s.
With ``--evaluate N --bag DIR`` it also runs the evaluate node, prints its one-line JSON
summary (with ``success_rate``), draws DIR/report.png (``lgr2 bag-report``) and shuts the
graph down when the episodes are done.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from lgr2_ros.graph.supervisor import Graph


def graph_params(args: argparse.Namespace) -> dict[str, dict[str, object]]:
    """Parameters of each node for a bringup (shared by the launch file's documentation)."""
    lockstep = args.mode == "lockstep"
    sim_time = {"use_sim_time": True}
    nodes: dict[str, dict[str, object]] = {
        "sim_bridge": {
            "task": args.task,
            "seed": args.seed,
            "mode": args.mode,
            "camera_rate_hz": float(args.camera_rate),
            "width": args.width,
            "height": args.height,
            "start_paused": args.evaluate > 0,
            "rt_priority": args.rt_priority,
        },
        "language": {"task": args.task, "backend": args.backend},
        "planner": {"task": args.task, "policy": args.policy, "poses": args.poses, **sim_time},
        "controller": {
            "task": args.task,
            "policy": args.policy,
            "poses": args.poses,
            "watchdog_timeout": 0.0 if lockstep else args.watchdog_timeout,
            "subgoal_sync": "stamp" if lockstep else "latest",
            "rt_priority": args.rt_priority,
            **sim_time,
        },
    }
    if args.perception:
        nodes["perception"] = {"task": args.task, **sim_time}
    return nodes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", required=True, choices=["maze", "pick_place", "bin"])
    parser.add_argument("--mode", default="realtime", choices=["realtime", "lockstep"])
    parser.add_argument("--policy", default="expert", help="'expert' or an exported policy folder")
    parser.add_argument("--backend", default="rules", help="language backend (rules, openai, llama_cpp)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--poses", default="ground_truth", choices=["ground_truth", "perceived"])
    parser.add_argument("--perception", action="store_true", help="start the perception node (needs cameras)")
    parser.add_argument("--camera-rate", type=float, default=0.0, help="camera Hz (0: no images)")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--watchdog-timeout", type=float, default=0.1)
    parser.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="SCHED_FIFO priority of sim_bridge and controller (0: normal scheduling; needs CAP_SYS_NICE)",
    )
    parser.add_argument("--evaluate", type=int, default=0, metavar="N", help="run N episodes, then shut down")
    parser.add_argument("--bag", default="", help="with --evaluate: the bag directory to record")
    parser.add_argument("--log-dir", default=None, help="one log file per node (default: stderr)")
    parser.add_argument("--grace", type=float, default=5.0, help="seconds between SIGINT and SIGKILL")


def run(args: argparse.Namespace) -> int:
    if args.perception and args.camera_rate <= 0:
        args.camera_rate = 5.0
    if args.bag and Path(args.bag).exists():
        print(f"lgr2 bringup: {args.bag} exists; the bag writer never overwrites", file=sys.stderr)
        return 2
    graph = Graph(Path(args.log_dir) if args.log_dir else None)
    stopping = {"flag": False}

    def on_signal(*_: object) -> None:
        stopping["flag"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = 0
    try:
        for node, params in graph_params(args).items():
            graph.start(node, params)
        if args.evaluate > 0:
            ev = graph.start(
                "evaluate",
                {
                    "task": args.task,
                    "episodes": args.evaluate,
                    "seed": args.seed,
                    "bag": args.bag,
                    "use_sim_time": True,
                },
                stdout=subprocess.PIPE,
            )
            while ev.poll() is None and not stopping["flag"] and not graph.failed():
                time.sleep(0.1)
            if ev.poll() is None:
                ev.send_signal(signal.SIGINT)
            out, _ = ev.communicate(timeout=30)
            lines = [ln for ln in out.decode().splitlines() if ln.startswith("{")]
            if lines:
                print(lines[-1], flush=True)
                code = 0 if json.loads(lines[-1]).get("episodes", 0) > 0 else 1
                if args.bag and Path(args.bag, "metadata.yaml").is_file():
                    from lgr2_ros.bagio.report import plot, read_bag

                    png = plot(read_bag(args.bag), Path(args.bag) / "report.png")
                    print(f"lgr2 bringup: top view of the episodes in {png}", file=sys.stderr)
            else:
                code = 1
        else:
            print(
                f"lgr2 bringup: {', '.join(graph.procs)} running (pid {os.getpid()}); Ctrl-C stops",
                file=sys.stderr,
                flush=True,
            )
            while not stopping["flag"] and not graph.failed():
                time.sleep(0.2)
        failed = graph.failed()
        if failed:
            print(f"lgr2 bringup: {'; '.join(failed)}", file=sys.stderr)
            code = code or 1
    finally:
        codes = graph.stop(args.grace)
    unclean = {n: c for n, c in codes.items() if c not in (0, None)}
    if unclean:
        print(f"lgr2 bringup: unclean exits {unclean}", file=sys.stderr)
    return code
