"""Respawn through the real graph: ``lgr2 bringup`` processes over DDS, a node killed with SIGKILL.

The supervisor's rule itself (deaths within the window, the delay) is tested without ROS in
tests/test_respawn.py.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from ros_helpers import ROOT, wait_for

from lgr2_msgs_py import names

POLICY = ROOT / "policies" / "pick_place" / "lgr2"


def _child(parent: int, node: str) -> int:
    """The pid of ``parent``'s child running ``node``."""
    module = f"lgr2_ros.nodes.{node}".encode()

    def find() -> int | None:
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                ppid = int(Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[1])
                cmd = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
            except (OSError, IndexError, ValueError):
                continue  # gone meanwhile
            if ppid == parent and module in cmd:
                return int(entry)
        return None

    return wait_for(find, 60, f"the {node} process")


def _read(path: Path) -> str:
    return path.read_text() if path.exists() else ""


def _kill_during_evaluation(tmp_path: Path, node: str) -> tuple[subprocess.Popen, int, int]:
    """A lockstep evaluation of 4 episodes whose ``node`` gets SIGKILL once episode 0 started;
    the finished bringup, the killed pid and the wall time of the kill (ns)."""
    logs = tmp_path / "logs"
    cmd = [sys.executable, "-m", "lgr2_ros.cli", "bringup", "--task", "pick_place", "--mode", "lockstep"]
    cmd += [
        "--evaluate",
        "4",
        "--policy",
        str(POLICY),
        "--bag",
        str(tmp_path / "bag"),
        "--log-dir",
        str(logs),
    ]
    with (tmp_path / "out.txt").open("w") as out, (tmp_path / "err.txt").open("w") as err:
        p = subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=err)
    try:
        wait_for(lambda: "episode_start: episode 0" in _read(logs / "evaluate.log"), 240, "episode 0")
        pid = _child(p.pid, node)
        killed_at = time.time_ns()
        os.kill(pid, signal.SIGKILL)
        p.wait(timeout=400)
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            p.wait(timeout=60)
    return p, pid, killed_at


def _logs(tmp_path: Path) -> str:
    return _read(tmp_path / "err.txt") + "".join(
        f.read_text()[-3000:] for f in (tmp_path / "logs").glob("*.log")
    )


def _bag_times(bag: Path) -> tuple[list[tuple[int, int]], list[tuple[int, int]], list[tuple[int, str, dict]]]:
    """(bag time, tick stamp) of every /lgr2/ee_pose and /lgr2/subgoal, (bag time, event, values)
    of evaluate's statuses."""
    from rosbags.rosbag2 import Reader

    from lgr2_ros.bagio.recorder import typestore

    store = typestore()
    ticks, subgoals, events = [], [], []
    with Reader(bag) as reader:
        wanted = [c for c in reader.connections if c.topic in (names.EE_POSE, names.SUBGOAL, names.STATUS)]
        for conn, t, raw in reader.messages(connections=wanted):
            m = store.deserialize_cdr(raw, conn.msgtype)
            if conn.topic in (names.EE_POSE, names.SUBGOAL):
                stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                (ticks if conn.topic == names.EE_POSE else subgoals).append((t, stamp))
                continue
            for st in m.status:
                kv = {v.key: v.value for v in st.values}
                if st.name == "evaluate":
                    events.append((t, kv.get(names.STATUS_EVENT_KEY, ""), kv))
    return ticks, subgoals, events


def _check_summary(tmp_path: Path, node: str, pid: int, killed_at: int) -> dict:
    """One fault, of ``node``, charged to one episode; the other three scored as without it."""
    from lgr2_ros.bagio.report import read_bag

    err = _read(tmp_path / "err.txt")
    assert (
        f"{node} killed by SIGKILL (1 of 3 deaths within 30 s that stop the graph); respawning in 1 s" in err
    )
    (new_pid,) = re.findall(rf"{node} respawned \(pid (\d+)\)", err)
    assert int(new_pid) != pid
    assert f"--- {node} respawned ---" in _read(tmp_path / "logs" / f"{node}.log")  # the log goes on
    summary = json.loads(_read(tmp_path / "out.txt").strip().splitlines()[-1])
    (fault,) = summary["faults"]
    assert (fault["node"], fault["returncode"], fault["reason"]) == (node, -9, "killed by SIGKILL")
    assert fault["episode"] in (0, 1) and fault["time_ns"] >= killed_at  # in episode 0, or right after
    results = json.loads((tmp_path / "bag" / "summary.json").read_text())["episode_results"]
    assert [r["episode"] for r in results] == [0, 1, 2, 3]
    assert [r.get("fault") for r in results] == [
        node if r["episode"] == fault["episode"] else None for r in results
    ]
    # the episodes after the respawn run as they do without a fault (all reach the goal)
    assert (summary["episodes"], summary["successes"], summary["faulted"]) == (3, 3, 1), summary
    contents = read_bag(tmp_path / "bag")  # lgr2 bag-report on the bag with the fault
    assert contents.faults == summary["faults"]
    assert {k: contents.summary[k] for k in ("episodes", "successes", "faulted")} == {
        k: summary[k] for k in ("episodes", "successes", "faulted")
    }
    assert (tmp_path / "bag" / "report.png").is_file()
    return fault


def test_kill_9_of_the_planner_faults_one_episode_holds_the_arm_and_the_rest_run(tmp_path) -> None:
    p, pid, killed_at = _kill_during_evaluation(tmp_path, "planner")
    assert p.returncode == 0, _logs(tmp_path)
    fault = _check_summary(tmp_path, "planner", pid, killed_at)
    # held still: from the kill until the next episode starts (the respawn takes at least its
    # 1 s delay, hundreds of lockstep ticks) no tick goes past the dead planner's last subgoal but
    # the one answering it. Counted by stamps, not by when the recorder got them: on a loaded
    # machine it takes in ticks from before the kill after it.
    ticks, subgoals, events = _bag_times(tmp_path / "bag")
    starts = {kv.get("episode"): (t, int(kv["start_ns"])) for t, e, kv in events if e == "episode_start"}
    resumed, start = starts[str(fault["episode"] + 1)]
    assert resumed - killed_at > 1_000_000_000
    # the next episode's reset tick is start; a kill before the planner's first subgoal of the
    # faulted episode (a loaded machine) leaves that episode's reset tick as the bound
    last_subgoal = max((s for _, s in subgoals if s < start), default=starts[str(fault["episode"])][1])
    moved = {s for _, s in ticks if last_subgoal < s < start}
    assert len(moved) <= 2, (last_subgoal, sorted(moved))
    between = [e for t, e, _ in events if killed_at < t < resumed]
    assert "fault" in between and "recovered" in between


def test_kill_9_of_the_bridge_restarts_the_nodes_on_its_sim_time_and_the_evaluation_goes_on(tmp_path) -> None:
    p, pid, killed_at = _kill_during_evaluation(tmp_path, "sim_bridge")
    assert p.returncode == 0, _logs(tmp_path)
    _check_summary(tmp_path, "sim_bridge", pid, killed_at)
    err = _read(tmp_path / "err.txt")
    for node in ("planner", "controller"):  # a new bridge's clock starts from zero
        assert f"{node} stopped to start again with sim_bridge" in err
        assert re.search(rf"{node} respawned \(pid \d+\)", err)
    assert "language stopped" not in err  # on wall time: it runs on


def test_a_node_that_dies_at_start_is_a_crash_loop_that_stops_the_graph(tmp_path) -> None:
    """sim_bridge refuses use_sim_time at start (it publishes /clock): three lives, then one line."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim_bridge:\n  ros__parameters:\n    use_sim_time: true\n")
    cmd = [sys.executable, "-m", "lgr2_ros.cli", "bringup", "--task", "maze", "--params-file", str(bad)]
    cmd += ["--respawn-delay", "0.5", "--log-dir", str(tmp_path / "logs")]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stderr
    stop = "crash loop: sim_bridge died 3 times within 30 s (last: exited with status 2); stopping the graph"
    assert f"lgr2 bringup: {stop}" in r.stderr.splitlines()
    assert r.stderr.count("lgr2 bringup: sim_bridge exited with status 2 (") == 2  # the third stops it
    assert r.stderr.count("sim_bridge respawned") == 2
    assert r.stderr.count("planner stopped to start again with sim_bridge") == 2
    log = (tmp_path / "logs" / "sim_bridge.log").read_text()
    assert log.count("do not give it use_sim_time:=true") == 3
