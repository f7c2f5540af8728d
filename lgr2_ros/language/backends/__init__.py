"""Translator backends: each turns the two prompt stages into text, nothing more.

``describe`` answers the motion-descriptor stage (instruction -> description), ``code``
the reward-coder stage (description -> program). Whatever a backend returns is parsed and
validated by the translator; no backend can produce RewardParams directly.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Protocol

from lgr2_ros.language.errors import BackendError
from lgr2_ros.language.prompts import Prompts

BACKENDS = ("rules", "openai", "llama_cpp")


class Backend(Protocol):
    name: str
    model: str

    def describe(self, prompts: Prompts, instruction: str) -> str: ...

    def code(self, prompts: Prompts, description: str) -> str: ...


class ChatBackend(ABC):
    """A backend that answers each stage by sending the filled prompt to a chat model."""

    name: str
    model: str

    @abstractmethod
    def chat(self, prompt: str) -> str:
        """The model's answer to one user message."""

    def describe(self, prompts: Prompts, instruction: str) -> str:
        return self.chat(prompts.describe(instruction))

    def code(self, prompts: Prompts, description: str) -> str:
        return self.chat(prompts.code(description))


def make_backend(name: str, **options: object) -> Backend:
    """Build a backend by name; options go to its constructor (model, base_url, ...)."""
    if name == "rules":
        from lgr2_ros.language.backends.rules import RulesBackend

        return RulesBackend()
    if name == "openai":
        from lgr2_ros.language.backends.openai import OpenAIBackend

        return OpenAIBackend(**options)  # type: ignore[arg-type]
    if name == "llama_cpp":
        from lgr2_ros.language.backends.llama_cpp import LlamaCppBackend

        return LlamaCppBackend(**options)  # type: ignore[arg-type]
    raise BackendError(f"unknown backend {name!r}; backends are {', '.join(BACKENDS)}")
