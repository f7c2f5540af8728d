"""Managed (lifecycle) nodes: rclpy's state machine served off the control path, and a driver.

``Lifecycle`` is a node's side (``lifecycle:=true``, see Lgr2Node): rclpy's own state machine
(``rclpy.lifecycle.LifecycleNodeMixin``) on the node, with ``/<node>/transition_event``, and
the five standard services (``change_state``, ``get_state``, ``get_available_states``,
``get_available_transitions``, ``get_transition_graph``) under the node's name, so
``ros2 lifecycle set /controller configure`` works as with any managed node.

``python -m lgr2_ros.nodes.lifecycle NODE...`` is the driver ``lgr2 bringup --lifecycle`` and
the graph benchmark run: it configures every named node, then activates every one, in the
order given (from whatever state each is in), and exits 0 once all are active; a refused
transition exits 1 with the node's reason (its ``lifecycle`` status on /lgr2/status).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State, Transition, TransitionDescription
from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState
from rclpy.client import Client
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.task import Future

from lgr2_msgs_py import convert, names
from lgr2_msgs_py.qos import for_topic
from lgr2_ros.argtypes import at_least
from lgr2_ros.nodes import _service
from lgr2_ros.nodes._matched import matched_peers

# the state machine's trigger for each transition a change_state request may name
_TRIGGERS = {
    Transition.TRANSITION_CONFIGURE: "trigger_configure",
    Transition.TRANSITION_CLEANUP: "trigger_cleanup",
    Transition.TRANSITION_ACTIVATE: "trigger_activate",
    Transition.TRANSITION_DEACTIVATE: "trigger_deactivate",
    Transition.TRANSITION_UNCONFIGURED_SHUTDOWN: "trigger_shutdown",
    Transition.TRANSITION_INACTIVE_SHUTDOWN: "trigger_shutdown",
    Transition.TRANSITION_ACTIVE_SHUTDOWN: "trigger_shutdown",
}
# the error a node's hook raises to refuse a transition (its message is the reason)
REFUSALS = (ValueError, RuntimeError, OSError)
STATUS_EVENT = "lifecycle"
# the state each transition label a driver sends ends in
_GOALS = {
    "configure": "inactive",
    "activate": "active",
    "deactivate": "inactive",
    "cleanup": "unconfigured",
    "shutdown": "finalized",
}


class Managed(Protocol):
    """What a managed node gives its ``Lifecycle``: a Node (these parts of it), a status writer
    (Lgr2Node.status) and the hooks."""

    handle: Any
    context: Any
    executor: Any
    default_callback_group: Any

    def get_fully_qualified_name(self) -> str: ...
    def get_logger(self) -> Any: ...
    def status(self, event: str, message: str = "", level: int = 0, **values: Any) -> None: ...
    def _configure(self) -> None: ...
    def _activate(self) -> None: ...
    def _deactivate(self) -> None: ...
    def _cleanup(self) -> None: ...
    def _shutdown(self, label: str) -> None: ...
    def _fault(self) -> None: ...


class Lifecycle(LifecycleNodeMixin):
    """The lifecycle state machine of ``owner``, its services on ``host`` (the parameter host).

    The machine lives on the owner (its transition_event publisher too: a publisher costs the
    executor nothing); rcl's own services are off, and the standard ones are created on the
    host under the owner's names, so they stay out of the control path's wait set as the
    parameter services do. A change_state request waits on the host's thread while the
    transition runs as a task on the owner's executor: between two of the control path's
    callbacks, never beside one, so the owner's hooks need no lock against its ticks.

    The hooks are the owner's ``_configure``, ``_activate``, ``_deactivate``, ``_cleanup``,
    ``_shutdown(label)`` (label: the state it leaves) and ``_fault()``; one of ``REFUSALS``
    refuses the transition with its message as the reason (a ``lifecycle`` status, level 2).
    """

    def __init__(self, owner: Managed, host: Node) -> None:
        self._owner = owner
        self.finalized = Future()  # done once the node reached finalized: its process ends
        super().__init__(enable_communication_interface=False)
        base = owner.get_fully_qualified_name()
        for srv_type, name, handler in (
            (ChangeState, "change_state", self._on_change_state),
            (GetState, "get_state", self._on_get_state),
            (GetAvailableStates, "get_available_states", self._on_get_available_states),
            (GetAvailableTransitions, "get_available_transitions", self._on_get_available_transitions),
            (GetAvailableTransitions, "get_transition_graph", self._on_get_transition_graph),
        ):
            host.create_service(srv_type, f"{base}/{name}", handler)

    def __getattr__(self, name: str) -> Any:  # the mixin reads the node's handle and callback group
        return getattr(self._owner, name)

    def destroy(self) -> None:
        """Free the state machine (before its node; the host's services are gone by then)."""
        self._state_machine.destroy_when_not_in_use()

    @property
    def state(self) -> str:
        """The current state's label: unconfigured, inactive, active, finalized, ..."""
        return self._state_machine.current_state[1]

    # -- transitions (on the owner's executor thread) ------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._run("configure", self._owner._configure)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._run("activate", self._owner._activate)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._run("deactivate", self._owner._deactivate)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._run("cleanup", self._owner._cleanup)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._run("shutdown", lambda: self._owner._shutdown(state.label))

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """After a hook's unexpected error: nothing commands or ticks, back to unconfigured."""
        return self._run("error recovery", self._owner._fault)

    def _run(self, what: str, hook: Callable[[], None]) -> TransitionCallbackReturn:
        try:
            hook()
        except REFUSALS as e:
            self._owner.status(STATUS_EVENT, f"{what} refused: {e}", level=2, transition=what)
            return TransitionCallbackReturn.FAILURE
        except Exception as e:  # a bug in a hook: the machine's error path (on_error) cleans up
            self._owner.get_logger().error(traceback.format_exc())
            self._owner.status(
                STATUS_EVENT, f"{what} failed: {type(e).__name__}: {e}", level=2, transition=what
            )
            return TransitionCallbackReturn.ERROR
        self._owner.status(STATUS_EVENT, f"{what} done", transition=what)
        return TransitionCallbackReturn.SUCCESS

    def _change(self, t: Transition) -> bool:
        available = {tid: label for tid, label, *_ in self._state_machine.available_transitions}
        tid = next((i for i, label in available.items() if label == t.label), None) if t.label else t.id
        if tid not in available:
            offered = ", ".join(available.values())
            self._owner.status(
                STATUS_EVENT,
                f"no transition {t.label or t.id} from {self.state} (available: {offered})",
                level=1,
            )
            return False
        ok = getattr(self, _TRIGGERS[tid])() == TransitionCallbackReturn.SUCCESS
        if self.state == "finalized" and not self.finalized.done():  # shut down, or a failed recovery
            self.finalized.set_result(True)
        return ok

    # -- the standard services (on the host's thread) -------------------------------------------
    def _on_owner_thread(self, work: Callable[[], bool]) -> bool:
        executor = self._owner.executor
        if executor is None:  # not spinning yet (main_of adds the node before serving)
            return False
        done, out = threading.Event(), [False]

        def task() -> None:
            try:
                out[0] = work()
            except Exception:  # the control path's executor must live on
                self._owner.get_logger().error(traceback.format_exc())
            finally:
                done.set()

        executor.create_task(task)
        while not done.wait(0.1):
            if not self._owner.context.ok():
                return False
        return out[0]

    def _on_change_state(self, req: ChangeState.Request, resp: ChangeState.Response) -> ChangeState.Response:
        resp.success = self._on_owner_thread(lambda: self._change(req.transition))
        return resp

    def _on_get_state(self, req: GetState.Request, resp: GetState.Response) -> GetState.Response:
        resp.current_state.id, resp.current_state.label = self._state_machine.current_state
        return resp

    def _on_get_available_states(
        self, req: GetAvailableStates.Request, resp: GetAvailableStates.Response
    ) -> GetAvailableStates.Response:
        resp.available_states = [State(id=i, label=n) for i, n in self._state_machine.available_states]
        return resp

    def _on_get_available_transitions(
        self, req: GetAvailableTransitions.Request, resp: GetAvailableTransitions.Response
    ) -> GetAvailableTransitions.Response:
        resp.available_transitions = _descriptions(self._state_machine.available_transitions)
        return resp

    def _on_get_transition_graph(
        self, req: GetAvailableTransitions.Request, resp: GetAvailableTransitions.Response
    ) -> GetAvailableTransitions.Response:
        resp.available_transitions = _descriptions(self._state_machine.transition_graph)
        return resp


def _descriptions(rows: Sequence[tuple[int, str, int, str, int, str]]) -> list[TransitionDescription]:
    out = []
    for tid, label, start_id, start_label, goal_id, goal_label in rows:
        d = TransitionDescription()
        d.transition.id, d.transition.label = tid, label
        d.start_state.id, d.start_state.label = start_id, start_label
        d.goal_state.id, d.goal_state.label = goal_id, goal_label
        out.append(d)
    return out


# -- the driver ------------------------------------------------------------------------------------
class Driver:
    """Standard-service calls to managed nodes from ``node`` (spun elsewhere), each wait polled
    and bounded by ``timeout`` s; a refusal raises RuntimeError with the node's reason."""

    def __init__(self, node: Node, timeout: float) -> None:
        self.node, self.timeout = node, timeout
        self._reasons: dict[str, str] = {}
        self._lock = threading.Lock()
        self._clients: dict[str, Client] = {}
        self._status = node.create_subscription(
            DiagnosticArray, names.STATUS, self._on_status, for_topic(names.STATUS)
        )

    def _on_status(self, m: DiagnosticArray) -> None:
        for s in convert.status_from_msg(m):
            if s.event == STATUS_EVENT and s.level >= 2:
                with self._lock:
                    self._reasons[s.node] = s.message

    def _client(self, srv_type: type, service: str) -> Client:
        """One client per service for the driver's life: a fresh one per call would meet the
        unmatched-answer race (see _service) on every call."""
        if service not in self._clients:
            self._clients[service] = self.node.create_client(srv_type, service)
        return self._clients[service]

    def state(self, node: str) -> str:
        service = f"/{node.lstrip('/')}/get_state"
        client = self._client(GetState, service)
        _service.wait_ready(client, self.timeout, "get state")
        req = GetState.Request()
        return _service.answer(
            client, lambda: client.call_async(req), self.timeout, "get state"
        ).current_state.label

    def change(self, node: str, transition: str) -> None:
        """One transition by label (configure, activate, ...); RuntimeError with the reason if refused.

        A transition is not sent twice (the second would be refused): while its answer is out,
        the node's state is asked instead, and reaching the transition's goal state is success.
        """
        name = node.lstrip("/")
        self._hear_status_of(name)
        self._reason(name)  # an older refusal is not this one's reason
        client = self._client(ChangeState, f"/{name}/change_state")
        _service.wait_ready(client, self.timeout, transition)
        future = client.call_async(ChangeState.Request(transition=Transition(label=transition)))
        deadline = time.monotonic() + self.timeout
        ask_at = time.monotonic() + _service.RETRY_AFTER_S
        try:
            while not future.done():
                if time.monotonic() > deadline:
                    raise TimeoutError(
                        f"{transition}: {client.srv_name} did not answer within {self.timeout:g} s"
                    )
                if time.monotonic() > ask_at:
                    if self.state(name) == _GOALS[transition]:
                        return
                    ask_at = time.monotonic() + _service.RETRY_AFTER_S
                time.sleep(0.005)
        finally:
            if not future.done():
                client.remove_pending_request(future)
        if future.result().success:
            return
        deadline = time.monotonic() + 1.0  # the reason's status may trail the answer
        while (reason := self._reason(name)) is None and time.monotonic() < deadline:
            time.sleep(0.02)
        raise RuntimeError(f"{name}: {reason}" if reason else f"{name} refused {transition} (see its log)")

    def _hear_status_of(self, node: str, within: float = 2.0) -> None:
        """Until /lgr2/status is matched to every publisher of it, ``node``'s among them (bounded:
        without its status a refusal is still raised, only without the reason)."""
        deadline = time.monotonic() + within
        while time.monotonic() < deadline:
            if node in (matched_peers(self.node, self._status) or set()):
                return
            time.sleep(0.02)

    def _reason(self, node: str) -> str | None:
        with self._lock:
            return self._reasons.pop(node, None)

    def activate(self, nodes: Sequence[str]) -> None:
        """Every node configured (in order), then every one activated: from whatever state it is in."""
        states = {n: self.state(n) for n in nodes}
        for n in nodes:
            if states[n] == "unconfigured":
                self.change(n, "configure")
            elif states[n] not in ("inactive", "active"):
                raise RuntimeError(f"{n.lstrip('/')} is {states[n]}: it cannot become active")
        for n in nodes:
            if states[n] != "active":
                self.change(n, "activate")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m lgr2_ros.nodes.lifecycle", description="Configure, then activate, managed nodes."
    )
    parser.add_argument("nodes", nargs="+", help="node names, in order (e.g. sim_bridge controller)")
    parser.add_argument(
        "--timeout",
        type=at_least(0.1, float),
        default=60.0,
        help="seconds each service may take to appear and to answer",
    )
    args = parser.parse_args(argv)
    rclpy.init(args=[])
    node = rclpy.create_node(
        f"_lgr2_lifecycle_{os.getpid()}", start_parameter_services=False, enable_rosout=False
    )
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spin = threading.Thread(target=_spin, args=(executor,), daemon=True)
    spin.start()
    try:
        Driver(node, args.timeout).activate(args.nodes)
    except (RuntimeError, TimeoutError) as e:
        print(f"lifecycle: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        executor.shutdown(timeout_sec=1.0)
        spin.join(timeout=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"lifecycle: {', '.join(n.lstrip('/') for n in args.nodes)} active", file=sys.stderr)
    return 0


def _spin(executor: SingleThreadedExecutor) -> None:
    with contextlib.suppress(ExternalShutdownException):  # SIGINT shut the context down
        executor.spin()


if __name__ == "__main__":
    raise SystemExit(main())
