"""``lgr2 plot RUN_DIR...``: success-rate curves, mean and std across seeds (the paper's Figure 2).

A run folder ``.../<label>/seed<N>`` belongs to the curve ``<label>`` (so runs/<task>/<algo>/seed<N>
groups by algorithm); any other folder or CSV is its own curve. Seeds are aligned on the
evaluation steps they all share. A curve of few evaluations is drawn with a marker at each
(a run with one evaluation row is one marker, with its spread over seeds as an error bar).

Exit status: 0 with the PNG written; 2 when a run folder or CSV does not exist; 1 when a run
has nothing to draw (no value of the metric, or seeds that share no evaluation step). Either
error is one line on stderr.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import textwrap
from pathlib import Path

import numpy as np

FEW_POINTS = 25  # curves with at most this many evaluations get a marker at each


class PlotError(Exception):
    """A run that cannot be drawn: the message is the one line printed, ``code`` the exit status."""

    def __init__(self, message: str, code: int = 1) -> None:
        super().__init__(message)
        self.code = code


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", nargs="+", help="run folders (each with metrics.csv) or metrics CSV files")
    parser.add_argument("--out", default="success.png", help="PNG to write")
    parser.add_argument("--metric", default="eval/success_rate", help="CSV column to plot")
    parser.add_argument("--title", default=None, help="figure title (default: the metric's name)")


def _csv_path(path: Path) -> Path:
    if path.is_dir():
        csv_path = path / "metrics.csv"
        if not csv_path.is_file():
            raise PlotError(f"{path} is a folder without metrics.csv", 2)
        return csv_path
    if not path.exists():
        raise PlotError(f"{path} does not exist (a run folder with metrics.csv or a metrics CSV)", 2)
    return path


def read_curve(path: Path, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """Steps and values of ``metric`` in a run's CSV, in step order; rows without a finite value
    are skipped. PlotError when none is left."""
    csv_path = _csv_path(path)
    try:
        with csv_path.open(newline="") as f:
            reader = csv.DictReader(f)
            points = []
            for r in reader:
                raw, step = r.get(metric) or "", r.get("step") or ""
                if raw.strip() == "" or step.strip() == "":
                    continue
                value = float(raw)
                if math.isfinite(value):
                    points.append((float(step), value))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise PlotError(f"{csv_path}: cannot be read as a CSV ({e})", 2) from e
    except ValueError as e:
        raise PlotError(f"{csv_path}: a non-numeric step or {metric!r} value ({e})") from e
    if not points:
        raise PlotError(f"{csv_path} has no {metric!r} values to draw")
    points.sort()
    return np.array([s for s, _ in points]), np.array([v for _, v in points])


def group_label(path: Path) -> str:
    run = path if path.is_dir() else path.parent
    return run.parent.name if run.name.startswith("seed") else run.name


def aggregate(curves: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and std over seeds at the steps every seed has evaluated."""
    common = curves[0][0]
    for steps, _ in curves[1:]:
        common = np.intersect1d(common, steps)
    values = np.stack([v[np.searchsorted(s, common)] for s, v in curves])
    return common, values.mean(0), values.std(0)


def read_groups(runs: list[str], metric: str) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    groups: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for name in runs:
        path = Path(name)
        groups.setdefault(group_label(path), []).append(read_curve(path, metric))
    return groups


def render(groups: dict[str, list[tuple[np.ndarray, np.ndarray]]], metric: str, title: str | None):
    """The figure of the curves (one per group): lines with markers when they have few points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = {}
    for label, runs in sorted(groups.items()):
        steps, mean, std = aggregate(runs)
        if not len(steps):
            raise PlotError(f"the {len(runs)} seeds of {label!r} share no evaluation step: nothing to draw")
        curves[label] = (steps, mean, std, len(runs))
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for label, (steps, mean, std, seeds) in curves.items():
        few = len(steps) <= FEW_POINTS
        (line,) = ax.plot(
            steps,
            mean,
            marker="o" if few else None,
            ms=7 if len(steps) == 1 else 5,
            label=f"{label} ({seeds} seed{'s' if seeds > 1 else ''})",
        )
        if len(steps) == 1:
            ax.errorbar(steps, mean, yerr=std, fmt="none", ecolor=line.get_color(), capsize=4, alpha=0.6)
        else:
            ax.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.25)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(metric.split("/")[-1].replace("_", " "))
    if metric.endswith("success_rate"):
        ax.set_ylim(-0.04, 1.04)
    ax.set_title(textwrap.fill(title or metric, 64))  # long titles wrap, not clip
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def run(args: argparse.Namespace) -> int:
    try:
        fig = render(read_groups(args.runs, args.metric), args.metric, args.title)
    except PlotError as e:
        print(f"lgr2 plot: {e}", file=sys.stderr)
        return e.code
    import matplotlib.pyplot as plt

    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    plt.close(fig)
    print(args.out)
    return 0
