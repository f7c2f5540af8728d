"""Respawn and crash loops: the supervisor's rule on real child processes (no ROS), the launch
file's, and the bag report of an evaluation a node's death interrupted.

The graph itself, with real nodes over DDS (``kill -9`` of the planner in a lockstep evaluation,
a node that dies at start), is in tests/test_ros_respawn.py.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest
from bags import DT, T0, Bag

from lgr2_ros.graph.defaults import GraphChoices
from lgr2_ros.graph.supervisor import (
    DeathCounter,
    Graph,
    Respawn,
    RespawnPolicy,
    Supervisor,
    node_command,
)

# a child that appends its arguments to a file, writes a line to stderr, then exits with ``code``
_CHILD = (
    "import sys; open(sys.argv[1], 'a').write(' '.join(sys.argv[3:]) + '\\n'); "
    "print('life of', sys.argv[3:], file=sys.stderr); sys.exit(int(sys.argv[2]))"
)


def _graph(tmp_path: Path, code: int = 3) -> Graph:
    """A Graph whose nodes are short real processes recording their parameters in tmp_path."""

    def command(node: str, params: dict[str, object]) -> list[str]:
        args = [f"{k}:={v}" for k, v in params.items()]
        return [sys.executable, "-c", _CHILD, str(tmp_path / f"{node}.argv"), str(code), *args]

    return Graph(tmp_path / "logs", command=command)


def _wait_dead(graph: Graph, node: str) -> None:
    graph.procs[node].wait(timeout=30)


# -- the rule: deaths of one node within a sliding window --------------------------------------
def test_deaths_count_per_node_within_a_sliding_window() -> None:
    c = DeathCounter(window_s=30.0)
    assert [c.add("planner", t) for t in (0.0, 10.0, 29.9)] == [1, 2, 3]
    assert c.add("controller", 29.9) == 1  # each node its own count
    c = DeathCounter(window_s=30.0)
    assert [c.add("planner", t) for t in (0.0, 20.0, 40.0, 60.0, 61.0)] == [1, 2, 2, 2, 3]


@pytest.mark.parametrize(
    ("kw", "why"),
    [
        ({"delay_s": -0.5}, "respawn delay must be at least 0 s"),
        ({"deaths": 0}, "at least 1 death"),
        ({"window_s": 0.0}, "window must be above 0 s"),
    ],
)
def test_a_bad_policy_is_refused_with_the_reason(kw: dict, why: str) -> None:
    with pytest.raises(ValueError, match=why):
        RespawnPolicy(**kw)


def test_the_default_delay_is_the_launchers_default() -> None:
    assert RespawnPolicy().delay_s == GraphChoices().respawn_delay
    assert (RespawnPolicy().deaths, RespawnPolicy().window_s) == (3, 30.0)


# -- the supervisor on real processes, its clock given --------------------------------------------
def test_a_dead_node_is_respawned_after_the_delay_with_the_same_parameters(tmp_path) -> None:
    graph = _graph(tmp_path)
    first = graph.start("planner", {"task": "maze", "k": 4})
    sup = Supervisor(graph, RespawnPolicy(delay_s=1.0, deaths=3, window_s=30.0), ["planner"])
    _wait_dead(graph, "planner")
    (death,) = sup.poll(now=100.0)
    assert (death.node, death.returncode, death.deaths, death.respawn_at) == ("planner", 3, 1, 101.0)
    assert death.describe() == "planner exited with status 3"
    assert sup.poll(now=100.99) == [] and graph.procs["planner"] is first  # not before the delay
    (respawn,) = sup.poll(now=101.0)
    assert isinstance(respawn, Respawn) and graph.procs["planner"] is not first
    assert respawn.pid == graph.procs["planner"].pid
    _wait_dead(graph, "planner")
    lives = (tmp_path / "planner.argv").read_text().splitlines()
    assert lives == ["task:=maze k:=4"] * 2
    log = (tmp_path / "logs" / "planner.log").read_text()  # the log goes on across lives
    assert log.count("life of") == 2 and "--- planner respawned ---" in log
    assert json.loads(respawn.record()) == {
        "event": "respawned",
        "node": "planner",
        "pid": respawn.pid,
        "time_ns": respawn.time_ns,
    }


def test_the_third_death_within_the_window_is_a_crash_loop_and_nothing_restarts(tmp_path) -> None:
    graph = _graph(tmp_path, code=2)
    graph.start("controller", {"task": "maze"})
    sup = Supervisor(graph, RespawnPolicy(delay_s=0.5, deaths=3, window_s=30.0), ["controller"])
    kinds = []
    for now in (10.0, 10.5, 20.0, 20.5, 39.0):  # deaths at 10, 20, 39: three within 30 s
        if now in (10.0, 20.0, 39.0):
            _wait_dead(graph, "controller")
        kinds += [type(e).__name__ for e in sup.poll(now=now)]
    assert kinds == ["Death", "Respawn", "Death", "Respawn", "Death"]
    assert sup.fatal is not None and sup.fatal.deaths == 3 and sup.fatal.respawn_at is None
    assert sup.why_stopped() == (
        "crash loop: controller died 3 times within 30 s (last: exited with status 2); stopping the graph"
    )
    assert sup.poll(now=100.0) == []  # stopped: no respawn, no new death
    assert len((tmp_path / "controller.argv").read_text().splitlines()) == 3


def test_deaths_further_apart_than_the_window_respawn_for_ever(tmp_path) -> None:
    graph = _graph(tmp_path)
    graph.start("language", {})
    sup = Supervisor(graph, RespawnPolicy(delay_s=1.0, deaths=2, window_s=30.0), ["language"])
    for death_at in (0.0, 31.5, 63.0, 94.5):
        _wait_dead(graph, "language")
        (death,) = sup.poll(now=death_at)
        assert death.deaths == 1
        assert isinstance(sup.poll(now=death_at + 1.0)[0], Respawn)
    assert sup.fatal is None


def test_a_death_restarts_the_nodes_bound_to_it_and_their_stops_are_no_deaths(tmp_path) -> None:
    """As a respawned sim_bridge restarts the nodes on its sim time: SIGINT at once, SIGKILL
    after the grace to one that ignores it, both started again, another node left alone."""
    ready = tmp_path / "ready"
    children = {
        "sim_bridge": "import sys; sys.exit(1)",
        "planner": "import pathlib, signal, sys, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
        "pathlib.Path(sys.argv[1]).touch(); time.sleep(60)",
        "language": "import time; time.sleep(60)",
    }
    graph = Graph(tmp_path / "logs", command=lambda n, p: [sys.executable, "-c", children[n], str(ready)])
    for node in children:
        graph.start(node, {})
    nodes = list(children)
    sup = Supervisor(graph, RespawnPolicy(delay_s=1.0), nodes, {"sim_bridge": ["planner"]}, grace=2.0)
    try:
        _wait_dead(graph, "sim_bridge")
        deadline = time.monotonic() + 30
        while not ready.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        old, language = graph.procs["planner"], graph.procs["language"]
        death, restart = sup.poll(now=10.0)
        assert (death.node, restart.node, restart.because) == ("sim_bridge", "planner", "sim_bridge")
        assert json.loads(restart.record())["event"] == "restarted"
        (respawn,) = sup.poll(now=11.0)  # the planner ignores SIGINT: its SIGKILL is due at 12
        assert respawn.node == "sim_bridge" and old.poll() is None
        (respawn,) = sup.poll(now=12.0)
        assert respawn.node == "planner" and old.returncode == -signal.SIGKILL
        assert graph.procs["language"] is language and language.poll() is None
        assert sup.fatal is None
    finally:
        graph.stop(grace=1.0)


def test_without_respawn_the_first_death_stops_and_a_kill_is_named(tmp_path) -> None:
    graph = Graph(
        tmp_path / "logs", command=lambda n, p: [sys.executable, "-c", "import time; time.sleep(60)"]
    )
    p = graph.start("sim_bridge", {})
    sup = Supervisor(graph, None, ["sim_bridge"])
    assert sup.poll() == []
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=10)
    (death,) = sup.poll()
    assert sup.fatal is death and death.respawn_at is None
    assert sup.why_stopped() == "sim_bridge killed by SIGKILL (respawn is off); stopping the graph"
    rec = json.loads(death.record())
    assert (rec["event"], rec["node"], rec["returncode"], rec["reason"], rec["respawn"]) == (
        "died",
        "sim_bridge",
        -9,
        "killed by SIGKILL",
        False,
    )
    graph.stop(grace=1.0)


def test_the_delay_holds_on_the_wall_clock(tmp_path) -> None:
    """Polled as bringup polls it (every 0.1 s): a node that dies at once, three lives, each
    restart at least the delay after the death it answers."""
    graph = _graph(tmp_path, code=1)
    graph.start("planner", {})
    sup = Supervisor(graph, RespawnPolicy(delay_s=0.4, deaths=3, window_s=30.0), ["planner"])
    events: list = []
    t0 = time.monotonic()
    while sup.fatal is None and time.monotonic() - t0 < 30:
        events += sup.poll()
        time.sleep(0.1)
    assert [type(e).__name__ for e in events] == ["Death", "Respawn", "Death", "Respawn", "Death"]
    for death, respawn in zip(events[0::2], events[1::2], strict=False):
        assert respawn.at - death.at >= 0.4
    assert events[-1].at - events[0].at >= 0.8


def test_the_default_command_runs_the_node_modules() -> None:
    cmd = node_command("planner", {"task": "maze", "k": 4, "bag": "", "use_sim_time": True})
    params = ["-p", "task:=maze", "-p", "k:=4", "-p", "use_sim_time:=true"]  # no empty value
    assert cmd[1:] == ["-m", "lgr2_ros.nodes.planner", "--ros-args", *params]
    with pytest.raises(ValueError, match="unknown node 'arm'"):
        node_command("arm", {})


# -- bringup's options ----------------------------------------------------------------------------
def test_bringup_respawns_by_default_and_takes_the_rule_from_its_options() -> None:
    import argparse

    from lgr2_ros.cli import bringup

    parser = argparse.ArgumentParser()
    bringup.add_arguments(parser)
    args = parser.parse_args(["--task", "maze"])
    assert bringup.respawn_policy(args) == RespawnPolicy()
    args = parser.parse_args(["--task", "maze", "--respawn-delay", "0.5", "--crash-loop-deaths", "5"])
    assert bringup.respawn_policy(args) == RespawnPolicy(delay_s=0.5, deaths=5, window_s=30.0)
    assert bringup.respawn_policy(parser.parse_args(["--task", "maze", "--no-respawn"])) is None


def test_bad_respawn_options_are_refused_before_anything_starts() -> None:
    for bad, why in (
        (["--respawn-delay", "-1"], "--respawn-delay"),
        (["--crash-loop-deaths", "0"], "--crash-loop-deaths"),
        (["--crash-loop-window", "0"], "--crash-loop-window"),
    ):
        r = subprocess.run(
            [sys.executable, "-m", "lgr2_ros.cli", "bringup", "--task", "maze", *bad],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 2 and why in r.stderr, r.stderr


# -- the launch file: launch_ros's respawn, and the same crash-loop rule ------------------------
def test_the_launch_file_respawns_every_node_but_evaluate_and_stops_a_crash_loop(monkeypatch) -> None:
    from test_graph_defaults import _launch

    _, nodes = _launch(monkeypatch, evaluate="2", respawn_delay="0.5")
    assert "respawn" not in nodes["evaluate"].kw
    for node in ("sim_bridge", "language", "planner", "controller"):
        kw = nodes[node].kw
        assert (kw["respawn"], kw["respawn_delay"]) == (True, 0.5), node
    on_exit = nodes["planner"].kw["on_exit"]
    running, stopping = types.SimpleNamespace(is_shutdown=False), types.SimpleNamespace(is_shutdown=True)
    killed = types.SimpleNamespace(returncode=-9)
    assert on_exit(killed, running) is None and on_exit(killed, stopping) is None  # shutdown: no death
    assert on_exit(killed, running) is None
    (shutdown,) = on_exit(killed, running)
    assert type(shutdown).__name__ == "Shutdown"
    assert shutdown.kw["reason"] == (
        "crash loop: planner died 3 times within 30 s (last: killed by SIGKILL); stopping the graph"
    )
    _, nodes = _launch(monkeypatch, respawn="false")
    assert nodes["controller"].kw["respawn"] is False
    (shutdown,) = nodes["controller"].kw["on_exit"](types.SimpleNamespace(returncode=1), running)
    assert shutdown.kw["reason"] == "controller exited with status 1 (respawn is off); stopping the graph"


# -- a bag with faults: the report leaves faulted episodes out, and a respawned bridge's stamps ---
def _episode(bag: Bag, index: int, start: int, reach: bool, fault: str = "") -> int:
    goal = (0.10, 0.20, 0.30)
    bag.status(
        "episode_start",
        episode=index,
        start_ns=start,
        task="reach",
        goal=",".join(f"{v:.6f}" for v in goal),
        tolerance=0.05,
    )
    path = [(0.5, 0.5, 0.5), (0.3, 0.3, 0.4), (0.11, 0.2, 0.3) if reach else (0.3, 0.3, 0.35)]
    for i, xyz in enumerate(path):
        bag.ee(start + i * DT, xyz)
        bag.command(start + i * DT, (0.1 * i, 0.0, 0.0, 0.0))
    end = start + (len(path) - 1) * DT
    if fault:
        bag.status(
            "fault",
            node=fault,
            reason="killed by SIGKILL",
            returncode=-9,
            episode=index,
            stamp_ns=end,
            time_ns=123,
        )
    bag.status("episode_end", episode=index, start_ns=start, end_ns=end, success=reach, fault=fault)
    return end


def test_the_report_of_a_bag_with_faults(tmp_path, capsys) -> None:
    from lgr2_ros.bagio.report import read_bag
    from lgr2_ros.cli import main

    bag = Bag(tmp_path / "bag")
    end = _episode(bag, 0, T0, reach=True)
    end = _episode(bag, 1, end + DT, reach=True, fault="sim_bridge")  # reached, but the bridge died
    # the respawned bridge counts from zero: episode 2's stamps overlap episode 0's, and fails
    _episode(bag, 2, T0, reach=False)
    bag.rec.close()

    contents = read_bag(tmp_path / "bag")
    assert [e.index for e in contents.episodes] == [0, 1, 2]
    assert [e.fault for e in contents.episodes] == ["", "sim_bridge", ""]
    assert [e.metrics["ticks"] for e in contents.episodes] == [3, 3, 3]  # no tick of another life
    assert [e.metrics["success"] for e in contents.episodes] == [True, True, False]
    s = contents.summary
    assert (s["episodes"], s["successes"], s["success_rate"], s["faulted"]) == (2, 1, 0.5, 1)
    assert contents.faults == [
        {
            "node": "sim_bridge",
            "reason": "killed by SIGKILL",
            "returncode": -9,
            "episode": 1,
            "stamp_ns": end,
            "time_ns": 123,
        }
    ]
    assert main(["bag-report", str(tmp_path / "bag"), "--episodes", "--html"]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.strip().splitlines()]
    assert lines[1]["fault"] == "sim_bridge" and lines[-1]["faults"] == contents.faults
    assert lines[-1]["faulted"] == 1
    assert "faulted: sim_bridge died" in (tmp_path / "bag" / "report.html").read_text()
