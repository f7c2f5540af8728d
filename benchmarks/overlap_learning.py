"""Does training on both cores learn like the serial loop? pick_place, flat SAC + HER + BC (l2r)
with demonstration starts, one run per mode and seed, compared at the same environment steps.

Modes: ``serial`` (the default loop) and ``both_cores`` (``overlap: true``: cycle k+1's episodes
collected in a thread during cycle k's updates, one cycle of policy lag; ``update_threads: 2``:
the update's critic and actor halves on two threads). Settings are docs/results/pick_place.md's
demonstration-start runs (cpu preset, ``demo_episodes=1``, ``demo_start_prob=0.5``, ``utd=0.1``,
an evaluation on 20 fixed episodes every ``--steps`` / 20 steps). Each run goes through
``lgr2 train`` into ``<runs>/<mode>/seed<N>/`` (resumable: rerun the same command after a kill);
``--jobs`` runs at once. Then ``<results>/<mode>/seed<N>.csv`` (each run's metrics.csv) and
``<results>/success.csv``: one row per evaluation step with every run's success, final
block-goal distance and steps/s side by side. ``--report`` only rebuilds those from finished
runs.

    .venv/bin/python benchmarks/overlap_learning.py --steps 300000 --seeds 0 --jobs 2
"""

from __future__ import annotations

import argparse
import csv
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from lgr2_ros.argtypes import at_least
from lgr2_ros.rl.training.metrics import write_rows

MODES: dict[str, list[str]] = {
    "serial": [],
    "both_cores": ["overlap=true", "update_threads=2"],
}
COMMON = ["demo_episodes=1", "demo_start_prob=0.5", "utd=0.1", "eval_episodes=20"]
COLUMNS = ("eval/success_rate", "eval/final_distance", "steps_per_s")


def command(mode: str, seed: int, steps: int, runs: Path) -> list[str]:
    sets = [
        *COMMON,
        f"eval_every_steps={max(steps // 20, 1000)}",
        f"checkpoint_every_steps={max(steps // 10, 2000)}",
    ]
    lgr2 = Path(sys.executable).with_name("lgr2")
    args = [str(lgr2), "train", "--task", "pick_place", "--algo", "l2r", "--seed", str(seed)]
    args += [
        "--steps",
        str(steps),
        "--out",
        str(runs / mode / f"seed{seed}"),
        "--no-progress",
        "--no-tensorboard",
    ]
    for item in [*sets, *MODES[mode]]:
        args += ["--set", item]
    return args


def train(mode: str, seed: int, steps: int, runs: Path) -> int:
    log = runs / mode / f"seed{seed}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as f:
        return subprocess.run(command(mode, seed, steps, runs), stdout=f, stderr=subprocess.STDOUT).returncode


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def report(modes: list[str], seeds: list[int], runs: Path, results: Path) -> Path:
    """Copy each run's metrics.csv to results and write the side-by-side success.csv."""
    by_step: dict[int, dict[str, str]] = {}
    for mode in modes:
        for seed in seeds:
            metrics = runs / mode / f"seed{seed}" / "metrics.csv"
            if not metrics.is_file():
                print(f"overlap_learning: no {metrics} yet", file=sys.stderr)
                continue
            (results / mode).mkdir(parents=True, exist_ok=True)
            shutil.copy(metrics, results / mode / f"seed{seed}.csv")
            for row in read_rows(metrics):
                entry = by_step.setdefault(int(row["step"]), {"step": row["step"]})
                for col in COLUMNS:
                    entry[f"{mode}_s{seed}/{col.split('/')[-1]}"] = row.get(col, "")
    out = results / "success.csv"
    write_rows(out, [by_step[s] for s in sorted(by_step)])
    return out


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=at_least(1), default=300_000, help="environment steps per run")
    parser.add_argument("--seeds", type=at_least(0), nargs="+", default=[0])
    parser.add_argument("--modes", nargs="+", choices=list(MODES), default=list(MODES))
    parser.add_argument("--jobs", type=at_least(1), default=2, help="runs at once")
    parser.add_argument("--runs", type=Path, default=Path("runs/overlap"))
    parser.add_argument("--results", type=Path, default=Path("results/overlap"))
    parser.add_argument("--report", action="store_true", help="only summarise the runs there are")
    args = parser.parse_args()
    if not args.report:
        todo = [(m, s) for s in args.seeds for m in args.modes]
        with ThreadPoolExecutor(args.jobs) as pool:
            codes = list(pool.map(lambda ms: train(*ms, args.steps, args.runs), todo))
        failed = [f"{m}/seed{s}" for (m, s), code in zip(todo, codes, strict=True) if code]
        if failed:
            print(f"overlap_learning: failed runs {failed} (logs under {args.runs})", file=sys.stderr)
            return 1
    print(report(args.modes, args.seeds, args.runs, args.results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
