"""What every node shares: declared parameters, a status publisher, a QoS audit, the spin wrapper.

A node declares its row of lgr2_ros.graph.defaults.NODE_DEFAULTS, the table the launchers
read too, each parameter with the descriptor of its row of PARAM_INFO (description, type,
range, read-only), and serves the standard parameter services (``ros2 param list/get/set/dump``);
a node with ``lifecycle:=true`` is a managed node (lgr2_ros.nodes.lifecycle).
"""

from __future__ import annotations

import contextlib
import gc
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.context import Context
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter_service import ParameterService
from rclpy.publisher import Publisher
from rclpy.qos import QoSCompatibility, QoSProfile, qos_check_compatible
from rclpy.subscription import Subscription

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_topic
from lgr2_ros.graph import diagnostics as diag
from lgr2_ros.graph.defaults import EXECUTORS, NODE_DEFAULTS, PARAM_INFO, ParamInfo
from lgr2_ros.nodes.lifecycle import Lifecycle

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def descriptor(name: str, default: Any, info: ParamInfo | None) -> ParameterDescriptor:
    """The rcl_interfaces descriptor of a parameter from its default and its row of PARAM_INFO."""
    kind = ParameterType.PARAMETER_DOUBLE_ARRAY if isinstance(default, list) else _TYPES[type(default)]
    d = ParameterDescriptor(name=name, type=kind)
    if info is None:
        return d
    d.description = info.description
    d.read_only = info.read_only
    if info.choices:
        d.additional_constraints = "one of: " + ", ".join(info.choices)
    if info.lo is not None and kind == ParameterType.PARAMETER_INTEGER:
        d.integer_range = [IntegerRange(from_value=int(info.lo), to_value=int(info.hi), step=0)]
    elif info.lo is not None and kind == ParameterType.PARAMETER_DOUBLE:
        d.floating_point_range = [
            FloatingPointRange(from_value=float(info.lo), to_value=float(info.hi), step=0.0)
        ]
    return d


class _ServedBy:
    """A node's parameters as rclpy's ParameterService sees them, its services created on ``host``.

    The services are then waited on by the host's executor, not by the node's: an idle service
    in the node's own wait set is walked by the executor for every message (six of them cost a
    quarter of the lockstep tick rate on 2 cores); on a thread of their own they cost nothing.
    """

    def __init__(self, owner: Node, host: Node) -> None:
        self._owner, self._host = owner, host

    def get_name(self) -> str:
        return self._owner.get_fully_qualified_name()  # absolute: /<ns>/<node>/list_parameters ...

    def create_service(self, *args: Any, **kw: Any) -> Any:
        return self._host.create_service(*args, **kw)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._owner, name)


class Lgr2Node(Node):
    """A node with typed, described parameters (declared with defaults) and a /lgr2/status writer.

    Every node serves the standard parameter services, from a second executor on a thread of
    its own (a hidden helper node ``_<name>_parameters`` holds them), so they stay out of the
    control path's wait set. A set runs on that thread: parameters a node reads at start-up
    are read-only; the live ones (the controller's limits, the bridge's seed, ...) are applied
    by the node's set-parameters callbacks. The thread starts with ``serve()``, once the node is
    fully built (``main_of`` calls it), so no outside set lands between a subclass's start-up
    work (the bridge's first reset, which sets its seed) and the end of its ``__init__``.

    No publisher or subscription gets rclpy's default QoS-event handlers
    (two per endpoint, each walked by the executor on every wait: lockstep 201 -> 271 ticks/s
    without them); a QoS mismatch with a foreign driver is still reported, by an audit of
    the matched endpoints every ``QOS_AUDIT_PERIOD`` s (a ``qos_incompatible`` status).

    Every ``DIAGNOSTICS_PERIOD`` s the node publishes a diagnostic_msgs/DiagnosticArray on
    /diagnostics (see lgr2_ros.graph.diagnostics), from a timer on the parameter thread, so
    it never waits behind a tick. ``diagnostics()`` is the hook: a node extends its list,
    ``loop_values()`` adds values to the ``loop`` part. A node with a loop calls
    ``start_ticking()`` once and ``tick()`` per tick (StateInputs per assembled snapshot, the
    bridge per published tick).

    A node with a ``lifecycle`` parameter set true is managed: ``self.lifecycle`` is its state
    machine (lgr2_ros.nodes.lifecycle.Lifecycle), its services on the parameter host as the
    parameter services are, its transitions run on the node's own executor between callbacks,
    and it overrides the hooks below (``_configure`` ...). ``main_of`` then spins it until it is
    finalized. Without it ``self.lifecycle`` is None and nothing of this is on any path.
    """

    QOS_AUDIT_PERIOD = 5.0
    DIAGNOSTICS_PERIOD = 1.0
    REJECTION_WARN_S = 10.0  # the ``input`` part stays WARN this long after a refused input
    FINALIZED_LINGER_S = 0.5  # a finalized node's services answer on this long, then it exits

    def __init__(self, name: str, defaults: dict[str, Any] | None = None) -> None:
        """Declares ``defaults``, or this node's row of the defaults table when not given."""
        if defaults is None:
            defaults = NODE_DEFAULTS.get(name, {})
        self._endpoints: list[tuple[str, str, QoSProfile]] = []
        self._reported: set[tuple[str, bytes]] = set()
        self._subscribed: list[tuple[str, str, QoSProfile]] = []
        self._tick_count: int | None = None
        self._tick_rate = diag.RateMeter()
        self._rejection = diag.Rejection()
        super().__init__(name, start_parameter_services=False)  # served by _serve_parameters
        info = PARAM_INFO.get(name, {})
        for key, value in defaults.items():
            if not self.has_parameter(key):
                self.declare_parameter(key, value, descriptor(key, value, info.get(key)))
        self._serve_parameters()
        self.lifecycle: Lifecycle | None = None
        if self.has_parameter("lifecycle") and self.param("lifecycle"):
            self.lifecycle = Lifecycle(self, self._param_host)
        self._status_pub = self.create_publisher(
            convert.DiagnosticArray, names.STATUS, for_topic(names.STATUS)
        )
        self.create_timer(self.QOS_AUDIT_PERIOD, self._audit_qos)
        self._diag_pub = self.create_publisher(
            convert.DiagnosticArray, names.DIAGNOSTICS, for_topic(names.DIAGNOSTICS)
        )
        self._diag_timer = self._param_host.create_timer(  # wall clock, on the parameter thread
            self.DIAGNOSTICS_PERIOD,
            self._publish_diagnostics,
            callback_group=MutuallyExclusiveCallbackGroup(),
        )

    def _serve_parameters(self) -> None:
        self._param_host = rclpy.create_node(
            f"_{self.get_name()}_parameters",
            namespace=self.get_namespace(),
            context=self.context,
            start_parameter_services=False,
            enable_rosout=False,
            use_global_arguments=False,
        )
        self._param_proxy = _ServedBy(self, self._param_host)
        self._param_service = ParameterService(self._param_proxy)
        self._param_executor = SingleThreadedExecutor(context=self.context)
        self._param_executor.add_node(self._param_host)
        self._param_thread = threading.Thread(
            target=self._spin_parameters, name=f"{self.get_name()}_parameters", daemon=True
        )

    def serve(self) -> None:
        """Start serving the parameter services and /diagnostics (once the node is fully built)."""
        if self._param_thread.ident is None:  # never started
            self._param_thread.start()

    def _spin_parameters(self) -> None:
        with contextlib.suppress(ExternalShutdownException, RuntimeError):  # the context shuts down
            self._param_executor.spin()

    def destroy_node(self) -> None:
        host = getattr(self, "_param_host", None)
        if host is not None:
            self._param_executor.shutdown(timeout_sec=1.0)
            if self._param_thread.ident is not None:  # started by serve()
                self._param_thread.join(timeout=1.0)
            host.destroy_node()
            self._param_host = None
        if getattr(self, "lifecycle", None) is not None:
            self.lifecycle.destroy()
            self.lifecycle = None
        super().destroy_node()

    def create_subscription(self, *args: Any, **kw: Any) -> Subscription:
        kw.setdefault("event_callbacks", SubscriptionEventCallbacks(use_default_callbacks=False))
        sub = super().create_subscription(*args, **kw)
        self._endpoints.append(("sub", sub.topic_name, sub.qos_profile))
        self._subscribed.append((sub.topic_name, _type_name(sub.msg_type), sub.qos_profile))
        return sub

    def create_publisher(self, *args: Any, **kw: Any) -> Publisher:
        kw.setdefault("event_callbacks", PublisherEventCallbacks(use_default_callbacks=False))
        pub = super().create_publisher(*args, **kw)
        self._endpoints.append(("pub", pub.topic_name, pub.qos_profile))
        return pub

    def _audit_qos(self) -> None:
        """Report each foreign endpoint whose QoS cannot match ours (once per endpoint)."""
        for kind, topic, ours in self._endpoints:
            peers = (
                self.get_publishers_info_by_topic(topic)
                if kind == "sub"
                else self.get_subscriptions_info_by_topic(topic)
            )
            for peer in peers:
                key = (topic, bytes(peer.endpoint_gid))
                if key in self._reported:
                    continue
                theirs = peer.qos_profile
                pub_qos, sub_qos = (theirs, ours) if kind == "sub" else (ours, theirs)
                compatibility, reason = qos_check_compatible(_contract_part(pub_qos), _contract_part(sub_qos))
                if compatibility == QoSCompatibility.ERROR:
                    self._reported.add(key)
                    self.status(
                        "qos_incompatible",
                        f"{topic}: {peer.node_namespace.rstrip('/')}/{peer.node_name} cannot match "
                        f"this node's {'subscription' if kind == 'sub' else 'publisher'}: {reason}",
                        level=1,
                    )

    # -- lifecycle hooks (managed nodes; run on the node's executor thread) ---------------------
    def _configure(self) -> None:
        """unconfigured -> inactive: build what the node runs on; raise ValueError (or RuntimeError,
        OSError) with the reason to refuse (the node stays unconfigured)."""

    def _activate(self) -> None:
        """inactive -> active: start commanding or ticking."""

    def _deactivate(self) -> None:
        """active -> inactive: stop commanding or ticking."""

    def _cleanup(self) -> None:
        """inactive -> unconfigured: drop what ``_configure`` built."""

    def _shutdown(self, label: str) -> None:
        """``label`` (the state it leaves) -> finalized: the node stops and releases everything."""
        if label == "active":
            self._deactivate()
        if label in ("active", "inactive"):
            self._cleanup()

    def _fault(self) -> None:
        """A hook failed unexpectedly: nothing may command or tick; back to unconfigured."""
        self._deactivate()
        self._cleanup()

    # -- /diagnostics ------------------------------------------------------------------------
    def start_ticking(self) -> None:
        """This node has a loop: report its ``loop`` part (0 ticks so far)."""
        if self._tick_count is None:
            self._tick_count = 0

    def tick(self) -> None:
        """Count one tick of this node's loop (the ``loop`` part's rate)."""
        self._tick_count = (self._tick_count or 0) + 1

    def tick_total(self) -> int | None:
        """Ticks so far; None for a node that does not tick (no ``loop`` part)."""
        return self._tick_count

    def loop_values(self) -> dict[str, str]:
        """Extra values of the ``loop`` part (a node with more to say overrides this)."""
        return {}

    def diagnostics(self) -> list[data.Diagnostic]:
        """This period's parts: ``loop`` (if the node ticks), ``input`` and ``contract``."""
        now, name, period = time.monotonic(), self.get_name(), self.DIAGNOSTICS_PERIOD
        parts = []
        ticks = self.tick_total()
        if ticks is not None:
            hz = self._tick_rate.rate(ticks, now)
            values = self.loop_values()
            if self.lifecycle is not None:
                values["lifecycle"] = self.lifecycle.state
            part = diag.loop_part(name, hz, ticks, period, values)
            if part.level == data.STALE and values.get("lifecycle", "active") != "active":
                part = replace(part, level=data.OK, message=f"{values['lifecycle']}: not ticking (lifecycle)")
            parts.append(part)
        parts.append(diag.input_part(name, self._rejection, now, self.REJECTION_WARN_S))
        parts.append(diag.contract_part(name, len(self._subscribed), self.contract_problems()))
        return parts

    def contract_problems(self) -> list[str]:
        """Foreign publishers on our subscribed topics of the wrong type or a QoS that cannot match."""
        problems = []
        for topic, our_type, ours in list(self._subscribed):  # a subclass may still be subscribing
            spec = names.TOPIC_BY_NAME.get(topic)
            expected = spec.type if spec is not None else our_type
            peers = []
            for info in self.get_publishers_info_by_topic(topic):
                compatibility, reason = qos_check_compatible(
                    _contract_part(info.qos_profile), _contract_part(ours)
                )
                peers.append(
                    diag.Peer(
                        f"{info.node_namespace.rstrip('/')}/{info.node_name}",
                        info.topic_type,
                        reason if compatibility == QoSCompatibility.ERROR else "",
                    )
                )
            problems += diag.contract_problems(topic, expected, peers)
        return problems

    def _publish_diagnostics(self) -> None:
        try:
            parts = self.diagnostics()
        except Exception as e:  # an ERROR part instead: the parameter thread must live on
            self.get_logger().error(f"diagnostics: {type(e).__name__}: {e}")
            name = self.get_name()
            parts = [data.Diagnostic(f"{name}: diagnostics", data.ERROR, f"{type(e).__name__}: {e}", name)]
        self._diag_pub.publish(convert.diagnostics_to_msg(parts, self.now_ns()))

    def use_realtime_priority(self, priority: int) -> None:
        """SCHED_FIFO at ``priority`` (1-99; 0 keeps normal scheduling) for every thread of this process.

        The control loop's latency on a busy machine is mostly waiting for a core: the executor
        thread and the middleware's receive threads all need one per message. Real-time priority
        is what arm drivers and ros2_control's controller manager use for that; refused (no
        CAP_SYS_NICE or RLIMIT_RTPRIO) it is reported and the node runs on at normal priority.
        """
        if priority <= 0:
            return
        try:
            for tid in os.listdir("/proc/self/task"):
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
        except OSError as e:
            self.status("rt_priority", f"SCHED_FIFO {priority} refused ({e}); normal priority", level=1)
            return
        self.status("rt_priority", f"SCHED_FIFO {priority} for all threads")

    def param(self, key: str) -> Any:
        return self.get_parameter(key).value

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def status(self, event: str, message: str = "", level: int = 0, log: bool = True, **values: Any) -> None:
        s = data.Status(
            self.get_name(), event, message, level, {k: str(v) for k, v in values.items()}, self.now_ns()
        )
        self._status_pub.publish(convert.status_to_msg(s))
        if level >= 1 and event in diag.REJECTION_EVENTS:
            self._rejection = diag.Rejection(event, message, time.monotonic())
        if not log:
            return
        # rclpy wants one severity per call site, hence three calls
        text = f"{event}: {message}"
        if level >= 2:
            self.get_logger().error(text)
        elif level == 1:
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)


def _contract_part(q: QoSProfile) -> QoSProfile:
    """Reliability and durability, what the contract fixes (discovered deadlines read as unset)."""
    return QoSProfile(depth=1, reliability=q.reliability, durability=q.durability)


def _type_name(msg_type: type) -> str:
    """``geometry_msgs/msg/PointStamped`` of the message class."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


SPIN_WAKE_S = 0.2  # the spin loop looks at the context (shutdown) and a managed node's end this often


def make_executor(kind: str, context: Context | None = None) -> Executor:
    """An executor by name (EXECUTORS; a node's ``executor`` parameter).

    ``events``: rclpy's EventsExecutor (``rclpy.experimental``, C++), which takes each ready
    message from the middleware's event queue instead of rebuilding a wait set per callback
    (docs/ros.md: the control loop's latency, before and after). ``single_threaded``: rclpy's
    default, for a user who distrusts an experimental executor.
    """
    if kind not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {kind!r}")
    if kind == "single_threaded":
        return SingleThreadedExecutor(context=context)
    try:  # rclpy's experimental module: an older ROS install may lack it
        from rclpy.experimental import EventsExecutor
    except ImportError as e:
        raise ValueError(
            f"executor events needs rclpy's EventsExecutor ({e}): use executor:=single_threaded"
        ) from None
    return EventsExecutor(context=context)


def spin_until(executor: Executor, context: Context, done: Callable[[], bool] = lambda: False) -> None:
    """Spin until the context shuts down or ``done()``, one callback at a time, never ``spin()``:
    the EventsExecutor's ``spin()`` holds Python's GIL while it waits (measured with rclpy 7.1:
    the node's parameter thread never ran), its ``spin_once`` releases it."""
    with contextlib.suppress(ExternalShutdownException):  # the context shut down mid-wait
        while context.ok() and not done():
            executor.spin_once(timeout_sec=SPIN_WAKE_S)


def main_of(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Init, spin on the node's ``executor``, and exit 0 on Ctrl-C / SIGTERM; the node's
    ``close()`` (if any) runs last."""
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    executor = None
    code = 0
    try:
        node = factory()
        managed = node.lifecycle if isinstance(node, Lgr2Node) else None
        executor = make_executor(
            node.get_parameter("executor").value if node.has_parameter("executor") else "single_threaded",
            node.context,
        )
        executor.add_node(node)  # a managed node's transitions run as tasks on it from the first request
        if isinstance(node, Lgr2Node):
            node.serve()
        # The start-up heap (imports, models) lives as long as the process: keeping it out of
        # the collector's full scans removes their pauses from the control loop's latency.
        gc.freeze()
        if isinstance(node, Lgr2Node) and node.has_parameter("rt_priority"):
            node.use_realtime_priority(int(node.param("rt_priority")))
        spin_until(executor, node.context, lambda: managed is not None and managed.finalized.done())
        if managed is not None and managed.finalized.done():  # its shutdown's answer leaves first
            time.sleep(node.FINALIZED_LINGER_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, RuntimeError) as e:
        if node is not None and not rclpy.ok():
            pass  # SIGINT shut the context down while the executor was building its wait set
        else:  # bad parameters or inputs: say so, exit non-zero
            print(f"{sys.argv[0]}: {e}", file=sys.stderr)
            code = 2
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
