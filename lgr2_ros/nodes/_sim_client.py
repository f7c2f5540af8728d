"""The simulator's services as one client: reset, pause and sim_bridge's parameters.

For nodes whose executor spins on another thread (the evaluator, the Gymnasium adapter): a
call waits on the caller's thread, polling, so a ``stop`` event set by a signal handler ends
it at once (``wait_for_service`` and ``spin_until_future_complete`` would not see it).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.client import Client
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from std_srvs.srv import SetBool, Trigger

from lgr2_msgs_py import data, names
from lgr2_ros.nodes import _service

SET_PARAMETERS = "/sim_bridge/set_parameters"
GET_PARAMETERS = "/sim_bridge/get_parameters"


class StopRequestedError(Exception):
    """SIGINT/SIGTERM arrived: stop at once, keep what was recorded."""


class SimClient:
    """``SimClient(node)``: ``reset(seed)``, ``pause(on)`` and ``set_parameters({...})`` on sim_bridge.

    Each wait (for the service to appear, then for its answer) is bounded by ``timeout`` s;
    past it a ``TimeoutError`` names the service. A call with no answer is sent again (see
    _service): each of these requests may be. With ``stop`` set, a waiting call raises
    ``StopRequestedError``.
    """

    def __init__(self, node: Node, timeout: float = 10.0, stop: threading.Event | None = None) -> None:
        self.timeout = timeout
        self.stop = stop
        self._reset = node.create_client(Trigger, names.RESET)
        self._pause = node.create_client(SetBool, names.PAUSE)
        self._params = node.create_client(SetParameters, SET_PARAMETERS)
        self._get_params = node.create_client(GetParameters, GET_PARAMETERS)

    def reset(self, seed: int | None = None) -> dict:
        """Resets the episode with ``seed`` (None: the bridge's next one); the episode it started.

        The seed is set before each send, so a reset sent again starts the same episode.
        """
        if seed is None:
            seed = self.seed()

        def send() -> Future:
            self.set_parameters({"seed": int(seed)})
            return self._reset.call_async(Trigger.Request())

        res = self._call(self._reset, send, "reset", settle=True)
        if not res.success:
            raise RuntimeError(f"reset failed: {res.message}")
        return data.load_json("episode", res.message)

    def seed(self) -> int:
        """The seed the bridge's next reset uses."""
        req = GetParameters.Request(names=["seed"])
        (value,) = self._call(self._get_params, lambda: self._get_params.call_async(req), "get seed").values
        return int(value.integer_value)

    def pause(self, on: bool) -> None:
        req = SetBool.Request(data=bool(on))
        self._call(self._pause, lambda: self._pause.call_async(req), "pause")

    def set_parameters(self, values: dict[str, Any]) -> None:
        req = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        )
        res = self._call(self._params, lambda: self._params.call_async(req), f"set {', '.join(values)}")
        for (k, v), r in zip(values.items(), res.results, strict=True):
            if not r.successful:
                raise RuntimeError(f"sim_bridge refused {k} {v}: {r.reason}")

    def _call(self, client: Client, send: Callable[[], Future], what: str, settle: bool = False) -> Any:
        hint = " (is sim_bridge, or an arm driver, running?)"
        _service.wait_ready(client, self.timeout, what, hint, self._check_stop)
        return _service.answer(client, send, self.timeout, what, settle=settle, check=self._check_stop)

    def _check_stop(self) -> None:
        if self.stop is not None and self.stop.is_set():
            raise StopRequestedError
