"""The nodes' executor choice: the EventsExecutor spun so that other Python threads run, and a
wrong name refused with the choices (real rclpy, a private domain)."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from ros_helpers import ROOT, node_cmd

from lgr2_ros.graph.defaults import EXECUTORS, NODE_DEFAULTS
from lgr2_ros.nodes._common import make_executor, spin_until


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize("kind", EXECUTORS)
def test_spin_until_delivers_messages_while_other_python_threads_run(context, kind: str) -> None:
    node = rclpy.create_node(f"executor_test_{kind}", context=context, start_parameter_services=False)
    got: list[int] = []
    node.create_subscription(PoseStamped, "/executor_test", lambda m: got.append(m.header.stamp.sec), 10)
    pub = node.create_publisher(PoseStamped, "/executor_test", 10)
    ex = make_executor(kind, context)
    ex.add_node(node)
    beats = [0]
    stop = threading.Event()

    def publish_from_a_thread() -> None:  # needs the GIL while the executor waits
        while not stop.is_set():
            msg = PoseStamped()
            msg.header.stamp.sec = beats[0]
            pub.publish(msg)
            beats[0] += 1
            time.sleep(0.01)

    threading.Thread(target=publish_from_a_thread, daemon=True).start()
    end = time.monotonic() + 2.0
    spin_until(ex, context, lambda: time.monotonic() > end or len(got) >= 20)
    stop.set()
    ex.shutdown(timeout_sec=1.0)
    node.destroy_node()
    assert beats[0] >= 20 and len(got) >= 20, (beats[0], len(got))
    assert got == sorted(got)


def test_spin_until_returns_when_the_context_shuts_down(context) -> None:
    node = rclpy.create_node("executor_test_shutdown", context=context, start_parameter_services=False)
    ex = make_executor("events", context)
    ex.add_node(node)
    threading.Timer(0.3, lambda: rclpy.shutdown(context=context)).start()
    t0 = time.monotonic()
    spin_until(ex, context)
    assert time.monotonic() - t0 < 2.0
    node.destroy_node()


def test_an_unknown_executor_is_refused_with_the_choices() -> None:
    with pytest.raises(ValueError, match="events, single_threaded"):
        make_executor("multi_threaded")


def test_every_spinning_node_declares_the_executor_and_a_wrong_one_exits_2_naming_it() -> None:
    assert [n for n, d in NODE_DEFAULTS.items() if "executor" in d] == [
        "sim_bridge",
        "perception",
        "language",
        "planner",
        "controller",
    ]
    r = subprocess.run(
        node_cmd("language", executor="bogus"), cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2, r.stderr
    assert "executor must be one of events, single_threaded, got 'bogus'" in r.stderr


def test_an_rclpy_without_the_events_executor_gets_the_way_out(context, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "rclpy.experimental", None)  # as on an older ROS install
    with pytest.raises(ValueError, match="use executor:=single_threaded"):
        make_executor("events", context)
    make_executor("single_threaded", context).shutdown()
