"""Managed (lifecycle) nodes through real DDS: the standard lifecycle_msgs services and events.

The probe plays ``ros2 lifecycle``: it drives a controller and a sim_bridge started with
``lifecycle:=true`` through every primary state, checks what each sends in each state (nothing
out while not active, the zero-motion stop on deactivate), and a bringup evaluation runs managed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import numpy as np
import pytest
from ros_helpers import ROOT, Probe, statuses, wait_for
from test_graph_defaults import _bringup_params, _load_launch_file, _Recorded
from test_ros_graph import _bringup, _call, _publish_tick, _state_pubs

from lgr2_msgs_py import convert, data, names
from lgr2_ros.world import workspace as ws

DT_NS = round(ws.CONTROL_DT * 1e9)
PRIMARY = ["unconfigured", "inactive", "active", "finalized"]


@pytest.fixture(scope="module")
def probe():
    p = Probe()
    p.listen(names.STATUS, convert.DiagnosticArray)
    yield p
    p.close()


def _state(probe: Probe, node: str) -> str:
    return _state_within(probe, node, 60.0)


def _state_within(probe: Probe, node: str, timeout: float) -> str:
    from lifecycle_msgs.srv import GetState

    return _call(
        probe, GetState, f"/{node}/get_state", GetState.Request(), timeout=timeout
    ).current_state.label


def _change(probe: Probe, node: str, transition: str) -> bool:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    req = ChangeState.Request(transition=Transition(label=transition))
    return _call(probe, ChangeState, f"/{node}/change_state", req, timeout=60).success


def _transition_events(probe: Probe, node: str) -> list[tuple[str, str]]:
    """(start, goal) state labels of every /<node>/transition_event from now on, appended live."""
    from lifecycle_msgs.msg import TransitionEvent
    from rclpy.qos import QoSProfile

    seen: list[tuple[str, str]] = []
    probe.node.create_subscription(
        TransitionEvent,
        f"/{node}/transition_event",
        lambda m: seen.append((m.start_state.label, m.goal_state.label)),
        QoSProfile(depth=50),
    )
    return seen


class _Ticks:
    """State ticks (and their subgoals) at the control rate on a thread, toward a far subgoal."""

    def __init__(self, probe: Probe) -> None:
        self.pubs = _state_pubs(probe)
        self.stamp = 5_000_000_000
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.stamp += DT_NS
            _publish_tick(self.pubs, self.stamp, [1.1, 0.5, 0.5], [1.3, 0.7, 0.42], [1.5, 1.0, 0.6])
            time.sleep(ws.CONTROL_DT)

    def __enter__(self) -> _Ticks:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join()


def test_the_controller_through_every_lifecycle_state(probe, procs) -> None:
    from geometry_msgs.msg import TwistStamped
    from lifecycle_msgs.srv import GetAvailableStates, GetAvailableTransitions
    from sensor_msgs.msg import JointState

    for topic, kind in ((names.GRIPPER_CMD, JointState), (names.SERVO_TWIST, TwistStamped)):
        probe.listen(topic, kind)
        probe.clear(topic)
    events = _transition_events(probe, "controller")
    p = procs.node(
        "controller", task="pick_place", lifecycle=True, command_interface="servo", watchdog_timeout=0.5
    )
    assert _state(probe, "controller") == "unconfigured"
    states = _call(
        probe, GetAvailableStates, "/controller/get_available_states", GetAvailableStates.Request()
    )
    assert set(PRIMARY) <= {s.label for s in states.available_states}
    graph = _call(
        probe, GetAvailableTransitions, "/controller/get_transition_graph", GetAvailableTransitions.Request()
    )
    assert {"configure", "activate", "deactivate", "cleanup", "shutdown"} <= {
        d.transition.label for d in graph.available_transitions
    }
    # the services are the parameter host's: out of the control path's wait set
    served = {n for n, _ in probe.node.get_service_names_and_types_by_node("_controller_parameters", "/")}
    assert "/controller/change_state" in served
    own = {n for n, _ in probe.node.get_service_names_and_types_by_node("controller", "/")}
    assert not any(n.startswith("/controller/") and "state" in n for n in own), own

    def commands() -> list[tuple[float, data.Command]]:
        return [(t, convert.command_from_msg(m)) for t, m in probe.messages(names.GRIPPER_CMD)]

    with _Ticks(probe) as ticks:
        wait_for(lambda: ticks.pubs["ee"].get_subscription_count() > 0, 30, "the controller's subscriptions")
        time.sleep(1.5)  # unconfigured: states in, nothing out
        assert not probe.messages(names.GRIPPER_CMD) and not probe.messages(names.SERVO_TWIST)
        assert _change(probe, "controller", "configure")
        assert _state(probe, "controller") == "inactive"
        time.sleep(1.5)  # inactive: the same (the watchdog too: its 0.5 s passed thrice)
        assert not probe.messages(names.GRIPPER_CMD) and not probe.messages(names.SERVO_TWIST)
        assert _change(probe, "controller", "activate")
        wait_for(
            lambda: len([c for _, c in commands() if c.frame_id != names.WATCHDOG_FRAME]) >= 10,
            30,
            "commands answering the ticks",
        )
        asked = time.monotonic()
        assert _change(probe, "controller", "deactivate")
        time.sleep(1.5)  # the ticks go on; the controller answers none
    after = [c for t, c in commands() if t >= asked]
    stop = after[-1]  # the last command of all is the stop, sent once the deactivation ran
    assert stop.frame_id == names.WATCHDOG_FRAME and np.all(stop.action[:3] == 0.0), stop
    assert sum(c.frame_id == names.WATCHDOG_FRAME for c in after) == 1
    last_twist = convert.twist_from_msg(probe.messages(names.SERVO_TWIST)[-1][1])
    assert last_twist.stamp_ns == names.WATCHDOG_STAMP_NS and np.all(last_twist.linear == 0.0)
    moving = [c for _, c in commands() if c.frame_id != names.WATCHDOG_FRAME]
    assert np.linalg.norm(moving[-1].action[:3]) > 0  # it was commanding motion when stopped
    assert _change(probe, "controller", "cleanup")
    assert _state(probe, "controller") == "unconfigured"
    assert _change(probe, "controller", "shutdown")
    assert p.wait(timeout=15) == 0  # finalized: the process ends
    wait_for(lambda: len(events) >= 10, 5, "every transition event")
    assert [goal for _, goal in events] == [
        "configuring",
        "inactive",
        "activating",
        "active",
        "deactivating",
        "inactive",
        "cleaningup",
        "unconfigured",
        "shuttingdown",
        "finalized",
    ]


def test_a_bad_policy_fails_configure_with_the_reason(tmp_path, probe, procs) -> None:
    missing = tmp_path / "no_such_policy"
    procs.node("controller", task="pick_place", lifecycle=True, policy=str(missing))
    assert _state(probe, "controller") == "unconfigured"
    assert not _change(probe, "controller", "configure")
    assert _state(probe, "controller") == "unconfigured"
    refusal = wait_for(
        lambda: [s for s in statuses(probe, "controller", "lifecycle") if s.level == 2], 10, "the reason"
    )
    assert refusal[-1].message.startswith("configure refused: ") and str(missing) in refusal[-1].message
    assert not _change(probe, "controller", "activate")  # not offered from unconfigured
    r = subprocess.run(
        [sys.executable, "-m", "lgr2_ros.nodes.lifecycle", "controller", "--timeout", "30"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=90,
    )
    assert r.returncode == 1, r.stderr
    assert "lifecycle: controller: configure refused: " in r.stderr and str(missing) in r.stderr


def test_the_bridge_ticks_only_while_active(probe, procs) -> None:
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import String

    probe.listen(names.EE_POSE, PoseStamped)
    probe.listen(names.EPISODE, String)
    probe.listen(names.DIAGNOSTICS, convert.DiagnosticArray)
    for topic in (names.EE_POSE, names.EPISODE):
        probe.clear(topic)
    p = procs.node("sim_bridge", task="reach", mode="realtime", lifecycle=True, width=64, height=48)
    assert _state(probe, "sim_bridge") == "unconfigured"

    def services() -> set[str]:
        return {n for n, _ in probe.node.get_service_names_and_types()}

    time.sleep(1.0)
    assert names.RESET not in services() and not probe.messages(names.EE_POSE)
    assert _change(probe, "sim_bridge", "configure")
    wait_for(lambda: names.RESET in services(), 10, "the reset service")
    wait_for(lambda: probe.messages(names.EPISODE), 10, "the first episode")  # the simulation is built
    time.sleep(1.0)
    assert not probe.messages(names.EE_POSE)  # inactive: no tick
    assert _change(probe, "sim_bridge", "activate")
    wait_for(lambda: len(probe.messages(names.EE_POSE)) >= 10, 10, "ticks at the control rate")
    assert _change(probe, "sim_bridge", "deactivate")
    time.sleep(0.2)  # a tick already on its way
    held = len(probe.messages(names.EE_POSE))
    time.sleep(1.5)
    assert len(probe.messages(names.EE_POSE)) == held

    def loop_part() -> data.Diagnostic | None:
        for _, m in reversed(probe.messages(names.DIAGNOSTICS)):
            for d in convert.diagnostics_from_msg(m):
                if d.name == "sim_bridge: loop" and d.values.get("tick_hz") == "0.00":
                    return d
        return None

    part = wait_for(loop_part, 5, "a loop part of the inactive bridge")
    assert part.values["lifecycle"] == "inactive" and part.level == data.OK, part  # not STALE
    assert _change(probe, "sim_bridge", "activate")  # and it ticks again
    wait_for(lambda: len(probe.messages(names.EE_POSE)) >= held + 5, 10, "ticks again")
    assert _change(probe, "sim_bridge", "shutdown")  # from active: deactivated, closed, finalized
    assert p.wait(timeout=15) == 0


def test_a_managed_lockstep_evaluation_through_bringup(tmp_path) -> None:
    r = _bringup(tmp_path, "--task", "pick_place", "--mode", "lockstep", "--evaluate", "1", "--lifecycle")
    logs = {p.stem: p.read_text() for p in (tmp_path / "logs").glob("*.log")}
    assert r.returncode == 0, r.stderr + "".join(logs.values())
    assert json.loads(r.stdout.strip().splitlines()[-1])["success_rate"] == 1.0
    for node in ("sim_bridge", "controller"):
        assert "lifecycle: configure done" in logs[node] and "lifecycle: activate done" in logs[node], node
    assert "lifecycle" not in logs["planner"]


def _children(pid: int) -> dict[str, int]:
    """Node name -> pid of the node processes ``pid`` started (python -m lgr2_ros.nodes.NAME)."""
    out = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            args = (stat.parent / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):  # gone meanwhile
            continue
        if ppid == pid and b"-m" in args:
            module = args[args.index(b"-m") + 1].decode()
            out[module.rsplit(".", 1)[-1]] = int(stat.parent.name)
    return out


def test_bringup_drives_a_respawned_managed_node_to_active_again(probe, procs) -> None:
    bringup = procs.start(
        "bringup",
        [sys.executable, "-m", "lgr2_ros.cli", "bringup", "--task", "pick_place", "--lifecycle"],
    )

    def state(node: str) -> str | None:
        try:
            return _state_within(probe, node, 5.0)
        except AssertionError:  # not (yet, or no longer) answering
            return None

    wait_for(lambda: state("controller") == "active" and state("sim_bridge") == "active", 90, "both active")
    first = _children(bringup.pid)["controller"]
    os.kill(first, signal.SIGKILL)
    wait_for(lambda: _children(bringup.pid).get("controller", first) != first, 30, "the respawn")
    wait_for(lambda: state("controller") == "active", 90, "the respawned controller active")
    log = procs.log("bringup")  # the nodes' logs too (no --log-dir)
    assert log.count("[controller]: lifecycle: activate done") == 2 and "refused" not in log
    assert "controller respawned" in log and bringup.poll() is None


def test_lifecycle_goes_to_the_bridge_and_the_controller_only() -> None:
    managed = _bringup_params("--lifecycle")
    assert {n for n, p in managed.items() if p.get("lifecycle")} == {"sim_bridge", "controller"}
    assert not any("lifecycle" in p for p in _bringup_params().values())


def test_the_launch_file_drives_managed_nodes_to_active(monkeypatch) -> None:
    """lifecycle:=true: launch_ros LifecycleNodes, configured at each process start, activated
    once configured (the stand-ins record what the launch file builds)."""
    from lifecycle_msgs.msg import Transition

    module = _load_launch_file(monkeypatch)
    stand_ins = {
        "launch.actions": ("EmitEvent", "RegisterEventHandler"),
        "launch.event_handlers": ("OnProcessStart",),
        "launch_ros.actions": ("LifecycleNode",),
        "launch_ros.event_handlers": ("OnStateTransition",),
        "launch_ros.events": (),
        "launch_ros.events.lifecycle": ("ChangeState",),
    }
    for name, classes in stand_ins.items():  # the two action modules are _load_launch_file's stand-ins
        mod = sys.modules[name] if name.endswith(".actions") else types.ModuleType(name)
        for cls in classes:
            setattr(mod, cls, type(cls, (_Recorded,), {}))
        monkeypatch.setitem(sys.modules, name, mod)
    events = types.ModuleType("launch.events")
    events.matches_action = lambda action: ("matches", action)
    monkeypatch.setitem(sys.modules, "launch.events", events)
    ld = module.generate_launch_description()
    declared = {
        e.args[0]: e.kw["default_value"] for e in ld.args[0] if type(e).__name__ == "DeclareLaunchArgument"
    }
    assert declared["lifecycle"] == "false"
    (opaque,) = [e for e in ld.args[0] if type(e).__name__ == "OpaqueFunction"]
    ctx = types.SimpleNamespace(launch_configurations={**declared, "lifecycle": "true", "evaluate": "1"})
    actions = opaque.kw["function"](ctx)
    nodes = {a.kw["executable"]: a for a in actions if "executable" in a.kw}
    assert {n for n, a in nodes.items() if type(a).__name__ == "LifecycleNode"} == {
        "sim_bridge",
        "controller",
    }
    for node in ("sim_bridge", "controller"):
        action = nodes[node]
        assert (action.kw["name"], action.kw["namespace"]) == (node, "")
        assert action.kw["parameters"][-1]["lifecycle"] is True and action.kw["respawn"] is True
        handlers = [a.args[0] for a in actions if type(a).__name__ == "RegisterEventHandler"]
        (start,) = [
            h for h in handlers if type(h).__name__ == "OnProcessStart" and h.kw["target_action"] is action
        ]
        (configured,) = [
            h
            for h in handlers
            if type(h).__name__ == "OnStateTransition" and h.kw["target_lifecycle_node"] is action
        ]
        (configure,) = start.kw["on_start"]
        assert configure.kw["event"].kw == {
            "lifecycle_node_matcher": ("matches", action),
            "transition_id": Transition.TRANSITION_CONFIGURE,
        }
        assert (configured.kw["start_state"], configured.kw["goal_state"]) == ("configuring", "inactive")
        (activate,) = configured.kw["entities"]
        assert activate.kw["event"].kw["transition_id"] == Transition.TRANSITION_ACTIVATE
    assert type(nodes["planner"]).__name__ == "Node" and type(nodes["evaluate"]).__name__ == "Node"
