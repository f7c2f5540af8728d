"""Real processes and a real rclpy probe node on a private ROS domain (no mocks of ROS).

The domain id is derived from the pid so parallel test sessions never hear each other;
discovery stays on loopback. Every process a test starts is stopped by the fixture.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOMAIN_ID = str(100 + os.getpid() % 100)
os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


def _interrupt_with_parent() -> None:
    from lgr2_ros.graph.supervisor import _interrupt_with_parent as pdeathsig

    pdeathsig()


def node_cmd(node: str, **params: object) -> list[str]:
    cmd = [sys.executable, "-m", f"lgr2_ros.nodes.{node}", "--ros-args"]
    for k, v in params.items():
        v = ("true" if v else "false") if isinstance(v, bool) else v
        cmd += ["-p", f"{k}:={v}"]
    return cmd


class Processes:
    """Started children; ``stop_all`` sends SIGINT, then SIGKILL to stragglers."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.procs: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, cmd: list[str], **kw) -> subprocess.Popen:
        log = (self.log_dir / f"{name}.log").open("w")
        kw.setdefault("stdout", log)
        p = subprocess.Popen(
            cmd, stderr=log, cwd=ROOT, start_new_session=True, preexec_fn=_interrupt_with_parent, **kw
        )
        self.procs.append((name, p))
        return p

    def node(self, node: str, **params: object) -> subprocess.Popen:
        return self.start(node, node_cmd(node, **params))

    def log(self, name: str) -> str:
        return (self.log_dir / f"{name}.log").read_text()

    def logs(self) -> str:
        """Every started node's exit state and log, for a failure message."""
        return "\n".join(f"--- {name} (exit {p.poll()}) ---\n{self.log(name)}" for name, p in self.procs)

    def stop_all(self, grace: float = 8.0) -> dict[str, int]:
        for _, p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        codes = {}
        for name, p in self.procs:
            try:
                codes[name] = p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                codes[name] = p.wait()
        return codes


class Probe:
    """An rclpy node in this test process, spinning on a thread; records what it subscribes to."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        if not rclpy.ok():
            rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node(f"probe_{os.getpid()}")
        self.lock = threading.Lock()
        self.received: dict[str, list[tuple[float, object]]] = {}
        self.subscriptions: dict[str, object] = {}
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def listen(self, topic: str, msg_type: type) -> None:
        from lgr2_msgs_py.qos import for_topic

        if topic in self.received:
            return
        self.received[topic] = []

        def cb(msg: object, topic: str = topic) -> None:
            with self.lock:
                self.received[topic].append((time.monotonic(), msg))

        self.subscriptions[topic] = self.node.create_subscription(msg_type, topic, cb, for_topic(topic))

    def hears(self, topic: str, node: str) -> bool:
        """The listened ``topic`` is matched to every publisher of it, ``node``'s among them: what
        ``node`` publishes from now on (a volatile event sent once) reaches the probe."""
        from lgr2_ros.nodes._matched import matched_peers

        return node in (matched_peers(self.node, self.subscriptions[topic]) or set())

    def messages(self, topic: str) -> list[tuple[float, object]]:
        with self.lock:
            return list(self.received.get(topic, []))

    def clear(self, topic: str) -> None:
        with self.lock:
            self.received[topic] = []

    def publisher(self, topic: str, msg_type: type):
        from lgr2_msgs_py.qos import for_topic

        return self.node.create_publisher(msg_type, topic, for_topic(topic))

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def wait_for(
    pred: Callable[[], object],
    timeout: float,
    what: str,
    step: float = 0.02,
    explain: Callable[[], str] | None = None,
):
    """``pred()``'s first truthy value; past ``timeout`` s an AssertionError naming ``what``, with
    ``explain()`` (the nodes' logs, say) appended: a load-dependent failure must say what happened."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(step)
    raise AssertionError(
        f"timed out after {timeout} s waiting for {what}" + (f"\n{explain()}" if explain else "")
    )


def statuses(probe: Probe, node: str | None = None, event: str | None = None) -> list:
    from lgr2_msgs_py import convert, names

    out = []
    for _, m in probe.messages(names.STATUS):
        out += [
            s
            for s in convert.status_from_msg(m)
            if (node is None or s.node == node) and (event is None or s.event == event)
        ]
    return out
