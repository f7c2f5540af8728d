"""Argument types shared by every command line of the package (the ``lgr2`` subcommands and the
per-layer benchmarks), so a bad number is refused the same way everywhere. A leaf: stdlib only."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any


def at_least(low: float, kind: Callable[[str], Any] = int) -> Callable[[str], Any]:
    """An argparse ``type``: ``kind(text)``, refused below ``low`` (or when not a number)."""

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if kind is int else 'a number'}, got {text!r}"
            ) from None
        if not value >= low:  # NaN too
            raise argparse.ArgumentTypeError(f"must be at least {low:g}, got {text}")
        return value

    return parse
