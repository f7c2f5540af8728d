"""A service call whose answer was lost is sent again; the first answer is taken, the rest dropped.

The server side of the race (Fast DDS dropping an answer to a reader it has not matched yet)
cannot be provoked on demand, so the client here is a stand-in with rclpy Futures that a test
completes or leaves pending; a real client and server are exercised by the lifecycle tests.
"""

from __future__ import annotations

import threading
import time

import pytest
from rclpy.task import Future

from lgr2_ros.nodes import _service


class Client:
    """What _service uses of an rclpy Client: futures the test answers (or not) by index."""

    srv_name = "/sim_bridge/get_state"

    def __init__(self, answers: dict[int, tuple[float, str]]) -> None:
        self.answers = answers  # send index -> (seconds after the send, result)
        self.sent: list[Future] = []
        self.removed: list[int] = []
        self.ready = True

    def service_is_ready(self) -> bool:
        return self.ready

    def send(self) -> Future:
        f = Future()
        i = len(self.sent)
        self.sent.append(f)
        if i in self.answers:
            delay, result = self.answers[i]
            threading.Timer(delay, f.set_result, (result,)).start()
        return f

    def remove_pending_request(self, f: Future) -> None:
        self.removed.append(self.sent.index(f))


def test_an_answered_call_is_sent_once() -> None:
    c = Client({0: (0.0, "active")})
    assert _service.answer(c, c.send, 5.0, "get state", retry_after=0.2) == "active"
    assert len(c.sent) == 1 and c.removed == []


def test_a_lost_answer_is_asked_again_and_the_lost_request_dropped() -> None:
    c = Client({1: (0.0, "inactive")})  # the first answer never comes
    t0 = time.monotonic()
    assert _service.answer(c, c.send, 5.0, "get state", retry_after=0.1) == "inactive"
    assert 0.1 <= time.monotonic() - t0 < 1.0
    assert len(c.sent) == 2 and c.removed == [0]


def test_retries_back_off_and_give_up_at_the_timeout_naming_the_service() -> None:
    c = Client({})
    with pytest.raises(TimeoutError, match=r"get state: /sim_bridge/get_state did not answer within 0.75 s"):
        _service.answer(c, c.send, 0.75, "get state", retry_after=0.1)
    # sends at 0, 0.1, 0.3 (+0.2), 0.7 (+0.4): doubling waits, not one per poll
    assert len(c.sent) == 4 and sorted(c.removed) == [0, 1, 2, 3]


def test_settle_waits_for_a_slow_copy_and_returns_the_last_answer() -> None:
    # the first reset was slow, not lost: its copy's answer comes after it, and that is the state
    c = Client({0: (0.15, "first"), 1: (0.08, "second")})  # answers at 0.15 s and 0.18 s
    assert _service.answer(c, c.send, 5.0, "reset", retry_after=0.1, settle=True) == "second"
    assert c.removed == []


def test_settle_does_not_wait_past_the_next_retry_for_a_lost_copy() -> None:
    c = Client({1: (0.0, "second"), 2: (0.0, "third")})
    t0 = time.monotonic()
    assert _service.answer(c, c.send, 5.0, "reset", retry_after=0.1, settle=True) == "second"
    assert time.monotonic() - t0 < 0.6 and c.removed == [0]


def test_a_stop_request_ends_the_wait_at_once() -> None:
    c = Client({})

    class StopError(Exception):
        pass

    def check() -> None:
        if len(c.sent) >= 2:
            raise StopError

    with pytest.raises(StopError):
        _service.answer(c, c.send, 5.0, "pause", retry_after=0.05, check=check)
    assert sorted(c.removed) == [0, 1]


def test_waiting_for_a_service_that_never_comes_up_names_it_and_the_hint() -> None:
    c = Client({})
    c.ready = False
    expected = r"reset: /sim_bridge/get_state is not available after 0.1 s \(hint\)"
    with pytest.raises(TimeoutError, match=expected):
        _service.wait_ready(c, 0.1, "reset", " (hint)")
