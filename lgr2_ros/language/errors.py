"""One exception hierarchy for everything that can go wrong between an instruction and a reward.

Callers (the CLI, the language node) catch ``TranslationError`` and show ``str(err)``: every
message is one line that says what was wrong and, where it applies, on which line.
"""

from __future__ import annotations


class TranslationError(Exception):
    """Base class: the instruction or program cannot become reward parameters."""


class ParseError(TranslationError):
    """The reward-coder program is not a program of whitelisted calls with numeric literals."""

    def __init__(self, message: str, line: int | None = None) -> None:
        self.line = line
        self.reason = message
        super().__init__(f"line {line}: {message}" if line is not None else message)


class ValidationError(TranslationError):
    """The parameters are well formed but physically wrong (out of reach, inside a wall, ...)."""


class InstructionError(TranslationError):
    """The instruction cannot be read: no target, words that cannot be read, roles of points
    that cannot be told apart (the rules backend), or a description that refuses it."""


class BackendError(TranslationError):
    """A model backend failed: unreachable server, timeout, refusal, malformed answer, missing extra."""
