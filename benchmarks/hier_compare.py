"""The paper's comparison (Figures 2 and 3): methods x tasks x seeds under one budget, one CSV per run.

Every run goes through the core trainer (the same loop as ``lgr2 train``, resumable from its
checkpoint) into ``<runs>/<task>/<algo>/seed<N>/`` with its ``metrics.csv``; pick_place
gives every method the same single scripted demonstration (DAC always uses one; BC at the
lower level for the hierarchies, at the only level for l2r). Then one ``lgr2 plot`` PNG per
task and ``<results>/summary.csv`` (final and best success per run, mean subgoal distance
and reward drift where the method has them). Budget: ``--steps`` environment steps per
run; ``easy_maze`` is the learning test's maze (30 ticks, 64-wide nets, one episode per
cycle). ``--set KEY=VALUE`` overrides the config of every run: at the cpu preset's UTD 1 the
two-level methods train ~70 steps/s alone on one core of an AMX Xeon (bf16 matmuls; 20-35
when runs share the box); with ``--set utd=0.1`` (the paper's regime: 10 batches per episode)
~360 there, so a 300k-step maze run is ~15 min, and ~80-100 on an AVX-512 Xeon
without bf16 units (fp32), ~1 h. Run slices with --algos/--tasks/--seeds (resumable) and
``--jobs`` processes; ``--report`` rebuilds the summary and figures from the runs (success and
final goal distance vs steps per task, the HER ablation). ``--fresh N`` also evaluates every
finished run's exported policy on N episodes seeded from 2,000,000 on (the trainer's evaluation
set starts at 1,000,000; training episodes draw 32-bit hashed seeds), since the 20 evaluation
episodes of training are one small, fixed sample.

    .venv/bin/python benchmarks/hier_compare.py --tasks maze --steps 300000 --set utd=0.1 --jobs 2
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

from lgr2_ros.rl.core.config import parse_overrides
from lgr2_ros.rl.core.seeds import HELD_OUT_SEED
from lgr2_ros.rl.training.metrics import write_rows

METHODS = ("lgr2", "hier", "hac", "dac", "lgr2_no_her", "l2r")
TASKS = ("maze", "pick_place")
DEMO_TASKS = ("pick_place", "bin", "kitchen")
GOAL_SUCCESS = 0.8  # LGR2's success goal on maze and pick_place
FIRST_GOAL = f"first_step_success_ge_{GOAL_SUCCESS}"
EASY = {"hidden": 64, "batch_size": 128, "warmup_steps": 300}


def parse_method(spec: str) -> tuple[str, dict]:
    """``lgr2`` or ``lgr2:rphi_on=reached,subgoal_radius=0.1`` -> (algorithm, cfg.extra options);
    a variant's runs live in ``<runs>/<task>/<spec with ':' and ',' as '+'>/seed<N>``."""
    algo, _, options = spec.partition(":")
    if algo not in METHODS:
        raise SystemExit(f"hier_compare: unknown method {algo!r} in {spec!r}; choose from {METHODS}")
    return algo, parse_overrides(options.split(",")) if options else {}


def run_name(spec: str) -> str:
    return spec.replace(":", "+").replace(",", "+")


def run_dir(root: Path, task: str, spec: str, seed: int) -> Path:
    """Where one (task, method, seed) run lives under ``root`` (runs or results)."""
    return root / task / run_name(spec) / f"seed{seed}"


def train(task: str, spec: str, seed: int, steps: int, preset: str, runs: Path, overrides: dict) -> dict:
    import torch

    from lgr2_ros.rl.core.config import make_config
    from lgr2_ros.rl.training.trainer import Trainer

    torch.set_num_threads(1)
    algo, options = parse_method(spec)
    cfg = make_config(
        preset,
        {
            "total_steps": steps,
            "demo_episodes": 1 if task in DEMO_TASKS else 0,
            "eval_every_steps": max(steps // 20, 1000),
            "eval_episodes": 20,
            "checkpoint_every_steps": max(steps // 10, 2000),
            **overrides,
            "extra": {**overrides.get("extra", {}), **options},
        },
    )
    out = run_dir(runs, task, spec, seed)
    Trainer(task, algo, seed, cfg, out, progress=False, tensorboard=False).train()
    return summarise(out / "metrics.csv", task, spec, seed)


def train_easy(spec: str, seed: int, steps: int, runs: Path) -> dict:
    """The easy maze (the registered ``easy_maze`` task) with the learning test's settings, for every
    method: one episode per cycle, an evaluation every 600 steps."""
    import torch

    from lgr2_ros.rl.core.config import make_config
    from lgr2_ros.rl.training.trainer import Trainer

    torch.set_num_threads(1)
    algo, options = parse_method(spec)
    hierarchical = algo not in ("dac", "l2r")
    extra = {"k": 5, "high_updates_ratio": 0.5, **options} if hierarchical else options
    cfg = make_config(
        "cpu",
        {**EASY, "total_steps": steps, "eval_every_steps": 600, "episodes_per_cycle": 1, "extra": extra},
    )
    out = run_dir(runs, "easy_maze", spec, seed)
    Trainer("easy_maze", algo, seed, cfg, out, progress=False, tensorboard=False).train()
    return summarise(out / "metrics.csv", "easy_maze", spec, seed)


def last_step(path: Path) -> int | None:
    """The step of a run's last metrics row (0 without rows), None when it never started."""
    try:
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
    except FileNotFoundError:
        return None
    return int(rows[-1]["step"]) if rows else 0


def finished(grid: list[tuple[str, str, int]], runs: Path, steps: int) -> list[tuple[str, str, int]]:
    """The runs of the grid that reached ``steps``; the others are named on stderr and left out,
    so a grid trained in several sittings reports what is complete."""
    done = []
    for t, a, s in grid:
        run = run_dir(runs, t, a, s)
        at = last_step(run / "metrics.csv")
        if at is not None and at >= steps:
            done.append((t, a, s))
        else:
            print(
                f"left out {run}: {'not started' if at is None else f'at step {at}'} of {steps}",
                file=sys.stderr,
            )
    if not done:
        raise SystemExit(f"no run under {runs} reached {steps} steps")
    return done


def fresh_success(run: Path, task: str, episodes: int) -> float:
    """Success of the run's exported policy on ``episodes`` episodes seeded from HELD_OUT_SEED on.

    Cached in ``<run>/fresh.json`` under the policy's metadata digest (which covers its weights'
    digests), so a report re-evaluates only policies that changed."""
    from lgr2_ros.envs import make as make_env
    from lgr2_ros.rl.algos.registry import load_policy
    from lgr2_ros.rl.core.evaluation import evaluate
    from lgr2_ros.rl.core.policy_io import sha256

    key = f"{sha256(run / 'policy' / 'metadata.json')}:{episodes}:{HELD_OUT_SEED}"
    cache_path = run / "fresh.json"
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    if key not in cache:
        env = make_env(task)
        try:
            result = evaluate(env, load_policy(run / "policy", env, task), episodes, HELD_OUT_SEED)
        finally:
            env.close()
        cache[key] = result["success_rate"]
        cache_path.write_text(json.dumps(cache, indent=1))
    return cache[key]


def first_step(rows: list[dict], success: list[float], level: float) -> str:
    """The step of the first evaluation at or above ``level`` ("" if none): how soon, not just
    whether, a method gets there, which is what separates methods that all end near 1.0."""
    return next((r["step"] for r, v in zip(rows, success, strict=True) if v >= level), "")


def summarise(path: Path, task: str, algo: str, seed: int) -> dict:
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    success = [float(r["eval/success_rate"]) for r in rows]

    def mean(key: str) -> float | str:
        vals = [float(r[key]) for r in rows if r.get(key, "") != ""]
        return round(sum(vals) / len(vals), 4) if vals else ""

    return {
        "task": task,
        "algo": algo,
        "seed": seed,
        "steps": rows[-1]["step"],
        "final_success": success[-1],
        "best_success": max(success),
        "final_distance": float(rows[-1]["eval/final_distance"]),
        "first_step_success_ge_0.5": first_step(rows, success, 0.5),
        FIRST_GOAL: first_step(rows, success, GOAL_SUCCESS),
        "steps_per_s": mean("steps_per_s"),
        "subgoal_distance": mean("train/subgoal_distance"),
        "hi_reward_drift": mean("train/hi_reward_drift"),
        "fresh_success": "",
    }


def by_method(summary: list[dict]) -> list[dict]:
    """Mean and std over seeds of each (task, method): the README's table."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in summary:
        groups.setdefault((row["task"], row["algo"]), []).append(row)
    out = []
    for (task, algo), rows in groups.items():

        def stat(key: str, rows: list[dict] = rows) -> tuple[float | str, float | str]:
            vals = [float(r[key]) for r in rows if r[key] != ""]
            return (round(float(np.mean(vals)), 3), round(float(np.std(vals)), 3)) if vals else ("", "")

        final, best, dist = stat("final_success"), stat("best_success"), stat("final_distance")
        fresh = stat("fresh_success")
        out.append(
            {
                "task": task,
                "algo": algo,
                "seeds": len(rows),
                "final_mean": final[0],
                "final_std": final[1],
                "best_mean": best[0],
                "best_std": best[1],
                "final_per_seed": " / ".join(str(r["final_success"]) for r in rows),
                "first_ge_goal_per_seed": " / ".join(
                    f"{int(r[FIRST_GOAL]) // 1000}k" if r[FIRST_GOAL] else "never" for r in rows
                ),
                "final_distance_mean": dist[0],
                "final_distance_std": dist[1],
                "fresh_mean": fresh[0],
                "fresh_std": fresh[1],
                "steps_per_s": stat("steps_per_s")[0],
                "subgoal_distance": stat("subgoal_distance")[0],
                "hi_reward_drift": stat("hi_reward_drift")[0],
            }
        )
    return out


def print_tables(methods: list[dict], steps: int, fresh: int) -> None:
    """One markdown table per task, the README's columns (std over seeds)."""

    def cell(v: float | str, fmt: str) -> str:
        return "" if v == "" else format(v, fmt)

    for task in dict.fromkeys(m["task"] for m in methods):
        print(
            f"\n{task}\n\n| method | seeds | success at {steps // 1000}k (mean ± std) | best evaluation | "
            f"final per seed | {fresh or 'no'} fresh episodes | final distance (m) | steps/s | "
            f"subgoal distance | reward drift | first evaluation >= {GOAL_SUCCESS} |"
            "\n|---|---|---|---|---|---|---|---|---|---|---|"
        )
        for m in (m for m in methods if m["task"] == task):
            fresh_cell = f"{m['fresh_mean']:.2f} ± {m['fresh_std']:.2f}" if m["fresh_mean"] != "" else ""
            sub = cell(m["subgoal_distance"], ".3f")
            print(
                f"| `{m['algo']}` | {m['seeds']} | {m['final_mean']:.2f} ± {m['final_std']:.2f} | "
                f"{m['best_mean']:.2f} ± {m['best_std']:.2f} | {m['final_per_seed']} | {fresh_cell} | "
                f"{m['final_distance_mean']:.3f} | {cell(m['steps_per_s'], '.0f')} | "
                f"{sub + ' m' if sub else ''} | {cell(m['hi_reward_drift'], '.3f')} | "
                f"{m['first_ge_goal_per_seed']} |"
            )


def plot(run_dirs: list[Path], out: Path, title: str, metric: str = "eval/success_rate") -> None:
    """Curves of ``metric`` (mean and std over seeds) of these runs, through `lgr2 plot`."""
    cmd = [
        sys.executable,
        "-m",
        "lgr2_ros.cli",
        "plot",
        *map(str, run_dirs),
        "--out",
        str(out),
        "--title",
        title,
        "--metric",
        metric,
    ]
    subprocess.run(cmd, check=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--algos",
        nargs="+",
        default=list(METHODS),
        metavar="METHOD[:OPTION=VALUE,...]",
        help=f"methods ({', '.join(METHODS)}), each optionally with cfg.extra options, "
        "e.g. lgr2:rphi_on=reached",
    )
    p.add_argument("--tasks", nargs="+", default=list(TASKS), help="maze, pick_place, ... or easy_maze")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--preset", default="cpu")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config override for every run, YAML-typed (repeatable), e.g. --set utd=0.1",
    )
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--runs", default="runs/compare")
    p.add_argument("--results", default="results/hier_compare")
    p.add_argument("--report", action="store_true", help="no training: summary and plots of existing runs")
    p.add_argument(
        "--fresh",
        type=int,
        default=0,
        metavar="N",
        help="also evaluate each finished run's policy on N held-out episodes (column fresh_success)",
    )
    args = p.parse_args()
    runs, results = Path(args.runs), Path(args.results)
    overrides = parse_overrides(args.set)
    for spec in args.algos:
        parse_method(spec)
    results.mkdir(parents=True, exist_ok=True)
    grid = [(t, a, s) for t in args.tasks for a in args.algos for s in args.seeds]
    if args.report:
        grid = finished(grid, runs, args.steps)
        summary = [summarise(run_dir(runs, t, a, s) / "metrics.csv", t, a, s) for t, a, s in grid]
    else:
        with ProcessPoolExecutor(args.jobs) as pool:
            futures = [
                pool.submit(train_easy, a, s, args.steps, runs)
                if t == "easy_maze"
                else pool.submit(train, t, a, s, args.steps, args.preset, runs, overrides)
                for t, a, s in grid
            ]
            summary = [f.result() for f in futures]
    if args.fresh:
        for row in tqdm(summary, desc=f"fresh evaluation, {args.fresh} episodes per run"):
            run = run_dir(runs, row["task"], row["algo"], row["seed"])
            row["fresh_success"] = fresh_success(run, row["task"], args.fresh)
    write_rows(results / "summary.csv", summary)
    methods = by_method(summary)
    write_rows(results / "by_method.csv", methods)
    print_tables(methods, args.steps, args.fresh)
    for t, a, sd in grid:  # the per-run CSVs travel with the results (checkpoints stay in runs/)
        src = run_dir(runs, t, a, sd) / "metrics.csv"
        dest = run_dir(results, t, a, sd) / "metrics.csv"
        if src.resolve() != dest.resolve():
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dest)
    # the grid's --set overrides go in every title (e.g. demonstration starts, UTD)
    setting = ", ".join(f"{k}={v}" for k, v in overrides.items())
    setting = f" ({setting})" if setting else ""
    for task in args.tasks:
        task_runs = [run_dir(runs, t, a, s) for t, a, s in grid if t == task]
        plot(task_runs, results / f"{task}_success.png", f"{task}: success vs steps{setting}")
        plot(
            task_runs,
            results / f"{task}_final_distance.png",
            f"{task}: final distance to the goal (m){setting}",
            "eval/final_distance",
        )
        if {"lgr2", "lgr2_no_her"} <= set(args.algos):
            plot(
                [run_dir(runs, t, a, s) for t, a, s in grid if t == task and a in ("lgr2", "lgr2_no_her")],
                results / f"{task}_no_her.png",
                f"{task}: HER ablation{setting}",
            )


if __name__ == "__main__":
    main()
