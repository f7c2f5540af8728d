"""The graph's process supervisor: each node a child process with ``--ros-args -p`` parameters.

Every child runs in its own process group and gets SIGINT when the supervisor dies, however it
dies, so no node outlives the graph. Pure Python (no rclpy): ``lgr2 bringup``, the gymnasium env
over the graph and the graph benchmark all start nodes through it.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

NODES = ("sim_bridge", "perception", "language", "planner", "controller", "evaluate")


@dataclass
class Graph:
    """Child processes started from a list of (node, parameters); stopped in reverse order."""

    log_dir: Path | None = None
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)

    def start(self, node: str, params: dict[str, object], stdout: int | None = None) -> subprocess.Popen:
        if node not in NODES:
            raise ValueError(f"unknown node {node!r}")
        cmd = [sys.executable, "-m", f"lgr2_ros.nodes.{node}", "--ros-args"]
        for k, v in params.items():
            if v != "":  # rcl cannot parse an empty override; the node's default is empty already
                cmd += ["-p", f"{k}:={_ros_value(v)}"]
        err = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            err = (self.log_dir / f"{node}.log").open("w")
        p = subprocess.Popen(
            cmd,
            stdout=stdout if stdout is not None else err,
            stderr=err,
            start_new_session=True,
            preexec_fn=_interrupt_with_parent,
        )
        self.procs[node] = p
        return p

    def failed(self) -> list[str]:
        return [f"{n} exited with {p.returncode}" for n, p in self.procs.items() if p.poll() not in (None, 0)]

    def stop(self, grace: float = 5.0) -> dict[str, int]:
        """SIGINT to all, wait up to ``grace`` s, SIGKILL the rest; exit codes by node."""
        for p in reversed(list(self.procs.values())):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        for p in self.procs.values():
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        return {n: p.returncode for n, p in self.procs.items()}


def _interrupt_with_parent() -> None:
    """In the child: SIGINT when the supervisor dies, however it dies (Linux prctl), so no node leaks."""
    import ctypes

    pr_set_pdeathsig = 1
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGINT)


def _ros_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)
