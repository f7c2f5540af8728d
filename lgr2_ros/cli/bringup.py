"""``lgr2 bringup --task TASK``: the graph as processes, without ros2 launch.

Starts sim_bridge, language, planner and controller (and perception with --perception)
with ``--ros-args -p`` parameters, each in its own process group; Ctrl-C (or SIGTERM)
sends SIGINT to every child, waits, and kills what is still alive after ``--grace`` s.
With ``--evaluate N --bag DIR`` it also runs the evaluate node, prints its one-line JSON
summary (with ``success_rate``), draws DIR/report.png (``lgr2 bag-report``) and shuts the
graph down when the episodes are done. The option defaults and the nodes' parameters come
from lgr2_ros.graph.defaults, as launch/lgr2.launch.py's do. Each node's parameters start
from the parameter files (``--params-file FILE``, repeatable, a later one winning; default
the shipped config/lgr2.yaml and config/<task>.yaml, as the launch file reads them); the
options' values override them.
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

from lgr2_ros.argtypes import at_least
from lgr2_ros.graph import params_files
from lgr2_ros.graph.defaults import MODES, PERCEPTION_CAMERA_RATE_HZ, POSES, TASKS, GraphChoices, graph_params
from lgr2_ros.graph.supervisor import Graph


def choices(args: argparse.Namespace) -> GraphChoices:
    """The graph-level choices of a bringup (its options are named after them)."""
    given = {f.name: getattr(args, f.name) for f in fields(GraphChoices) if hasattr(args, f.name)}
    return GraphChoices(**given)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = GraphChoices()
    parser.add_argument("--task", required=True, choices=TASKS, help="the task the graph runs")
    parser.add_argument(
        "--mode",
        default=d.mode,
        choices=MODES,
        help="realtime: the simulator runs at the control rate; lockstep: it waits for each command",
    )
    parser.add_argument(
        "--policy",
        default=d.policy,
        help="'expert': the scripted expert (the default), or an exported policy folder for --task, "
        "e.g. policies/pick_place/lgr2",
    )
    parser.add_argument("--backend", default=d.backend, help="language backend (rules, openai, llama_cpp)")
    parser.add_argument(
        "--seed",
        type=at_least(0),
        default=d.seed,
        help="the simulator's seed (episode i of --evaluate: seed + i)",
    )
    parser.add_argument(
        "--poses",
        default=d.poses,
        choices=POSES,
        help="where planner and controller get the object poses: the simulator, or the perception node",
    )
    parser.add_argument("--perception", action="store_true", help="start the perception node (needs cameras)")
    parser.add_argument(
        "--camera-rate",
        dest="camera_rate_hz",
        type=at_least(0, float),
        default=d.camera_rate_hz,
        help=f"camera Hz (0: no images; {PERCEPTION_CAMERA_RATE_HZ:g} with --perception)",
    )
    parser.add_argument("--width", type=at_least(1), default=d.width, help="camera image width in pixels")
    parser.add_argument("--height", type=at_least(1), default=d.height, help="camera image height in pixels")
    parser.add_argument(
        "--watchdog-timeout",
        type=at_least(0, float),
        default=d.watchdog_timeout,
        help="realtime only: seconds without a fresh state or subgoal before the controller sends zero "
        "motion (0: no watchdog)",
    )
    parser.add_argument(
        "--rt-priority",
        type=at_least(0),
        default=d.rt_priority,
        help="SCHED_FIFO priority (1-99) of sim_bridge and controller (0: normal scheduling; needs "
        "CAP_SYS_NICE)",
    )
    parser.add_argument(
        "--evaluate",
        type=at_least(0),
        default=d.evaluate,
        metavar="N",
        help="run N episodes, then shut down (0: run until Ctrl-C)",
    )
    parser.add_argument(
        "--bag", default=d.bag, help="with --evaluate: the bag directory to record (default: no bag)"
    )
    parser.add_argument(
        "--params-file",
        dest="params_files",
        action="append",
        default=None,
        metavar="FILE",
        help="a ros2 parameter file (<node>: ros__parameters: ...) for the nodes; repeatable, a later "
        "one wins; the options override it (default: the shipped config/lgr2.yaml and config/TASK.yaml)",
    )
    parser.add_argument("--log-dir", default=None, help="one log file per node (default: stderr)")
    parser.add_argument(
        "--grace", type=at_least(0, float), default=5.0, help="seconds between SIGINT and SIGKILL"
    )


def file_params(args: argparse.Namespace) -> dict[str, dict[str, object]]:
    """Each node's parameters from ``--params-file`` (or the shipped files); SystemExit if invalid."""
    try:
        files = getattr(args, "params_files", None) or params_files.shipped_files(args.task)
        return params_files.load(files)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"lgr2 bringup: {e}") from None


def node_params(args: argparse.Namespace) -> dict[str, dict[str, object]]:
    """What each node is started with: the parameter files' values, then the options'."""
    return params_files.with_files(file_params(args), graph_params(choices(args)))


def check(args: argparse.Namespace) -> None:
    """Refuse, before starting anything, choices the nodes would die of."""
    if args.rt_priority > 99:
        raise SystemExit(f"lgr2 bringup: --rt-priority must be 0-99, got {args.rt_priority}")
    if args.bag and not args.evaluate:
        raise SystemExit("lgr2 bringup: --bag records the evaluate node's episodes; give --evaluate N too")
    file_params(args)
    if args.bag and Path(args.bag).exists():
        raise SystemExit(f"lgr2 bringup: {args.bag} exists; the bag writer never overwrites")
    if args.policy != "expert":
        from lgr2_ros.rl.core.policy_io import PolicyLoadError, check_task, read_metadata

        try:
            check_task(read_metadata(args.policy), task=args.task)
        except PolicyLoadError as e:
            raise SystemExit(f"lgr2 bringup: {e}") from None


def run(args: argparse.Namespace) -> int:
    check(args)
    graph = Graph(Path(args.log_dir) if args.log_dir else None)
    stopping = {"flag": False}

    def on_signal(*_: object) -> None:
        stopping["flag"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = 0
    try:
        nodes = node_params(args)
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
