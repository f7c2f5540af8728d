"""CSV files of rows: one writer for the trainer's metrics and every benchmark's summary.

Rows may carry different keys (drift and update metrics appear only on some evaluations), so a
file's columns are the union of its rows' keys in first-seen order and a missing cell is empty.
A file is rewritten through a temporary file and a rename: a kill never leaves half of one.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable
from pathlib import Path


def write_rows(path: str | Path, rows: Iterable[dict], fields: list[str] | None = None) -> Path:
    """Write ``rows`` to ``path`` (atomically) under ``fields``, or the union of their keys."""
    path = Path(path)
    rows = list(rows)
    columns = fields if fields is not None else list(dict.fromkeys(k for r in rows for k in r))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, columns, restval="")
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)
    return path


class MetricsLog:
    """Wide CSV (one row per evaluation) that survives resume: rows past the checkpoint are dropped."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.fields: list[str] = []
        self.rows: list[dict] = []
        if path.exists():
            try:
                with path.open(newline="") as f:
                    reader = csv.DictReader(f)
                    self.fields = list(reader.fieldnames or [])
                    self.rows = list(reader)
            except (csv.Error, UnicodeDecodeError) as e:
                raise ValueError(
                    f"{path} is not a readable CSV ({e}); delete it or use another --out"
                ) from None

    def truncate(self, step: int) -> None:
        """Keep the rows up to ``step`` (a row without a readable step is dropped)."""
        self.rows = [r for r in self.rows if (s := _step(r)) is not None and s <= step]
        self._rewrite()

    def last_step(self) -> int | None:
        """The step of the last row that has a readable one (None without any)."""
        return next((s for r in reversed(self.rows) if (s := _step(r)) is not None), None)

    def append(self, row: dict) -> None:
        new = [k for k in row if k not in self.fields]
        self.rows.append(row)
        if new or not self.path.exists():
            self.fields += new
            self._rewrite()
            return
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, self.fields, restval="").writerow(row)

    def _rewrite(self) -> None:
        write_rows(self.path, self.rows, self.fields)


def _step(row: dict) -> int | None:
    try:
        return int(float(row.get("step") or ""))
    except (TypeError, ValueError, OverflowError):
        return None
