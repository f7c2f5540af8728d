"""Per-run scores from results folders: ``summary.csv`` tables and ``metrics.csv`` run folders.

A results folder with a ``summary.csv`` (one row per run: ``task``, ``algo``, ``seed``,
``final_success``, ``fresh_success``, ...) is one experiment, named after the folder; its runs'
success curves are read from ``<folder>/<task>/<algo>/seed<N>/metrics.csv`` where present (an
``algo`` such as ``lgr2:rphi_on=reached,k=3`` lives in the folder ``lgr2+rphi_on=reached+k=3``).
A folder holding ``metrics.csv`` is one run (``.../<task>/<method>/seed<N>``); its final success
is the last ``eval/success_rate``, its fresh-episode success the ``fresh.json`` beside it
(``success_rate``) when that was measured at the run's last step. Any other folder is searched
one level down for experiments, and for run folders below it.
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SUCCESS_COLUMN = "eval/success_rate"
SCORES = ("final_success", "fresh_success")
SCORE_LABELS = {"final_success": "final success", "fresh_success": "fresh-episode success"}
_SEED_DIR = re.compile(r"^seed(\d+)$")
_NOT_METHOD = {"task", "seed", "steps", "seconds"}


class ResultsError(Exception):
    """A results path that does not exist or holds nothing to read; the message says which."""


@dataclass(frozen=True)
class Run:
    experiment: str
    task: str
    method: str
    seed: int
    final_success: float  # NaN when the table does not have it
    fresh_success: float
    steps: float = math.nan
    curve: Path | None = None  # the run's metrics.csv, where there is one

    def score(self, name: str) -> float:
        return float(getattr(self, name))


def method_folder(method: str) -> str:
    """The run-folder name of a summary's ``algo``: ``lgr2:a=1,b=2`` -> ``lgr2+a=1+b=2``."""
    return method.replace(":", "+").replace(",", "+")


def folder_method(folder: str) -> str:
    """The inverse of :func:`method_folder`: ``lgr2+a=1+b=2`` -> ``lgr2:a=1,b=2``."""
    head, _, rest = folder.partition("+")
    return f"{head}:{rest.replace('+', ',')}" if rest else head


def _float(raw: str | None) -> float:
    if raw is None or raw.strip() == "":
        return math.nan
    try:
        return float(raw)
    except ValueError:
        return math.nan


def read_curve(path: Path, column: str = SUCCESS_COLUMN) -> tuple[np.ndarray, np.ndarray]:
    """Steps and finite values of ``column`` in a metrics CSV, in step order (empty when none)."""
    points = []
    with Path(path).open(newline="") as f:
        for row in csv.DictReader(f):
            step, value = _float(row.get("step")), _float(row.get(column))
            if math.isfinite(step) and math.isfinite(value):
                points.append((step, value))
    points.sort()
    return np.array([p[0] for p in points]), np.array([p[1] for p in points])


def _method_of(row: dict[str, str], header: list[str]) -> str:
    if row.get("algo"):
        return row["algo"]
    # a table of one method's variants (e.g. a ``rphi_on`` column): the columns before ``seed``
    keys = [k for k in header[: header.index("seed")] if k not in _NOT_METHOD]
    return ",".join(f"{k}={row[k]}" for k in keys) or "run"


def _curve_for(folder: Path, task: str, method: str, raw: list[str], seed: int) -> Path | None:
    for name in (method_folder(method), *raw):
        path = folder / task / name / f"seed{seed}" / "metrics.csv"
        if path.is_file():
            return path
    return None


def read_summary(folder: Path) -> list[Run]:
    """The runs of one experiment folder's ``summary.csv``."""
    path = folder / "summary.csv"
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        header = list(reader.fieldnames or [])
        rows = list(reader)
    missing = {"task", "seed", "final_success"} - set(header)
    if missing:
        raise ResultsError(f"{path}: no {', '.join(sorted(missing))} column")
    runs = []
    for row in rows:
        method = _method_of(row, header)
        seed = int(float(row["seed"]))
        raw = [row[k] for k in header[: header.index("seed")] if k not in _NOT_METHOD]
        runs.append(
            Run(
                experiment=folder.name,
                task=row["task"],
                method=method,
                seed=seed,
                final_success=_float(row.get("final_success")),
                fresh_success=_float(row.get("fresh_success")),
                steps=_float(row.get("steps")),
                curve=_curve_for(folder, row["task"], method, raw, seed),
            )
        )
    return runs


def read_run_folder(folder: Path, experiment: str | None = None) -> Run:
    """One ``.../<task>/<method>/seed<N>`` folder with a ``metrics.csv``."""
    metrics = folder / "metrics.csv"
    match = _SEED_DIR.match(folder.name)
    seed = int(match.group(1)) if match else 0
    method_dir = folder.parent if match else folder
    steps, values = read_curve(metrics)
    last = float(steps[-1]) if len(steps) else math.nan
    fresh = math.nan
    fresh_path = folder / "fresh.json"
    if fresh_path.is_file():
        data = json.loads(fresh_path.read_text())
        if "success_rate" in data and float(data.get("step", last)) == last:
            fresh = float(data["success_rate"])
    return Run(
        experiment=experiment or method_dir.parent.parent.name,
        task=method_dir.parent.name,
        method=folder_method(method_dir.name),
        seed=seed,
        final_success=float(values[-1]) if len(values) else math.nan,
        fresh_success=fresh,
        steps=last,
        curve=metrics,
    )


def _run_folders(root: Path, experiment: str) -> list[Run]:
    return [
        read_run_folder(p.parent, experiment)
        for p in sorted(root.rglob("metrics.csv"))
        if _SEED_DIR.match(p.parent.name)
    ]


def _load_one(path: Path) -> Iterator[Run]:
    if not path.exists():
        raise ResultsError(f"{path} does not exist")
    if path.is_file():
        if path.name == "summary.csv":
            yield from read_summary(path.parent)
            return
        if path.name == "metrics.csv":
            yield read_run_folder(path.parent)
            return
        raise ResultsError(f"{path}: neither a summary.csv nor a metrics.csv")
    if (path / "summary.csv").is_file():
        yield from read_summary(path)
        return
    if (path / "metrics.csv").is_file():
        yield read_run_folder(path)
        return
    children = sorted(c for c in path.iterdir() if c.is_dir())
    experiments = [c for c in children if (c / "summary.csv").is_file()]
    if not experiments:
        yield from _run_folders(path, path.name)
        return
    for child in children:
        if child in experiments:
            yield from read_summary(child)
        else:
            yield from _run_folders(child, child.name)


def load_runs(paths: Iterable[str | Path]) -> list[Run]:
    """Every run under ``paths`` (experiment folders, their parent, run folders or CSV files).

    A run that two paths both name (same experiment, task, method and seed) is kept once.
    ResultsError when a path does not exist or nothing under it is a run."""
    out: dict[tuple[str, str, str, int], Run] = {}
    for raw in paths:
        path = Path(raw)
        found = list(_load_one(path))
        if not found:
            raise ResultsError(f"{path}: no summary.csv and no <task>/<method>/seed<N>/metrics.csv under it")
        for run in found:
            out.setdefault((run.experiment, run.task, run.method, run.seed), run)
    return list(out.values())


def task_labels(runs: list[Run]) -> dict[Run, str]:
    """The task a run is compared on: its task name when all runs come from one experiment,
    else ``<experiment>/<task>`` (experiments differ in their settings, so runs of one task
    from two experiments are not pooled)."""
    several = len({r.experiment for r in runs}) > 1
    return {r: f"{r.experiment}/{r.task}" if several else r.task for r in runs}


def score_table(runs: list[Run], score: str) -> dict[str, dict[str, np.ndarray]]:
    """method -> task -> the finite ``score`` values of its runs (seed order); cells without any
    finite value are left out."""
    labels = task_labels(runs)
    table: dict[str, dict[str, list[tuple[int, float]]]] = {}
    for run in runs:
        value = run.score(score)
        if math.isfinite(value):
            table.setdefault(run.method, {}).setdefault(labels[run], []).append((run.seed, value))
    return {
        m: {t: np.array([v for _, v in sorted(vals)]) for t, vals in sorted(tasks.items())}
        for m, tasks in sorted(table.items())
    }
