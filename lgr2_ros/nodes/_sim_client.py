"""The simulator's services as one client: reset, pause and sim_bridge's parameters.

For nodes whose executor spins on another thread (the evaluator, the Gymnasium adapter): a
call waits on the caller's thread, polling, so a ``stop`` event set by a signal handler ends
it at once (``wait_for_service`` and ``spin_until_future_complete`` would not see it).
"""

from __future__ import annotations

import threading
import time
from typing import Any

from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import SetBool, Trigger

from lgr2_msgs_py import data, names

SET_PARAMETERS = "/sim_bridge/set_parameters"


class StopRequestedError(Exception):
    """SIGINT/SIGTERM arrived: stop at once, keep what was recorded."""


class SimClient:
    """``SimClient(node)``: ``reset()``, ``pause(on)`` and ``set_parameters({...})`` on sim_bridge.

    Each wait (for the service to appear, then for its answer) is bounded by ``timeout`` s;
    past it a ``TimeoutError`` names the service. With ``stop`` set, a waiting call raises
    ``StopRequestedError``.
    """

    def __init__(self, node: Node, timeout: float = 10.0, stop: threading.Event | None = None) -> None:
        self.timeout = timeout
        self.stop = stop
        self._reset = node.create_client(Trigger, names.RESET)
        self._pause = node.create_client(SetBool, names.PAUSE)
        self._params = node.create_client(SetParameters, SET_PARAMETERS)

    def reset(self) -> dict:
        """Resets the episode with the bridge's ``seed``; the episode it started."""
        res = self._call(self._reset, Trigger.Request(), "reset")
        if not res.success:
            raise RuntimeError(f"reset failed: {res.message}")
        return data.load_json("episode", res.message)

    def pause(self, on: bool) -> None:
        self._call(self._pause, SetBool.Request(data=bool(on)), "pause")

    def set_parameters(self, values: dict[str, Any]) -> None:
        req = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        )
        res = self._call(self._params, req, f"set {', '.join(values)}")
        for (k, v), r in zip(values.items(), res.results, strict=True):
            if not r.successful:
                raise RuntimeError(f"sim_bridge refused {k} {v}: {r.reason}")

    def _call(self, client: Any, request: Any, what: str) -> Any:
        service = client.srv_name
        deadline = time.monotonic() + self.timeout
        while not client.service_is_ready():
            self._check_stop()
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"{what}: {service} is not available after {self.timeout:g} s "
                    "(is sim_bridge, or an arm driver, running?)"
                )
            time.sleep(0.01)
        future = client.call_async(request)
        deadline = time.monotonic() + self.timeout
        while not future.done():
            self._check_stop()
            if time.monotonic() > deadline:
                client.remove_pending_request(future)
                raise TimeoutError(f"{what}: {service} did not answer within {self.timeout:g} s")
            time.sleep(0.0005)
        return future.result()

    def _check_stop(self) -> None:
        if self.stop is not None and self.stop.is_set():
            raise StopRequestedError
