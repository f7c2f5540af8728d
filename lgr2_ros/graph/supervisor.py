"""The graph's process supervisor: each node a child process with ``--ros-args -p`` parameters.

Every child runs in its own process group and gets SIGINT when the supervisor dies, however it
dies, so no node outlives the graph. Pure Python (no rclpy): ``lgr2 bringup``, the gymnasium env
over the graph and the graph benchmark all start nodes through it.

``Supervisor`` adds respawn, as ros2 launch's ``respawn=True, respawn_delay=...`` does: a node
that exits while the graph runs (any exit, ``kill -9`` included) is started again with the same
parameters after ``RespawnPolicy.delay_s``; the ``deaths``-th death of one node within
``window_s`` seconds is a crash loop, which ends the graph instead of restarting it for ever.
A death can restart other nodes with it (``restart_with``: a respawned sim_bridge's clock starts
from zero again, so ``lgr2 bringup`` restarts the nodes on its sim time along with it).
Each death, restart and respawn is also a one-line JSON record (``record()``) for a node that must
know of it: ``lgr2 bringup`` writes them to the evaluate node's stdin.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

NODES = ("sim_bridge", "perception", "language", "planner", "controller", "evaluate")


def node_command(node: str, params: dict[str, object]) -> list[str]:
    """The command line of a node: its module under ``python -m`` with ``--ros-args -p`` values."""
    if node not in NODES:
        raise ValueError(f"unknown node {node!r}")
    cmd = [sys.executable, "-m", f"lgr2_ros.nodes.{node}", "--ros-args"]
    for k, v in params.items():
        if v != "":  # rcl cannot parse an empty override; the node's default is empty already
            cmd += ["-p", f"{k}:={_ros_value(v)}"]
    return cmd


@dataclass
class Graph:
    """Child processes started from a list of (node, parameters); stopped in reverse order.

    ``command`` turns a node and its parameters into a command line (``node_command``).
    """

    log_dir: Path | None = None
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)
    command: Callable[[str, dict[str, object]], list[str]] = node_command
    _started: dict[str, tuple[dict[str, object], int | None, int | None]] = field(
        default_factory=dict, init=False, repr=False
    )

    def start(
        self, node: str, params: dict[str, object], stdout: int | None = None, stdin: int | None = None
    ) -> subprocess.Popen:
        cmd = self.command(node, params)
        self._started[node] = (dict(params), stdout, stdin)
        return self._spawn(node, cmd, stdout, stdin, "w")

    def respawn(self, node: str) -> subprocess.Popen:
        """``node`` started again with the parameters it was first started with; its log goes on."""
        params, stdout, stdin = self._started[node]
        return self._spawn(node, self.command(node, params), stdout, stdin, "a")

    def _spawn(
        self, node: str, cmd: list[str], stdout: int | None, stdin: int | None, mode: str
    ) -> subprocess.Popen:
        err = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            err = (self.log_dir / f"{node}.log").open(mode)
            if mode == "a":
                err.write(f"--- {node} respawned ---\n")
                err.flush()
        p = subprocess.Popen(
            cmd,
            stdin=stdin,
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


@dataclass(frozen=True)
class RespawnPolicy:
    """A dead node is started again after ``delay_s``; its ``deaths``-th death within ``window_s``
    seconds is a crash loop (the graph stops: a node that cannot start would restart for ever)."""

    delay_s: float = 1.0
    deaths: int = 3
    window_s: float = 30.0

    def __post_init__(self) -> None:
        if not self.delay_s >= 0:
            raise ValueError(f"the respawn delay must be at least 0 s, got {self.delay_s:g}")
        if self.deaths < 1:
            raise ValueError(f"a crash loop needs at least 1 death, got {self.deaths}")
        if not self.window_s > 0:
            raise ValueError(f"the crash-loop window must be above 0 s, got {self.window_s:g}")


class DeathCounter:
    """Each node's deaths within the policy's sliding window."""

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._times: dict[str, list[float]] = {}

    def add(self, node: str, at: float) -> int:
        """Count a death of ``node`` at ``at`` (s); its deaths within the window, this one included."""
        recent = [t for t in self._times.get(node, []) if t > at - self.window_s]
        recent.append(at)
        self._times[node] = recent
        return len(recent)


def exit_text(returncode: int) -> str:
    """``killed by SIGKILL`` or ``exited with status 2``."""
    if returncode < 0:
        try:
            return f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exited with status {returncode}"


@dataclass(frozen=True)
class Death:
    """A watched node's process ended. ``deaths``: its deaths within the window, this one
    included; ``respawn_at`` (monotonic s): when it starts again, None when it does not."""

    node: str
    returncode: int
    at: float
    time_ns: int
    deaths: int
    respawn_at: float | None

    def describe(self) -> str:
        return f"{self.node} {exit_text(self.returncode)}"

    def record(self) -> str:
        return json.dumps(
            {
                "event": "died",
                "node": self.node,
                "returncode": self.returncode,
                "reason": exit_text(self.returncode),
                "time_ns": self.time_ns,
                "deaths": self.deaths,
                "respawn": self.respawn_at is not None,
            }
        )


@dataclass(frozen=True)
class Restart:
    """A live node stopped to start again with ``because``, a node that died."""

    node: str
    because: str
    at: float
    time_ns: int

    def describe(self) -> str:
        return f"{self.node} stopped to start again with {self.because}"

    def record(self) -> str:
        return json.dumps(
            {"event": "restarted", "node": self.node, "because": self.because, "time_ns": self.time_ns}
        )


@dataclass(frozen=True)
class Respawn:
    """A dead node started again (``pid``: its new process)."""

    node: str
    pid: int
    at: float
    time_ns: int

    def describe(self) -> str:
        return f"{self.node} respawned (pid {self.pid})"

    def record(self) -> str:
        return json.dumps({"event": "respawned", "node": self.node, "pid": self.pid, "time_ns": self.time_ns})


class Supervisor:
    """Watches ``nodes`` of a ``Graph``: ``poll()`` restarts the dead after the policy's delay.

    With ``policy`` None nothing is restarted and the first death ends the graph. ``fatal`` is
    the death that ends it (a crash loop, or any death without respawn); from then on nothing
    is restarted. ``restart_with``: node -> the watched nodes stopped (SIGINT, SIGKILL after
    ``grace`` s) and started again with it when it dies; their restarts are no deaths. ``poll``
    never waits for a process.
    """

    def __init__(
        self,
        graph: Graph,
        policy: RespawnPolicy | None,
        nodes: Iterable[str],
        restart_with: Mapping[str, Iterable[str]] | None = None,
        grace: float = 5.0,
    ) -> None:
        self.graph = graph
        self.policy = policy
        self.nodes = list(nodes)
        self.restart_with = {k: list(v) for k, v in (restart_with or {}).items()}
        self.grace = grace
        self.fatal: Death | None = None
        self._counter = DeathCounter(policy.window_s if policy else 1.0)
        self._due: dict[str, float] = {}
        self._kill_at: dict[str, float] = {}  # a restart's stop: SIGKILL if still alive then

    def poll(self, now: float | None = None) -> list[Death | Restart | Respawn]:
        """Deaths seen (each with the restarts it causes) and respawns done since the last call."""
        now = time.monotonic() if now is None else now
        events: list[Death | Restart | Respawn] = []
        for node in self.nodes:
            p = self.graph.procs.get(node)
            if self.fatal is not None or p is None or node in self._due or p.poll() is None:
                continue
            deaths = self._counter.add(node, now)
            loop = self.policy is None or deaths >= self.policy.deaths
            respawn_at = None if loop else now + self.policy.delay_s
            death = Death(node, p.returncode, now, time.time_ns(), deaths, respawn_at)
            events.append(death)
            if loop:
                self.fatal = death
                continue
            self._due[node] = respawn_at
            for other in self.restart_with.get(node, ()):
                if other in self.nodes and other in self.graph.procs and other not in self._due:
                    if self.graph.procs[other].poll() is None:
                        self.graph.procs[other].send_signal(signal.SIGINT)
                    events.append(Restart(other, node, now, time.time_ns()))
                    self._due[other], self._kill_at[other] = respawn_at, now + self.grace
        for node, due in list(self._due.items()):
            if self.fatal is not None or now < due:
                continue
            old = self.graph.procs[node]
            if old.poll() is None:  # a restart's stop still under way
                if now < self._kill_at[node]:
                    continue
                old.kill()
                old.wait()
            del self._due[node]
            self._kill_at.pop(node, None)
            p = self.graph.respawn(node)
            events.append(Respawn(node, p.pid, now, time.time_ns()))
        return events

    def why_stopped(self) -> str:
        """One line on the death that ended the graph ('' when none did)."""
        d = self.fatal
        if d is None:
            return ""
        return stop_message(d.node, d.deaths, self.policy, d.returncode)


def stop_message(node: str, deaths: int, policy: RespawnPolicy | None, returncode: int) -> str:
    """The one line a death that ends the graph stops it with (bringup's and the launch file's):
    a crash loop, or any death with respawn off (``policy`` None)."""
    if policy is None:
        return f"{node} {exit_text(returncode)} (respawn is off); stopping the graph"
    times = "once" if deaths == 1 else f"{deaths} times"
    window_s = policy.window_s
    last = exit_text(returncode)
    return f"crash loop: {node} died {times} within {window_s:g} s (last: {last}); stopping the graph"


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
