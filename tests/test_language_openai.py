"""The openai backend against a real chat-completions HTTP server on 127.0.0.1, and the answer cache."""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import pytest

from lgr2_ros.language import BackendError, ParseError, translate
from lgr2_ros.language.backends import make_backend
from lgr2_ros.language.backends.openai import OpenAIBackend

DESCRIPTION = "Object: block\nFinal: (x, y, z) = (1.3, 0.8, 0.6) m"
PROGRAM = (
    "Here is the program:\n```python\nreset_environment()\nset_Gripper_Pos(1.3, 0.8, 0.6)\n"
    "do_simulation()\n```"
)


def completion(content: Any, **message: Any) -> dict[str, Any]:
    return {
        "id": "chatcmpl-test",
        "object": "chat.completion",
        "choices": [
            {
                "index": 0,
                "message": {"role": "assistant", "content": content, **message},
                "finish_reason": "stop",
            }
        ],
    }


class ChatServer:
    """A chat-completions endpoint that answers from a script: (status, body, delay, headers)."""

    def __init__(self) -> None:
        self.script: deque[tuple[int, bytes, float, dict[str, str]]] = deque()
        self.requests: list[tuple[str, dict[str, str], dict[str, Any]]] = []
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
                server.requests.append((self.path, dict(self.headers), json.loads(body)))
                status, payload, delay, headers = (
                    server.script.popleft()
                    if server.script
                    else (500, b'{"error": {"message": "script exhausted"}}', 0.0, {})
                )
                time.sleep(delay)
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(payload)))
                    for k, v in headers.items():
                        self.send_header(k, v)
                    self.end_headers()
                    self.wfile.write(payload)
                except (BrokenPipeError, ConnectionResetError):
                    pass

            def log_message(self, *args: object) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        serve = self.httpd.serve_forever
        self.thread = threading.Thread(target=serve, kwargs={"poll_interval": 0.05}, daemon=True)
        self.thread.start()

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"

    def answer(
        self,
        content: Any = None,
        status: int = 200,
        delay: float = 0.0,
        raw: bytes | None = None,
        headers: dict[str, str] | None = None,
        **message: Any,
    ) -> None:
        payload = raw if raw is not None else json.dumps(completion(content, **message)).encode()
        self.script.append((status, payload, delay, headers or {}))

    def error(self, status: int, message: str = "boom") -> None:
        self.answer(status=status, raw=json.dumps({"error": {"message": message}}).encode())

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=5)


@pytest.fixture
def server() -> Iterator[ChatServer]:
    s = ChatServer()
    yield s
    s.stop()


def backend(server: ChatServer, **kw: Any) -> OpenAIBackend:
    opts: dict[str, Any] = {"model": "test-model", "base_url": server.base_url, "timeout": 5.0}
    opts["backoff"] = 0.01
    return OpenAIBackend(**{**opts, **kw})


def test_success_speaks_the_chat_completions_protocol(server: ChatServer, tmp_path: Path) -> None:
    server.answer(DESCRIPTION)
    server.answer(PROGRAM)
    p = translate(
        "pick_place",
        "hold the block at x 1.3 y 0.8 z 0.6",
        backend(server, api_key="sk-test"),
        cache=tmp_path,
    )
    assert p.goal == [1.3, 0.8, 0.6] and (p.backend, p.model) == ("openai", "test-model")
    assert p.description == DESCRIPTION and "set_Gripper_Pos(1.3, 0.8, 0.6)" in p.program
    assert [r[0] for r in server.requests] == ["/v1/chat/completions"] * 2
    _, headers, body = server.requests[0]
    assert headers["Authorization"] == "Bearer sk-test"
    assert body["model"] == "test-model" and body["temperature"] == 0.0
    assert body["messages"][-1]["role"] == "user"
    assert "hold the block at x 1.3 y 0.8 z 0.6" in body["messages"][-1]["content"]
    assert DESCRIPTION in server.requests[1][2]["messages"][-1]["content"]


def test_429_then_success_is_retried_with_backoff(server: ChatServer) -> None:
    server.error(429, "slow down")
    server.answer("hello", headers={})
    assert backend(server).chat("hi") == "hello"
    assert len(server.requests) == 2


def test_retry_after_is_honoured(server: ChatServer) -> None:
    server.answer(status=429, raw=b"{}", headers={"Retry-After": "0.3"})
    server.answer("ok")
    t0 = time.perf_counter()
    assert backend(server).chat("hi") == "ok"
    assert time.perf_counter() - t0 >= 0.3


def test_5xx_until_giving_up(server: ChatServer) -> None:
    for _ in range(3):
        server.error(503, "overloaded")
    with pytest.raises(BackendError, match=r"kept failing after 3 attempts \(last: HTTP 503: overloaded\)"):
        backend(server, max_retries=2).chat("hi")
    assert len(server.requests) == 3


def test_other_http_errors_fail_at_once_with_the_servers_message(server: ChatServer) -> None:
    server.error(401, "invalid api key")
    with pytest.raises(BackendError, match="answered HTTP 401: invalid api key"):
        backend(server).chat("hi")
    assert len(server.requests) == 1


def test_timeout(server: ChatServer) -> None:
    server.answer("late", delay=0.6)
    with pytest.raises(BackendError, match=r"no answer from http://127\.0\.0\.1:\d+/\S+ within 0.2 s"):
        backend(server, timeout=0.2).chat("hi")


@pytest.mark.parametrize(
    ("raw", "reason"),
    [
        (b"<html>not json</html>", "malformed answer .*: not JSON"),
        (b'{"choices": []}', r"malformed answer .*: no choices\[0\]\.message"),
        (b'{"choices": [{"message": "text"}]}', "is not an object"),
        (b'{"choices": [{"message": {"content": ""}}]}', "gave an empty answer"),
        (b'{"choices": [{"message": {"content": null, "refusal": "I cannot help"}}]}', "refused: I cannot"),
        (b'{"choices": [{"message": {"content": "x"}, "finish_reason": "content_filter"}]}', "filter"),
    ],
)
def test_malformed_answers_and_refusals(server: ChatServer, raw: bytes, reason: str) -> None:
    server.answer(raw=raw)
    with pytest.raises(BackendError, match=reason):
        backend(server).chat("hi")


def test_unreachable_server() -> None:
    s = ChatServer()
    url = s.base_url
    s.stop()
    with pytest.raises(BackendError, match="cannot reach"):
        OpenAIBackend(model="m", base_url=url, timeout=2.0).chat("hi")


def test_configuration_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("LGR2_OPENAI_MODEL", raising=False)
    monkeypatch.delenv("OPENAI_MODEL", raising=False)
    with pytest.raises(BackendError, match="needs a model"):
        make_backend("openai")
    monkeypatch.setenv("LGR2_OPENAI_MODEL", "qwen2.5:0.5b")
    monkeypatch.setenv("LGR2_OPENAI_BASE_URL", "http://127.0.0.1:11434/v1/")
    monkeypatch.setenv("LGR2_OPENAI_TIMEOUT", "7")
    b = make_backend("openai")
    assert isinstance(b, OpenAIBackend)
    assert (b.model, b.url, b.timeout, b.temperature) == (
        "qwen2.5:0.5b",
        "http://127.0.0.1:11434/v1/chat/completions",
        7.0,
        0.0,
    )
    monkeypatch.setenv("LGR2_OPENAI_TIMEOUT", "soon")
    with pytest.raises(BackendError, match="LGR2_OPENAI_TIMEOUT='soon' is not a number"):
        make_backend("openai")


def test_cache_replays_without_the_server(tmp_path: Path) -> None:
    s = ChatServer()
    s.answer(DESCRIPTION)
    s.answer(PROGRAM)
    be = OpenAIBackend(model="test-model", base_url=s.base_url, timeout=5.0)
    live = translate("pick_place", "hold it high", be, cache=tmp_path)
    s.stop()
    assert len(s.requests) == 2 and len(list(tmp_path.glob("*.json"))) == 1
    replay = translate("pick_place", "hold it high", be, cache=tmp_path)
    assert replay == live
    with pytest.raises(BackendError, match="cannot reach"):
        translate("pick_place", "hold it higher", be, cache=tmp_path)
    with pytest.raises(BackendError, match="cannot reach"):
        translate("pick_place", "hold it high", be, cache=tmp_path, use_cache=False)
    other_model = OpenAIBackend(model="other-model", base_url=be.base_url, timeout=5.0)
    with pytest.raises(BackendError, match="cannot reach"):
        translate("pick_place", "hold it high", other_model, cache=tmp_path)


def test_a_hostile_model_answer_is_parsed_not_run(server: ChatServer, tmp_path: Path) -> None:
    canary = tmp_path / "pwned"
    server.answer(DESCRIPTION)
    server.answer(f"```python\nimport os\nos.system('touch {canary}')\n```")
    with pytest.raises(ParseError, match="line 2: import of os is not allowed"):
        translate("pick_place", "anything", backend(server), cache=tmp_path / "cache")
    assert not canary.exists()
