"""The two L2R prompt templates of each task, loaded from the share directory.

Each file starts with metadata lines beginning with ``#`` (at least ``# version: N``); they
are not sent to the model. The rest is the template: ``{instruction}`` in the motion
descriptor and ``{description}`` in the reward coder are replaced verbatim (plain string
replacement, so other braces in a prompt need no escaping). The sha256 of both files as
stored, recorded in every RewardParams, ties a translation to the exact prompts used.
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass
from pathlib import Path

from lgr2_ros.share import share_path
from lgr2_ros.world.tasks import language_spec as spec

STAGES = ("motion_descriptor", "reward_coder")
_VERSION = re.compile(r"^#\s*version:\s*(\S+)\s*$", re.MULTILINE)


@dataclass(frozen=True)
class Prompts:
    task: str
    motion_descriptor: str
    reward_coder: str
    version: str
    sha256: str

    def describe(self, instruction: str) -> str:
        """The stage-1 prompt: the motion descriptor filled with the user's instruction."""
        return self.motion_descriptor.replace("{instruction}", instruction.strip())

    def code(self, description: str) -> str:
        """The stage-2 prompt: the reward coder filled with the stage-1 description."""
        return self.reward_coder.replace("{description}", description.strip())


def _split(raw: str, path: Path) -> tuple[str, str]:
    lines = raw.split("\n")
    n = 0
    while n < len(lines) and lines[n].startswith("#"):
        n += 1
    m = _VERSION.search("\n".join(lines[:n]))
    if m is None:
        raise ValueError(f"{path}: the prompt has no '# version: N' header line")
    return m.group(1), "\n".join(lines[n:]).strip() + "\n"


_CACHE: dict[tuple[str | int, ...], Prompts] = {}


def load_prompts(task: str) -> Prompts:
    """Both templates of ``task``; re-read when a file changes (keyed by mtime and size)."""
    spec(task)
    paths = [share_path("prompts", task, f"{stage}.txt") for stage in STAGES]
    try:
        stats = [os.stat(p) for p in paths]
    except FileNotFoundError as e:
        raise FileNotFoundError(f"missing prompt file {e.filename}") from None
    key = (task, *(s.st_mtime_ns for s in stats), *(s.st_size for s in stats))
    cached = _CACHE.get(key)
    if cached is not None:
        return cached
    raws = [p.read_bytes() for p in paths]
    parts = [_split(r.decode("utf-8"), p) for r, p in zip(raws, paths, strict=True)]
    if parts[0][0] != parts[1][0]:
        raise ValueError(f"prompts of {task} disagree on the version: {parts[0][0]} vs {parts[1][0]}")
    digest = hashlib.sha256(raws[0] + b"\0" + raws[1]).hexdigest()
    prompts = Prompts(task, parts[0][1], parts[1][1], parts[0][0], f"sha256:{digest}")
    _CACHE[key] = prompts
    return prompts
