"""The ``openai`` backend: any OpenAI-compatible chat-completions endpoint, standard library only.

Works with hosted APIs, Ollama (``http://127.0.0.1:11434/v1``), vLLM and llama.cpp's server.
Settings come from arguments, else the environment:

    LGR2_OPENAI_BASE_URL (or OPENAI_BASE_URL)  default https://api.openai.com/v1
    LGR2_OPENAI_MODEL    (or OPENAI_MODEL)     required
    LGR2_OPENAI_API_KEY  (or OPENAI_API_KEY)   optional (local servers need none)
    LGR2_OPENAI_TEMPERATURE                    default 0 (reproducible answers)
    LGR2_OPENAI_TIMEOUT                        seconds per request, default 60

HTTP 429 and 5xx are retried with exponential backoff (honouring Retry-After, capped);
other HTTP errors, unreachable servers, timeouts (the timeout is the user's budget, so it is
not retried), refusals and malformed answers raise BackendError with one clear line.
"""

from __future__ import annotations

import json
import os
import time
import urllib.error
import urllib.request
from typing import Any

from lgr2_ros.language.backends import ChatBackend
from lgr2_ros.language.errors import BackendError

DEFAULT_BASE_URL = "https://api.openai.com/v1"
SYSTEM = "You are a careful robotics assistant. Follow the requested answer format exactly."
MAX_RETRY_WAIT = 30.0


def _env(*names: str) -> str | None:
    for n in names:
        v = os.environ.get(n)
        if v:
            return v
    return None


def _float_env(name: str, default: float) -> float:
    raw = os.environ.get(name)
    if not raw:
        return default
    try:
        return float(raw)
    except ValueError:
        raise BackendError(f"{name}={raw!r} is not a number") from None


class OpenAIBackend(ChatBackend):
    name = "openai"

    def __init__(
        self,
        model: str | None = None,
        base_url: str | None = None,
        api_key: str | None = None,
        temperature: float | None = None,
        timeout: float | None = None,
        max_retries: int = 4,
        backoff: float = 0.5,
        max_tokens: int = 512,
    ) -> None:
        model = model or _env("LGR2_OPENAI_MODEL", "OPENAI_MODEL")
        if not model:
            raise BackendError("the openai backend needs a model: pass --model or set LGR2_OPENAI_MODEL")
        self.model = model
        base_url = base_url or _env("LGR2_OPENAI_BASE_URL", "OPENAI_BASE_URL") or DEFAULT_BASE_URL
        self.base_url = base_url.rstrip("/")
        self.api_key = api_key or _env("LGR2_OPENAI_API_KEY", "OPENAI_API_KEY")
        if temperature is None:
            temperature = _float_env("LGR2_OPENAI_TEMPERATURE", 0.0)
        self.temperature = temperature
        self.timeout = timeout if timeout is not None else _float_env("LGR2_OPENAI_TIMEOUT", 60.0)
        self.max_retries = max_retries
        self.backoff = backoff
        self.max_tokens = max_tokens

    @property
    def url(self) -> str:
        return f"{self.base_url}/chat/completions"

    def _request(self, body: bytes) -> bytes:
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        last = ""
        for attempt in range(self.max_retries + 1):
            req = urllib.request.Request(self.url, data=body, headers=headers, method="POST")
            try:
                with urllib.request.urlopen(req, timeout=self.timeout) as resp:
                    return resp.read()
            except urllib.error.HTTPError as e:
                detail = _error_message(e.read())
                if e.code != 429 and e.code < 500:
                    raise BackendError(f"{self.url} answered HTTP {e.code}: {detail}") from None
                last = f"HTTP {e.code}: {detail}"
                wait = self.backoff * 2**attempt
                retry_after = e.headers.get("Retry-After") if e.headers else None
                if retry_after and retry_after.strip().replace(".", "", 1).isdigit():
                    wait = max(wait, float(retry_after))
                if attempt < self.max_retries:
                    time.sleep(min(wait, MAX_RETRY_WAIT))
            except TimeoutError:
                raise BackendError(f"no answer from {self.url} within {self.timeout:g} s") from None
            except urllib.error.URLError as e:
                if isinstance(e.reason, TimeoutError):
                    raise BackendError(f"no answer from {self.url} within {self.timeout:g} s") from None
                raise BackendError(f"cannot reach {self.url}: {e.reason}") from None
            except OSError as e:
                raise BackendError(f"connection to {self.url} failed: {e}") from None
        raise BackendError(f"{self.url} kept failing after {self.max_retries + 1} attempts (last: {last})")

    def chat(self, prompt: str) -> str:
        body = json.dumps(
            {
                "model": self.model,
                "messages": [{"role": "system", "content": SYSTEM}, {"role": "user", "content": prompt}],
                "temperature": self.temperature,
                "max_tokens": self.max_tokens,
            }
        ).encode()
        raw = self._request(body)
        try:
            data = json.loads(raw)
        except (ValueError, UnicodeDecodeError):
            raise BackendError(f"malformed answer from {self.url}: not JSON ({raw[:60]!r})") from None
        return message_content(data, self.url)


def _error_message(raw: bytes) -> str:
    """The server's error text (OpenAI style ``{"error": {"message": ...}}`` or the raw body)."""
    try:
        d = json.loads(raw)
        msg = d["error"]["message"] if isinstance(d.get("error"), dict) else d.get("error") or d
    except (ValueError, AttributeError, KeyError, TypeError):
        msg = raw.decode("utf-8", "replace")
    return " ".join(str(msg).split())[:200] or "(no body)"


def message_content(data: Any, url: str) -> str:
    try:
        choice = data["choices"][0]
        message = choice["message"]
    except (KeyError, IndexError, TypeError):
        raise BackendError(f"malformed answer from {url}: no choices[0].message") from None
    if not isinstance(message, dict):
        raise BackendError(f"malformed answer from {url}: choices[0].message is not an object")
    if message.get("refusal"):
        raise BackendError(f"the model refused: {' '.join(str(message['refusal']).split())[:200]}")
    if choice.get("finish_reason") == "content_filter":
        raise BackendError("the model refused: its answer was stopped by the content filter")
    content = message.get("content")
    if not isinstance(content, str) or not content.strip():
        raise BackendError(f"the model at {url} gave an empty answer")
    return content
