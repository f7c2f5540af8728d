"""``lgr2 plot RUN_DIR...``: success-rate curves, mean and std across seeds (the paper's Figure 2).

A run folder ``.../<label>/seed<N>`` belongs to the curve ``<label>`` (so runs/<task>/<algo>/seed<N>
groups by algorithm); any other folder or CSV is its own curve. Seeds are aligned on the
evaluation steps they all share.
"""

from __future__ import annotations

import argparse
import csv
import textwrap
from pathlib import Path

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", nargs="+", help="run folders (each with metrics.csv) or metrics CSV files")
    parser.add_argument("--out", default="success.png", help="PNG to write")
    parser.add_argument("--metric", default="eval/success_rate", help="CSV column to plot")
    parser.add_argument("--title", default=None)


def read_curve(path: Path, metric: str) -> tuple[np.ndarray, np.ndarray]:
    csv_path = path / "metrics.csv" if path.is_dir() else path
    with csv_path.open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get(metric, "") != ""]
    if not rows:
        raise SystemExit(f"lgr2 plot: {csv_path} has no {metric!r} values")
    return np.array([float(r["step"]) for r in rows]), np.array([float(r[metric]) for r in rows])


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


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for name in args.runs:
        path = Path(name)
        groups.setdefault(group_label(path), []).append(read_curve(path, args.metric))
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for label, curves in sorted(groups.items()):
        steps, mean, std = aggregate(curves)
        ax.plot(steps, mean, label=f"{label} ({len(curves)} seed{'s' if len(curves) > 1 else ''})")
        ax.fill_between(steps, mean - std, mean + std, alpha=0.25)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(args.metric.split("/")[-1].replace("_", " "))
    if args.metric.endswith("success_rate"):
        ax.set_ylim(-0.02, 1.02)
    ax.set_title(textwrap.fill(args.title or args.metric, 64))  # long titles wrap, not clip
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    print(args.out)
    return 0
