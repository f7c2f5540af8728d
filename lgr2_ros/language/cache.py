"""Disk cache of model answers, so that an evaluation replays a translation exactly.

Keyed by (backend, model, prompt hash, task, instruction): a changed prompt or model misses.
Each entry is one small JSON file holding both stage answers as the model wrote them (the
parser runs again on replay, so a cached bad answer fails the same way it did live).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path


def default_dir() -> Path:
    env = os.environ.get("LGR2_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "lgr2" / "translations"


class AnswerCache:
    def __init__(self, directory: Path | str | None = None) -> None:
        self.directory = Path(directory) if directory is not None else default_dir()

    @staticmethod
    def key(backend: str, model: str, prompt_hash: str, task: str, instruction: str) -> str:
        blob = json.dumps([backend, model, prompt_hash, task, instruction], ensure_ascii=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def _path(self, key: str) -> Path:
        return self.directory / f"{key}.json"

    def get(self, key: str) -> tuple[str, str] | None:
        """(description, program) of a cached translation, or None (unreadable entries miss)."""
        try:
            d = json.loads(self._path(key).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if (
            not isinstance(d, dict)
            or not isinstance(d.get("description"), str)
            or not isinstance(d.get("program"), str)
        ):
            return None
        return d["description"], d["program"]

    def put(self, key: str, description: str, program: str, meta: dict[str, str]) -> None:
        """Write atomically (temp file + rename), so concurrent evaluations never see half an entry."""
        self.directory.mkdir(parents=True, exist_ok=True)
        path = self._path(key)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({**meta, "description": description, "program": program}, indent=1))
        tmp.replace(path)
