"""``lgr2 bringup --task TASK``: the graph as processes, without ros2 launch.

Starts sim_bridge, language, planner and controller (and perception with --perception)
with ``--ros-args -p`` parameters, each in its own process group; Ctrl-C (or SIGTERM)
sends SIGINT to every child, waits, and kills what is still alive after ``--grace`` s.
With ``--evaluate N --bag DIR`` it also runs the evaluate node, prints its one-line JSON
summary (with ``success_rate``), draws DIR/report.png (``lgr2 bag-report``) and shuts the
graph down when the episodes are done. The option defaults and the nodes' parameters come
from lgr2_ros.graph.defaults, as launch/lgr2.launch.py's do.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import fields
from pathlib import Path

from lgr2_ros.graph.defaults import MODES, PERCEPTION_CAMERA_RATE_HZ, POSES, TASKS, GraphChoices, graph_params
from lgr2_ros.graph.supervisor import Graph


def choices(args: argparse.Namespace) -> GraphChoices:
    """The graph-level choices of a bringup (its options are named after them)."""
    given = {f.name: getattr(args, f.name) for f in fields(GraphChoices) if hasattr(args, f.name)}
    return GraphChoices(**given)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = GraphChoices()
    parser.add_argument("--task", required=True, choices=TASKS)
    parser.add_argument("--mode", default=d.mode, choices=MODES)
    parser.add_argument("--policy", default=d.policy, help="'expert' or an exported policy folder")
    parser.add_argument("--backend", default=d.backend, help="language backend (rules, openai, llama_cpp)")
    parser.add_argument("--seed", type=int, default=d.seed)
    parser.add_argument("--poses", default=d.poses, choices=POSES)
    parser.add_argument("--perception", action="store_true", help="start the perception node (needs cameras)")
    parser.add_argument(
        "--camera-rate",
        dest="camera_rate_hz",
        type=float,
        default=d.camera_rate_hz,
        help=f"camera Hz (0: no images; {PERCEPTION_CAMERA_RATE_HZ:g} with --perception)",
    )
    parser.add_argument("--width", type=int, default=d.width)
    parser.add_argument("--height", type=int, default=d.height)
    parser.add_argument("--watchdog-timeout", type=float, default=d.watchdog_timeout, help="realtime only")
    parser.add_argument(
        "--rt-priority",
        type=int,
        default=d.rt_priority,
        help="SCHED_FIFO priority of sim_bridge and controller (0: normal scheduling; needs CAP_SYS_NICE)",
    )
    parser.add_argument(
        "--evaluate", type=int, default=d.evaluate, metavar="N", help="run N episodes, then shut down"
    )
    parser.add_argument("--bag", default=d.bag, help="with --evaluate: the bag directory to record")
    parser.add_argument("--log-dir", default=None, help="one log file per node (default: stderr)")
    parser.add_argument("--grace", type=float, default=5.0, help="seconds between SIGINT and SIGKILL")


def run(args: argparse.Namespace) -> int:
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
        nodes = graph_params(choices(args))
        evaluate = nodes.pop("evaluate", None)
        for node, params in nodes.items():
            graph.start(node, params)
        if evaluate is not None:
            ev = graph.start("evaluate", evaluate, stdout=subprocess.PIPE)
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
