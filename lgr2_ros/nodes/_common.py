"""What every node shares: declared parameters, a status publisher, a QoS audit, the spin wrapper.

A node declares its row of lgr2_ros.graph.defaults.NODE_DEFAULTS, the table the launchers
read too.
"""

from __future__ import annotations

import gc
import os
import sys
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSCompatibility, QoSProfile, qos_check_compatible
from rclpy.subscription import Subscription

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_topic
from lgr2_ros.graph.defaults import NODE_DEFAULTS


class Lgr2Node(Node):
    """A node with typed parameters (declared with defaults) and a /lgr2/status writer.

    Only sim_bridge serves its parameters at run time (the evaluator sets its ``seed``); the
    other nodes read theirs once at start-up, so serving them would suggest a reconfigurability
    they do not have, and the six parameter services cost about a quarter of the per-message
    executor time on a 2-core machine (measured: lockstep 125 -> 167 ticks/s).

    For the same reason no publisher or subscription gets rclpy's default QoS-event handlers
    (two per endpoint, each walked by the executor on every wait: lockstep 201 -> 271 ticks/s
    without them); a QoS mismatch with a foreign driver is still reported, by an audit of
    the matched endpoints every ``QOS_AUDIT_PERIOD`` s (a ``qos_incompatible`` status).
    """

    QOS_AUDIT_PERIOD = 5.0

    def __init__(self, name: str, defaults: dict[str, Any] | None = None) -> None:
        """Declares ``defaults``, or this node's row of the defaults table when not given."""
        if defaults is None:
            defaults = NODE_DEFAULTS.get(name, {})
        self._endpoints: list[tuple[str, str, QoSProfile]] = []
        self._reported: set[tuple[str, bytes]] = set()
        super().__init__(name, start_parameter_services=name == "sim_bridge")
        for key, value in defaults.items():
            if not self.has_parameter(key):
                self.declare_parameter(key, value)
        self._status_pub = self.create_publisher(
            convert.DiagnosticArray, names.STATUS, for_topic(names.STATUS)
        )
        self.create_timer(self.QOS_AUDIT_PERIOD, self._audit_qos)

    def create_subscription(self, *args: Any, **kw: Any) -> Subscription:
        kw.setdefault("event_callbacks", SubscriptionEventCallbacks(use_default_callbacks=False))
        sub = super().create_subscription(*args, **kw)
        self._endpoints.append(("sub", sub.topic_name, sub.qos_profile))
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


def main_of(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Init, spin, and exit 0 on Ctrl-C / SIGTERM; the node's ``close()`` (if any) runs last."""
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    code = 0
    try:
        node = factory()
        # The start-up heap (imports, models) lives as long as the process: keeping it out of
        # the collector's full scans removes their pauses from the control loop's latency.
        gc.freeze()
        if isinstance(node, Lgr2Node) and node.has_parameter("rt_priority"):
            node.use_realtime_priority(int(node.param("rt_priority")))
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, RuntimeError) as e:
        if node is not None and not rclpy.ok():
            pass  # SIGINT shut the context down while the executor was building its wait set
        else:  # bad parameters or inputs: say so, exit non-zero
            print(f"{sys.argv[0]}: {e}", file=sys.stderr)
            code = 2
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
