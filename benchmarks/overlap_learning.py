"""Does training on both cores learn like the serial loop? pick_place, flat SAC + HER + BC (l2r)
with demonstration starts, one run per mode and seed, compared at the same environment steps.

Modes: ``serial`` (the default loop) and ``both_cores`` (``overlap: true``: cycle k+1's episodes
collected in a thread during cycle k's updates, one cycle of policy lag; ``update_threads: 2``:
the update's critic and actor halves on two threads). Settings are docs/results/pick_place.md's
demonstration-start runs (cpu preset, ``demo_episodes=1``, ``demo_start_prob=0.5``, ``utd=0.1``,
an evaluation on 20 fixed episodes every ``--steps`` / 20 steps). Each run goes through
``lgr2 train`` into ``<runs>/<mode>/seed<N>/`` (resumable: rerun the same command after a kill);
``--jobs`` runs at once (the learning does not depend on how the runs share the cores: the
collector's lag is one cycle and the update's halves exchange weights at fixed update counts).
Then ``<results>/pick_place/<mode>/seed<N>/metrics.csv`` (each run's, with ``fresh.json``: its policy on
``--fresh`` held-out episodes, hier_compare's protocol), ``<results>/success.csv`` (one row per
evaluation step, every run's success, final block-goal distance and steps/s side by side) and
``<results>/summary.csv`` (per run: the first evaluation >= 0.8, the final and the fresh
success). ``--report`` only rebuilds those from finished runs (and the committed copies of runs whose
folders are gone).

    .venv/bin/python benchmarks/overlap_learning.py --steps 300000 --seeds 0 1 2 --jobs 6
"""

from __future__ import annotations

import argparse
import csv
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from hier_compare import first_step, fresh_success, read_fresh, write_fresh

from lgr2_ros.argtypes import at_least
from lgr2_ros.rl.training.metrics import write_rows

TASK = "pick_place"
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
    args = [str(lgr2), "train", "--task", TASK, "--algo", "l2r", "--seed", str(seed)]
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


def run_result(run: Path, copy: Path, fresh: int) -> tuple[list[dict[str, str]], dict] | None:
    """A run's metrics rows and fresh-episode result: a finished run is copied to ``copy`` (and
    its policy evaluated); a run whose folder is gone (runs end with the machine) is read from its
    committed copy; None for a run that is neither."""
    if (run / "policy" / "metadata.json").is_file():
        copy.mkdir(parents=True, exist_ok=True)
        shutil.copy(run / "metrics.csv", copy / "metrics.csv")
        held_out = fresh_success(run, TASK, fresh)
        write_fresh(copy, held_out)
        return read_rows(copy / "metrics.csv"), held_out
    if not (copy / "metrics.csv").is_file():
        return None
    rows = read_rows(copy / "metrics.csv")
    kept = read_fresh(copy, int(rows[-1]["step"]))
    return None if kept is None else (rows, kept)


def report(modes: list[str], seeds: list[int], runs: Path, results: Path, fresh: int) -> Path:
    """Each run's result (``run_result``) side by side in success.csv, and per run in
    summary.csv."""
    by_step: dict[int, dict[str, str]] = {}
    summary = []
    for mode in modes:
        for seed in seeds:
            run = runs / mode / f"seed{seed}"
            found = run_result(run, results / TASK / mode / f"seed{seed}", fresh)
            if found is None:
                print(f"overlap_learning: {run} has not finished", file=sys.stderr)
                continue
            rows, held_out = found
            success = [float(r["eval/success_rate"]) for r in rows]
            summary.append(
                {
                    "task": TASK,
                    "mode": mode,
                    "seed": seed,
                    "first_step_success_ge_0.8": first_step(rows, success, 0.8),
                    "final_step": rows[-1]["step"],
                    "final_success": success[-1],
                    "fresh_success": held_out["success_rate"],
                    "fresh_episodes": fresh,
                }
            )
            for row in rows:
                entry = by_step.setdefault(int(row["step"]), {"step": row["step"]})
                for col in COLUMNS:
                    entry[f"{mode}_s{seed}/{col.split('/')[-1]}"] = row.get(col, "")
    write_rows(results / "summary.csv", summary)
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
    parser.add_argument("--fresh", type=at_least(1), default=100, help="held-out episodes per finished run")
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
    print(report(args.modes, args.seeds, args.runs, args.results, args.fresh))
    return 0


if __name__ == "__main__":
    sys.exit(main())
