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

A node that dies while the graph runs (any exit, ``kill -9`` included) is started again with
the same parameters after ``--respawn-delay`` s (``--no-respawn``: its death stops the graph);
its ``--crash-loop-deaths``-th death within ``--crash-loop-window`` s stops the graph with
one line on stderr and exit status 1. The evaluate node is not respawned (its episodes,
summary and bag are one run); it hears of every death and respawn on its stdin (its
``fault_log``), ends the running episode as faulted and goes on once the node is back. A
respawned sim_bridge's clock starts from zero, so the nodes on its sim time (planner,
controller, perception) are stopped and started again with it.

With ``--lifecycle`` sim_bridge and controller start as managed nodes (``lifecycle:=true``);
once they are up, bringup configures both, then activates both (``python -m
lgr2_ros.nodes.lifecycle``), before the evaluate node starts, and again for each of them that
respawns, before the evaluate node hears of it. A refused transition stops the graph with the
node's reason.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import fields
from pathlib import Path

from lgr2_ros.argtypes import at_least
from lgr2_ros.control.servo import COMMAND_INTERFACES
from lgr2_ros.graph import params_files
from lgr2_ros.graph.defaults import (
    EXECUTORS,
    MODES,
    PERCEPTION_CAMERA_RATE_HZ,
    POSES,
    TASKS,
    GraphChoices,
    graph_params,
)
from lgr2_ros.graph.supervisor import Death, Graph, Respawn, RespawnPolicy, Supervisor

MANAGED = ("sim_bridge", "controller")  # the managed nodes of --lifecycle, in activation order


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
        "--command-interface",
        default=d.command_interface,
        choices=COMMAND_INTERFACES,
        help="the arm command of controller and sim_bridge: lgr2 (/lgr2/gripper_cmd) or servo (a MoveIt "
        "Servo twist and a gripper forward-command topic; see docs/ros.md)",
    )
    parser.add_argument(
        "--executor",
        default=d.executor,
        choices=EXECUTORS,
        help="every node's executor: events (rclpy's EventsExecutor, the lower latency) or "
        "single_threaded (rclpy's default)",
    )
    parser.add_argument(
        "--lifecycle",
        action="store_true",
        help="start sim_bridge and controller as managed (lifecycle) nodes and drive them to active "
        "(configure, then activate) once they are up",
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
    parser.add_argument(
        "--no-respawn",
        dest="respawn",
        action="store_false",
        help="a node that dies stops the graph (default: it is started again with the same parameters)",
    )
    parser.add_argument(
        "--respawn-delay",
        type=at_least(0, float),
        default=d.respawn_delay,
        metavar="S",
        help="seconds between a node's death and its restart",
    )
    loop = RespawnPolicy()
    parser.add_argument(
        "--crash-loop-deaths",
        type=at_least(1),
        default=loop.deaths,
        metavar="N",
        help="the N-th death of one node within --crash-loop-window s is a crash loop: the graph stops",
    )
    parser.add_argument(
        "--crash-loop-window",
        type=at_least(0.001, float),
        default=loop.window_s,
        metavar="S",
        help="the crash-loop window in seconds",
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


def respawn_policy(args: argparse.Namespace) -> RespawnPolicy | None:
    """The supervisor's rule (None with --no-respawn: the first death stops the graph)."""
    if not args.respawn:
        return None
    return RespawnPolicy(args.respawn_delay, args.crash_loop_deaths, args.crash_loop_window)


def _tell(ev: subprocess.Popen, record: str) -> None:
    """One line of the fault log to the evaluate node (its ``fault_log`` is its stdin)."""
    try:
        ev.stdin.write(record.encode() + b"\n")
        ev.stdin.flush()
    except (BrokenPipeError, OSError):  # it has exited: its summary says what it saw
        pass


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
        # a respawned bridge's clock starts from zero: the nodes on its sim time start again with it
        on_sim_time = [n for n, p in nodes.items() if p.get("use_sim_time")]
        supervisor = Supervisor(graph, respawn_policy(args), nodes, {"sim_bridge": on_sim_time}, args.grace)
        managed = [n for n in MANAGED if nodes.get(n, {}).get("lifecycle")]
        refused = _activate(managed, graph, stopping) if managed else None
        if refused is not None:
            raise SystemExit(f"lgr2 bringup: {refused}")
        ev = None
        if evaluate is not None:  # not respawned: its episodes, summary and bag are one run
            evaluate = {**evaluate, "fault_log": "/dev/stdin"}
            ev = graph.start("evaluate", evaluate, stdout=subprocess.PIPE, stdin=subprocess.PIPE)
        else:
            print(
                f"lgr2 bringup: {', '.join(graph.procs)} running (pid {os.getpid()}); Ctrl-C stops",
                file=sys.stderr,
                flush=True,
            )
        while (
            not stopping["flag"]
            and supervisor.fatal is None
            and refused is None
            and (ev is None or ev.poll() is None)
        ):
            for event in supervisor.poll():
                if event is not supervisor.fatal:
                    print(f"lgr2 bringup: {_explain(event, supervisor.policy)}", file=sys.stderr, flush=True)
                if isinstance(event, Respawn) and event.node in managed:  # active before evaluate hears
                    refused = refused or _activate([event.node], graph, stopping)
                if ev is not None:
                    _tell(ev, event.record())
            time.sleep(0.1)
        if ev is not None:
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
                    print(f"lgr2 bringup: the episodes' report in {png}", file=sys.stderr)
            else:
                code = 1
            if ev.returncode not in (0, None):
                print(f"lgr2 bringup: evaluate exited with {ev.returncode}", file=sys.stderr)
                code = code or 1
        if supervisor.fatal is not None:
            print(f"lgr2 bringup: {supervisor.why_stopped()}", file=sys.stderr, flush=True)
            code = 1
        if refused is not None:
            print(f"lgr2 bringup: {refused}; stopping the graph", file=sys.stderr, flush=True)
            code = 1
    finally:
        codes = graph.stop(args.grace)
    unclean = {n: c for n, c in codes.items() if c not in (0, None)}
    if unclean:
        print(f"lgr2 bringup: unclean exits {unclean}", file=sys.stderr)
    return code


def _activate(nodes: list[str], graph: Graph, stopping: dict[str, bool]) -> str | None:
    """Configure, then activate, the managed ``nodes``; the refusal's reason, or None once active.

    A node that dies meanwhile ends the wait with None: its death is the supervisor's, and its
    respawn is driven again.
    """
    with tempfile.TemporaryFile("w+") as err:
        driver = subprocess.Popen(
            [sys.executable, "-m", "lgr2_ros.nodes.lifecycle", *nodes],
            stdout=subprocess.DEVNULL,
            stderr=err,
            start_new_session=True,
        )
        while driver.poll() is None:
            if stopping["flag"] or any(graph.procs[n].poll() is not None for n in nodes):
                driver.kill()
                driver.wait()
                return None
            time.sleep(0.05)
        if driver.returncode == 0:
            return None
        err.seek(0)
        said = [ln for ln in err.read().splitlines() if ln.startswith("lifecycle: ")]
    return said[-1] if said else f"the lifecycle driver exited with {driver.returncode}"


def _explain(event: object, policy: RespawnPolicy | None) -> str:
    """A death with its count and when it restarts, a restart it causes, or a respawn."""
    if isinstance(event, Death) and policy is not None:
        return (
            f"{event.describe()} ({event.deaths} of {policy.deaths} deaths within {policy.window_s:g} s "
            f"that stop the graph); respawning in {policy.delay_s:g} s"
        )
    return event.describe()
