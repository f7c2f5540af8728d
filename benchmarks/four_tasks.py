"""The four tasks side by side (the paper's Figures 2 and 3), from the committed results only.

Each task's comparison is its own experiment, run with ``hier_compare.py`` (or ``lgr2 sweep``)
under that task's protocol and budget and committed under ``results/``: its ``by_method.csv``
(mean and std over seeds, as ``hier_compare.py`` wrote it) and each run's ``metrics.csv``. This
script only reads them: one method x task table (success at the budget, fresh-episode success,
first evaluation >= 0.8, steps/s, wall-clock per run) and two figures, success against steps for
the six methods and LGR2 against its No-HER ablation, one panel per task (mean and std over
seeds). A task whose folder is missing is shown as not run.

    .venv/bin/python benchmarks/four_tasks.py
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
from matplotlib.ticker import FuncFormatter

from lgr2_ros.analysis import figures
from lgr2_ros.analysis.runs import read_curve

METHODS = ("lgr2", "hier", "hac", "dac", "lgr2_no_her", "l2r")
# the experiment that is each task's main comparison (see docs/results/<task>.md)
EXPERIMENTS = {
    "maze": "results/maze_layout",
    "pick_place": "results/demo_starts_long",
    "bin": "results/bin_grid",
    "kitchen": "results/kitchen_grid",
}


def by_method(folder: Path) -> dict[str, dict[str, str]]:
    path = folder / "by_method.csv"
    if not path.is_file():
        return {}
    with path.open(newline="") as f:
        return {row["algo"]: row for row in csv.DictReader(f)}


def seed_runs(folder: Path, task: str, method: str) -> list[Path]:
    return sorted((folder / task / method).glob("seed*/metrics.csv"))


def wall_hours(metrics: Path) -> float:
    """Training wall-clock of one run: each evaluation interval's steps over its steps/s."""
    steps, rate = read_curve(metrics, "steps_per_s")
    if not steps.size:
        return float("nan")
    gaps = np.diff(np.concatenate([[0.0], steps]))
    return float(np.sum(gaps / np.maximum(rate, 1e-9)) / 3600.0)


def _pm(row: dict[str, str], key: str) -> str:
    mean, std = row.get(f"{key}_mean", ""), row.get(f"{key}_std", "")
    if mean == "":
        return "-"
    return f"{float(mean):.2f} ± {float(std or 0):.2f}"


def cell(folder: Path, task: str, method: str, row: dict[str, str] | None) -> list[str]:
    if row is None:
        runs = seed_runs(folder, task, method)
        if not runs:
            return ["not run"] * 5
        last = max(int(read_curve(m)[0].max(initial=0)) for m in runs)
        return [f"unfinished ({len(runs)} run{'s' * (len(runs) > 1)}, up to {last // 1000}k)"] + ["-"] * 4
    walls = [wall_hours(m) for m in seed_runs(folder, task, method)]
    wall = f"{np.nanmean(walls):.1f} h" if walls and np.isfinite(walls).any() else "-"
    return [
        f"{_pm(row, 'final')} ({row['seeds']} × {row['steps_range']})",
        _pm(row, "fresh"),
        row.get("first_ge_goal_range") or "-",
        f"{float(row['steps_per_s']):.0f}" if row.get("steps_per_s") else "-",
        wall,
    ]


def table(experiments: dict[str, Path]) -> str:
    rows = {task: by_method(folder) for task, folder in experiments.items()}
    # each (task, method) once: its cell reads every run's metrics.csv for the wall-clock
    cells = {(t, m): cell(experiments[t], t, m, rows[t].get(m)) for t in experiments for m in METHODS}
    out = []
    for label, i in (
        ("success at the budget (mean ± std over seeds; seeds × steps)", 0),
        ("fresh-episode success (100 held-out episodes per run)", 1),
        ("first evaluation >= 0.8 (range over seeds)", 2),
        ("steps/s (mean over runs)", 3),
        ("wall-clock per run (mean)", 4),
    ):
        out += [f"**{label}**", "", "| method | " + " | ".join(experiments) + " |"]
        out.append("|---" * (len(experiments) + 1) + "|")
        for m in METHODS:
            out.append(f"| `{m}` | " + " | ".join(cells[t, m][i] for t in experiments) + " |")
        out.append("")
    return "\n".join(out)


def panels(experiments: dict[str, Path], methods: tuple[str, ...], out: Path, title: str) -> None:
    """One panel per task: each method's success curve, mean and std over its seeds."""
    colors = figures.method_colors(list(METHODS))
    fig = figures.figure(4.0 * len(experiments), 3.6)
    for j, (task, folder) in enumerate(experiments.items()):
        ax = fig.add_subplot(1, len(experiments), j + 1)
        for m in methods:
            curves = [read_curve(p) for p in seed_runs(folder, task, m)]
            curves = [c for c in curves if c[0].size]
            if not curves:
                continue
            # seeds evaluated at other steps (a run continued with a longer budget): each on
            # every step any seed was evaluated at, up to where all were
            end = min(s.max() for s, _ in curves)
            steps = np.unique(np.concatenate([s[s <= end] for s, _ in curves]))
            vals = np.stack([np.interp(steps, s, v) for s, v in curves])
            mean, std = vals.mean(axis=0), vals.std(axis=0)
            ax.plot(steps, mean, color=colors[m], lw=1.5, label=f"{m} ({len(curves)})")
            ax.fill_between(steps, mean - std, mean + std, color=colors[m], alpha=0.2, lw=0)
        ax.set_title(task if (folder / "by_method.csv").is_file() else f"{task} (not run)", fontsize=10)
        ax.set_xlabel("environment steps")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
        ax.set_ylim(-0.04, 1.04)
        ax.grid(alpha=0.3)
        if j == 0:
            ax.set_ylabel("evaluation success")
        if ax.lines:
            ax.legend(fontsize=7, loc="upper left")
        else:
            ax.set_xticks([])
            ax.text(0.5, 0.5, "no committed runs", ha="center", va="center", transform=ax.transAxes)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    out.write_bytes(figures.png(fig))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="docs/results/four_tasks.md", help="the markdown page written")
    p.add_argument("--figures", default="results/four_tasks", help="folder of the two PNGs")
    args = p.parse_args()
    experiments = {task: Path(folder) for task, folder in EXPERIMENTS.items()}
    fig_dir = Path(args.figures)
    fig_dir.mkdir(parents=True, exist_ok=True)
    panels(experiments, METHODS, fig_dir / "success.png", "six methods, one panel per task")
    panels(experiments, ("lgr2", "lgr2_no_her"), fig_dir / "no_her.png", "LGR2 and its No-HER ablation")
    page = Path(args.out)
    rel = Path("../" * (len(page.parent.parts))) / fig_dir
    text = "\n".join(
        [
            "<!-- written by benchmarks/four_tasks.py from the committed results; do not edit -->",
            "# The four tasks side by side",
            "",
            "Each column is that task's own comparison, with its protocol and budget (the task's page",
            "under docs/results/ says which). Machines and loads for the steps/s and wall-clock",
            "figures are stated on the task pages. The sources:",
            "",
            *(f"- {t}: `{f}`" for t, f in EXPERIMENTS.items()),
            "",
            table(experiments),
            f"![six methods, one panel per task]({rel / 'success.png'})",
            "",
            f"![LGR2 and its No-HER ablation]({rel / 'no_her.png'})",
            "",
        ]
    )
    page.write_text(text)
    print(f"wrote {page} and {fig_dir}/success.png, no_her.png")


if __name__ == "__main__":
    main()
