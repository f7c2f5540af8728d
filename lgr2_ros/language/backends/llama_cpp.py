"""The ``llama_cpp`` backend: an in-process GGUF model through llama-cpp-python (optional extra).

llama-cpp-python has no wheel for this platform; it compiles from source. On the Xeons with
AMX that this project targets it must be built without the native/AMX paths, or it
segfaults:

    CMAKE_ARGS="-DGGML_NATIVE=OFF -DGGML_AMX_TILE=OFF -DGGML_AMX_INT8=OFF" \
        pip install --no-binary llama-cpp-python llama-cpp-python

The model file is given by the user (``model_path`` or LGR2_GGUF_MODEL); a 0.5B instruct
GGUF answers at about 17 tokens/s on 2 threads. Decoding is greedy (temperature 0) with a
fixed seed, so the same prompt gives the same answer.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import Any

from lgr2_ros.language.backends import ChatBackend
from lgr2_ros.language.backends.openai import SYSTEM, message_content
from lgr2_ros.language.errors import BackendError

BUILD_HINT = (
    'CMAKE_ARGS="-DGGML_NATIVE=OFF -DGGML_AMX_TILE=OFF -DGGML_AMX_INT8=OFF" '
    "pip install --no-binary llama-cpp-python llama-cpp-python"
)


class LlamaCppBackend(ChatBackend):
    name = "llama_cpp"

    def __init__(
        self,
        model_path: str | None = None,
        n_ctx: int = 4096,
        n_threads: int | None = None,
        temperature: float = 0.0,
        max_tokens: int = 512,
        seed: int = 0,
    ) -> None:
        path = model_path or os.environ.get("LGR2_GGUF_MODEL")
        if not path:
            raise BackendError("the llama_cpp backend needs a GGUF file: --model-path or LGR2_GGUF_MODEL")
        try:
            llama_cpp = importlib.import_module("llama_cpp")
        except ImportError:
            raise BackendError(f"the llama_cpp backend needs llama-cpp-python: {BUILD_HINT}") from None
        p = Path(path)
        if not p.is_file():
            raise BackendError(f"GGUF model file {p} does not exist")
        # File name and size identify the model in the answer cache.
        self.model = f"{p.name}:{p.stat().st_size}"
        self.temperature = temperature
        self.max_tokens = max_tokens
        self._llm: Any = llama_cpp.Llama(
            model_path=str(p), n_ctx=n_ctx, n_threads=n_threads or os.cpu_count(), seed=seed, verbose=False
        )

    def chat(self, prompt: str) -> str:
        try:
            out = self._llm.create_chat_completion(
                messages=[{"role": "system", "content": SYSTEM}, {"role": "user", "content": prompt}],
                temperature=self.temperature,
                max_tokens=self.max_tokens,
            )
        except (RuntimeError, ValueError) as e:
            raise BackendError(f"llama.cpp failed: {e}") from None
        return message_content(out, self.model)
