"""A service call that survives a lost answer: the request sent again, the first answer taken.

A server sends its answer only once its response writer has matched the client's reader; Fast
DDS waits 100 ms for that and then drops the answer ("failed to send response (timeout)"),
while the client's ``service_is_ready`` only says the request can go out. On a loaded machine
a fresh client meets this on its first call and would wait forever, so a call that has no
answer after ``retry_after`` s is sent again (the wait doubling each time). Only requests
that may be repeated go through here: each ``send`` must leave the server as one would.

The waits poll on the caller's thread (the node spins elsewhere), so ``check`` (a stop
request, say) is seen at once.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rclpy.client import Client
from rclpy.task import Future

RETRY_AFTER_S = 1.0


def wait_ready(
    client: Client, timeout: float, what: str, hint: str = "", check: Callable[[], None] = lambda: None
) -> None:
    """Until the service is up; past ``timeout`` s a TimeoutError names ``what`` (then ``hint``)."""
    deadline = time.monotonic() + timeout
    while not client.service_is_ready():
        check()
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what}: {client.srv_name} is not available after {timeout:g} s{hint}")
        time.sleep(0.01)


def answer(
    client: Client,
    send: Callable[[], Future],
    timeout: float,
    what: str,
    *,
    retry_after: float = RETRY_AFTER_S,
    settle: bool = False,
    check: Callable[[], None] = lambda: None,
    poll: float = 0.0005,
) -> Any:
    """The answer to ``send()`` (a ``client.call_async``), re-sent while none came.

    ``settle``: once one answer is in, the copies still out get until the next retry time to
    answer too, and the last answer is the one returned (a reset that was only slow, not lost,
    must not land after its caller has moved on).
    """
    deadline = time.monotonic() + timeout
    futures = [send()]
    wait, resend_at = retry_after, time.monotonic() + retry_after
    try:
        while not any(f.done() for f in futures):
            check()
            now = time.monotonic()
            if now > deadline:
                raise TimeoutError(f"{what}: {client.srv_name} did not answer within {timeout:g} s")
            if now > resend_at:
                futures.append(send())
                wait *= 2
                resend_at = now + wait
            time.sleep(poll)
        if settle:
            settle_until = min(deadline, time.monotonic() + wait)
            while not all(f.done() for f in futures) and time.monotonic() < settle_until:
                check()
                time.sleep(poll)
        done = [f for f in futures if f.done()]
        return done[-1].result()
    finally:
        for f in futures:
            if not f.done():
                client.remove_pending_request(f)
