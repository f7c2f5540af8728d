"""What every node shares: declared parameters, a status publisher, the spin-and-exit wrapper."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_topic


class Lgr2Node(Node):
    """A node with typed parameters (declared with defaults) and a /lgr2/status writer.

    Only sim_bridge serves its parameters at run time (the evaluator sets its ``seed``); the
    other nodes read theirs once at start-up, so serving them would suggest a reconfigurability
    they do not have, and the six parameter services cost about a quarter of the per-message
    executor time on a 2-core machine (measured: lockstep 125 -> 167 ticks/s).
    """

    def __init__(self, name: str, defaults: dict[str, Any]) -> None:
        super().__init__(name, start_parameter_services=name == "sim_bridge")
        for key, value in defaults.items():
            if not self.has_parameter(key):
                self.declare_parameter(key, value)
        self._status_pub = self.create_publisher(
            convert.DiagnosticArray, names.STATUS, for_topic(names.STATUS)
        )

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


def main_of(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Init, spin, and exit 0 on Ctrl-C / SIGTERM; the node's ``close()`` (if any) runs last."""
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, RuntimeError) as e:  # bad parameters or inputs: say so, exit non-zero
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
