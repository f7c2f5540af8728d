"""The paper's comparison (Figures 2 and 3): methods x tasks x seeds under one budget, one CSV per run.

Every run goes through ``lgr2 sweep``'s engine (Ray tasks running the one Trainer, resumable
from their checkpoints; ``--jobs`` CPUs locally, or ``--address`` of a cluster) into
``<runs>/<task>/<algo>/seed<N>/`` with its ``metrics.csv``; pick_place gives every method the
same single scripted demonstration (DAC always uses one; BC at the lower level for the
hierarchies, at the only level for l2r). Then one ``lgr2 plot`` PNG per task and
``<results>/summary.csv`` (final and best success per run, mean subgoal distance and reward
drift where the method has them), ``by_method.csv`` (mean and std over seeds) and ``tables.md``
(the README's markdown tables), all three built from the files committed under ``<results>``:
each run's ``metrics.csv`` (copied from runs/) and ``fresh.json``. Budget: ``--steps``
environment steps per run; ``easy_maze`` is the learning test's maze (30 ticks, 64-wide nets,
one episode per cycle). ``--set KEY=VALUE`` overrides the config of every run: at the cpu
preset's UTD 1 the two-level methods train ~70 steps/s alone on one core of an AMX Xeon (bf16
matmuls; 20-35 when runs share the box); with ``--set utd=0.1`` (the paper's regime: 10 batches
per episode) ~360 there, so a 300k-step maze run is ~15 min, and ~80-100 on an AVX-512 Xeon
without bf16 units (fp32), ~1 h. Run slices with --algos/--tasks/--seeds (resumable);
``--report`` rebuilds the summaries and figures of the finished runs in runs/ (success and final
goal distance vs steps per task, the HER ablation). ``--fresh N`` also evaluates every finished
run's exported policy on N episodes seeded from 2,000,000 on (the trainer's evaluation set
starts at 1,000,000; training episodes draw 32-bit hashed seeds), since the 20 evaluation
episodes of training are one small, fixed sample; each run's result lands in
``<results>/<task>/<method>/seed<N>/fresh.json`` beside its metrics.csv. ``--rebuild`` needs
neither training nor runs/: it rebuilds the three summaries of ``--results`` from those
committed files. Every statistic is computed from the per-run values as measured and rounded
once: 4 decimals in the CSVs, 2 (success) or 3 (metres) in the tables.

    .venv/bin/python benchmarks/hier_compare.py --tasks maze --steps 300000 --set utd=0.1 --jobs 2
    .venv/bin/python benchmarks/hier_compare.py --rebuild --results results/hier_compare_maze
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from lgr2_ros.rl.core.config import parse_overrides
from lgr2_ros.rl.core.seeds import HELD_OUT_SEED
from lgr2_ros.rl.training import sweep
from lgr2_ros.rl.training.metrics import write_rows

METHODS = ("lgr2", "hier", "hac", "dac", "lgr2_no_her", "l2r")
TASKS = ("maze", "pick_place")
GOAL_SUCCESS = 0.8  # LGR2's success goal on maze and pick_place
FIRST_GOAL = f"first_step_success_ge_{GOAL_SUCCESS}"
EASY = {"hidden": 64, "batch_size": 128, "warmup_steps": 300}


def parse_method(spec: str) -> tuple[str, dict]:
    """``lgr2`` or ``lgr2:rphi_on=reached,subgoal_radius=0.1`` -> (algorithm, cfg.extra options), one
    of the paper's methods; a variant's runs live in ``<runs>/<task>/<method_dir(spec)>/seed<N>``."""
    try:
        algo, options = sweep.parse_method(spec)
    except ValueError as e:
        raise SystemExit(f"hier_compare: {e}") from None
    if algo not in METHODS:
        raise SystemExit(f"hier_compare: unknown method {algo!r} in {spec!r}; choose from {METHODS}")
    return algo, options


def run_dir(root: Path, task: str, spec: str, seed: int) -> Path:
    """Where one (task, method, seed) run lives under ``root`` (runs or results)."""
    return root / task / sweep.method_dir(spec) / f"seed{seed}"


def sweep_run(task: str, spec: str, seed: int, steps: int, preset: str, overrides: dict) -> sweep.Run:
    """One run of the grid. The easy maze takes the learning test's settings for every method (64-wide
    nets, one episode per cycle, an evaluation every 600 steps, k 5 for the hierarchies)."""
    if task != "easy_maze":
        return sweep.Run(task, spec, seed, steps, preset, overrides)
    algo, _ = parse_method(spec)
    extra = {"k": 5, "high_updates_ratio": 0.5} if algo not in ("dac", "l2r") else {}
    easy = {**EASY, "eval_every_steps": 600, "episodes_per_cycle": 1, "extra": extra}
    return sweep.Run(task, spec, seed, steps, "cpu", easy)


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


FRESH_JSON = "fresh.json"
FRESH_CACHE = "fresh_cache.json"
FIRST_HALF = "first_step_success_ge_0.5"
CSV_DECIMALS = 4  # summary.csv and by_method.csv; the tables round the unrounded values once


def fresh_success(run: Path, task: str, episodes: int) -> dict:
    """The run's exported policy on ``episodes`` episodes seeded from HELD_OUT_SEED on: a dict of
    success_rate, episodes, first_seed, step (the run's last metrics step) and the policy's
    metadata digest (which covers its weights' digests).

    Cached in ``<run>/fresh_cache.json`` under that digest (read from an older ``<run>/fresh.json``
    cache too), so a report re-evaluates only policies that changed; the dict is what
    ``write_fresh`` commits beside the run's copied metrics.csv."""
    from lgr2_ros.envs import make as make_env
    from lgr2_ros.rl.algos.registry import load_policy
    from lgr2_ros.rl.core.evaluation import evaluate
    from lgr2_ros.rl.core.policy_io import sha256

    digest = sha256(run / "policy" / "metadata.json")
    key = f"{digest}:{episodes}:{HELD_OUT_SEED}"
    cache_path, legacy = run / FRESH_CACHE, run / FRESH_JSON
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    if not cache and legacy.exists():
        old = json.loads(legacy.read_text())
        cache = {k: v for k, v in old.items() if ":" in k and isinstance(v, float)}
    if key not in cache:
        env = make_env(task)
        try:
            result = evaluate(env, load_policy(run / "policy", env, task), episodes, HELD_OUT_SEED)
        finally:
            env.close()
        cache[key] = result["success_rate"]
        cache_path.write_text(json.dumps(cache, indent=1))
    return {
        "success_rate": cache[key],
        "episodes": episodes,
        "first_seed": HELD_OUT_SEED,
        "step": last_step(run / "metrics.csv"),
        "policy_metadata_sha256": digest,
    }


def write_fresh(result_run: Path, fresh: dict) -> Path:
    """The fresh-episode result of one run, committed beside its metrics.csv."""
    path = result_run / FRESH_JSON
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(fresh, indent=1) + "\n")
    return path


def read_fresh(result_run: Path, step: int) -> dict | None:
    """The committed fresh result of a run, None without one or when it was measured at another
    step than the run's metrics.csv ends at (a policy that trained on since)."""
    path = result_run / FRESH_JSON
    if not path.exists():
        return None
    fresh = json.loads(path.read_text())
    if "success_rate" not in fresh:  # not a result (an older evaluation cache in a runs folder)
        return None
    if fresh.get("step") is not None and int(fresh["step"]) != step:
        print(f"left out {path}: measured at step {fresh['step']}, the run ends at {step}", file=sys.stderr)
        return None
    return fresh


def first_step(rows: list[dict], success: list[float], level: float) -> str:
    """The step of the first evaluation at or above ``level`` ("" if none): how soon, not just
    whether, a method gets there, which is what separates methods that all end near 1.0."""
    return next((r["step"] for r, v in zip(rows, success, strict=True) if v >= level), "")


def summarise(path: Path, task: str, algo: str, seed: int) -> dict:
    """One run's summary from its metrics.csv (and the fresh.json beside it), unrounded: means
    over evaluation rows keep full precision until written (``rounded``)."""
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    success = [float(r["eval/success_rate"]) for r in rows]

    def mean(key: str) -> float | str:
        vals = [float(r[key]) for r in rows if r.get(key, "") != ""]
        return sum(vals) / len(vals) if vals else ""

    fresh = read_fresh(path.parent, int(rows[-1]["step"]))
    return {
        "task": task,
        "algo": algo,
        "seed": seed,
        "steps": rows[-1]["step"],
        "final_success": success[-1],
        "best_success": max(success),
        "final_distance": float(rows[-1]["eval/final_distance"]),
        FIRST_HALF: first_step(rows, success, 0.5),
        FIRST_GOAL: first_step(rows, success, GOAL_SUCCESS),
        "steps_per_s": mean("steps_per_s"),
        "subgoal_distance": mean("train/subgoal_distance"),
        "hi_reward_drift": mean("train/hi_reward_drift"),
        "fresh_success": fresh["success_rate"] if fresh else "",
        "fresh_episodes": fresh["episodes"] if fresh else "",
    }


AS_MEASURED = ("final_success", "best_success", "final_distance", "fresh_success")


def rounded(rows: list[dict], decimals: int = CSV_DECIMALS) -> list[dict]:
    """Rows for a CSV: every computed float (a mean or std) rounded once, to ``decimals``; values
    read from a run's files (``AS_MEASURED``) are written as they were read."""
    return [
        {k: round(v, decimals) if isinstance(v, float) and k not in AS_MEASURED else v for k, v in r.items()}
        for r in rows
    ]


def kilo(step: int | str) -> str:
    return f"{int(step) // 1000}k"


def span(values: list[int | str]) -> str:
    """The range of per-seed steps ("195-240k"), with how many seeds never got there."""
    reached = sorted(int(v) for v in values if v != "")
    never = len(values) - len(reached)
    if not reached:
        return "never"
    lo, hi = kilo(reached[0]), kilo(reached[-1])
    text = lo if lo == hi else f"{lo[:-1]}-{hi}"
    return f"{text}, {never} never" if never else text


def by_method(summary: list[dict]) -> list[dict]:
    """Mean and std over seeds of each (task, method) from the per-run values as measured (std
    over seeds, numpy's population std); per-seed lists and step ranges come from the same rows."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in summary:
        groups.setdefault((row["task"], row["algo"]), []).append(row)
    out = []
    for (task, algo), rows in groups.items():

        def stat(key: str, rows: list[dict] = rows) -> tuple[float | str, float | str]:
            vals = [float(r[key]) for r in rows if r.get(key, "") != ""]
            return (float(np.mean(vals)), float(np.std(vals))) if vals else ("", "")

        final, best, dist = stat("final_success"), stat("best_success"), stat("final_distance")
        fresh = stat("fresh_success")
        firsts_goal = [r.get(FIRST_GOAL, "") for r in rows]
        firsts_half = [r.get(FIRST_HALF, "") for r in rows]
        out.append(
            {
                "task": task,
                "algo": algo,
                "seeds": len(rows),
                "steps_range": span([r["steps"] for r in rows]),
                "final_mean": final[0],
                "final_std": final[1],
                "best_mean": best[0],
                "best_std": best[1],
                "final_per_seed": " / ".join(str(float(r["final_success"])) for r in rows),
                "first_ge_goal_per_seed": " / ".join(kilo(v) if v != "" else "never" for v in firsts_goal),
                "first_ge_goal_range": span(firsts_goal),
                "first_ge_0.5_per_seed": " / ".join(kilo(v) if v != "" else "never" for v in firsts_half),
                "first_ge_0.5_range": span(firsts_half),
                "final_distance_mean": dist[0],
                "final_distance_std": dist[1],
                "fresh_mean": fresh[0],
                "fresh_std": fresh[1],
                "fresh_episodes": span_count([r.get("fresh_episodes", "") for r in rows]),
                "steps_per_s": stat("steps_per_s")[0],
                "subgoal_distance": stat("subgoal_distance")[0],
                "hi_reward_drift": stat("hi_reward_drift")[0],
            }
        )
    return out


def span_count(values: list[int | str]) -> str:
    """Episode counts of the seeds' fresh results: "100", "50-100", or "" without any."""
    counts = sorted({int(v) for v in values if v != ""})
    if not counts:
        return ""
    return str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"


def tables(methods: list[dict]) -> str:
    """One markdown table per task, the README's columns (mean ± std over seeds), each cell
    rounded once from ``by_method``'s unrounded statistics; labels come from the same rows."""

    def cell(v: float | str, fmt: str) -> str:
        return "" if v == "" else format(v, fmt)

    def pm(mean: float | str, std: float | str) -> str:
        return "" if mean == "" else f"{mean:.2f} ± {std:.2f}"

    out = []
    for task in dict.fromkeys(m["task"] for m in methods):
        rows = [m for m in methods if m["task"] == task]
        steps = " / ".join(dict.fromkeys(m["steps_range"] for m in rows))
        fresh = " / ".join(dict.fromkeys(m["fresh_episodes"] for m in rows if m["fresh_episodes"])) or "no"
        out.append(
            f"\n{task}\n\n| method | seeds | success at {steps} (mean ± std) | best evaluation | "
            f"final per seed | {fresh} fresh episodes | final distance (m) | steps/s | "
            f"subgoal distance | reward drift | first evaluation >= 0.5 | "
            f"first evaluation >= {GOAL_SUCCESS} |"
            "\n|---|---|---|---|---|---|---|---|---|---|---|---|"
        )
        for m in rows:
            sub = cell(m["subgoal_distance"], ".3f")
            out.append(
                f"| `{m['algo']}` | {m['seeds']} | {pm(m['final_mean'], m['final_std'])} | "
                f"{pm(m['best_mean'], m['best_std'])} | {m['final_per_seed']} | "
                f"{pm(m['fresh_mean'], m['fresh_std'])} | "
                f"{cell(m['final_distance_mean'], '.3f')} | {cell(m['steps_per_s'], '.0f')} | "
                f"{sub + ' m' if sub else ''} | {cell(m['hi_reward_drift'], '.3f')} | "
                f"{m['first_ge_0.5_range']} | {m['first_ge_goal_per_seed']} |"
            )
    return "\n".join(out) + "\n"


TABLES_HEADER = (
    "<!-- written by benchmarks/hier_compare.py from the per-run metrics.csv and fresh.json in this "
    "folder; mean ± std (population) over seeds, each cell rounded once -->\n"
)


def write_report(results: Path, grid: list[tuple[str, str, int]]) -> str:
    """summary.csv, by_method.csv and tables.md of ``grid`` from the committed per-run files under
    ``results`` (metrics.csv and fresh.json); returns the tables."""
    summary = [summarise(run_dir(results, t, a, s) / "metrics.csv", t, a, s) for t, a, s in grid]
    write_rows(results / "summary.csv", rounded(summary))
    methods = by_method(summary)
    write_rows(results / "by_method.csv", rounded(methods))
    text = tables(methods)
    (results / "tables.md").write_text(TABLES_HEADER + text)
    return text


def committed_grid(results: Path) -> list[tuple[str, str, int]]:
    """The runs of a results folder: the rows of its summary.csv, in order, whose metrics.csv is
    there; without a summary.csv, every ``<task>/<method>/seed<N>/metrics.csv``."""
    listing = results / "summary.csv"
    if listing.exists():
        with listing.open(newline="") as f:
            grid = [(r["task"], r["algo"], int(r["seed"])) for r in csv.DictReader(f)]
    else:
        grid = [
            (p.parts[-4], spec_name(p.parts[-3]), int(p.parts[-2].removeprefix("seed")))
            for p in sorted(results.glob("*/*/seed*/metrics.csv"))
        ]
    present = [(t, a, s) for t, a, s in grid if (run_dir(results, t, a, s) / "metrics.csv").exists()]
    for t, a, s in sorted(set(grid) - set(present)):
        print(f"left out {run_dir(results, t, a, s)}: no metrics.csv", file=sys.stderr)
    if not present:
        raise SystemExit(f"no run with a metrics.csv under {results}")
    return present


def adopt_listed_fresh(results: Path, episodes: int) -> list[Path]:
    """Give every run whose fresh_success summary.csv lists, but that has no fresh.json, its
    fresh.json (``episodes`` episodes from HELD_OUT_SEED, at the listed step; the policy's
    digest unknown), so the committed per-run files carry every result the summary held.
    Without ``episodes`` (0) such a run stops the rebuild rather than lose its value."""
    listing = results / "summary.csv"
    if not listing.exists():
        return []
    with listing.open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("fresh_success", "") != ""]
    pending = [
        r for r in rows if not (run_dir(results, r["task"], r["algo"], int(r["seed"])) / FRESH_JSON).exists()
    ]
    if pending and not episodes:
        raise SystemExit(
            f"{listing} lists fresh_success for {len(pending)} runs without a {FRESH_JSON}: "
            "--fresh N names the episodes they were measured on"
        )
    return [
        write_fresh(
            run_dir(results, r["task"], r["algo"], int(r["seed"])),
            {
                "success_rate": float(r["fresh_success"]),
                "episodes": int(r.get("fresh_episodes") or episodes),
                "first_seed": HELD_OUT_SEED,
                "step": int(r["steps"]),
                "policy_metadata_sha256": None,
            },
        )
        for r in pending
    ]


def spec_name(folder: str) -> str:
    """The method spec of a run folder name (``sweep.method_dir`` reversed): lgr2+a=1+b=2 -> lgr2:a=1,b=2."""
    algo, _, options = folder.partition("+")
    return f"{algo}:{options.replace('+', ',')}" if options else algo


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
    p.add_argument("--jobs", type=int, default=1, help="CPUs of the local Ray instance (one run per CPU)")
    p.add_argument("--address", default=None, help="join this Ray cluster instead (see lgr2 sweep)")
    p.add_argument("--runs", default="runs/compare")
    p.add_argument("--results", default="results/hier_compare")
    p.add_argument("--report", action="store_true", help="no training: summary and plots of existing runs")
    p.add_argument(
        "--rebuild",
        action="store_true",
        help="no training, no runs folder: summary.csv, by_method.csv and tables.md of --results from its "
        "committed per-run metrics.csv and fresh.json (the runs its summary.csv lists; with --fresh N, "
        "a fresh_success listed without a fresh.json is written to one as measured on N episodes)",
    )
    p.add_argument(
        "--fresh",
        type=int,
        default=0,
        metavar="N",
        help="also evaluate each finished run's policy on N held-out episodes (fresh.json beside each "
        "run's metrics.csv under --results, column fresh_success)",
    )
    args = p.parse_args()
    runs, results = Path(args.runs), Path(args.results)
    if args.rebuild:
        grid = committed_grid(results)
        for path in adopt_listed_fresh(results, args.fresh):
            print(f"wrote {path} from {results / 'summary.csv'}", file=sys.stderr)
        print(write_report(results, grid), end="")
        return
    overrides = parse_overrides(args.set)
    for spec in args.algos:
        parse_method(spec)
    results.mkdir(parents=True, exist_ok=True)
    grid = [(t, a, s) for t in args.tasks for a in args.algos for s in args.seeds]
    if args.report:
        grid = finished(grid, runs, args.steps)
    else:
        todo = [sweep_run(t, a, s, args.steps, args.preset, overrides) for t, a, s in grid]
        done = sweep.run_sweep(todo, runs, address=args.address, num_cpus=args.jobs)
        if done["failed"]:
            raise SystemExit(f"hier_compare: {done['failed']} of {done['runs']} runs failed (see above)")
    for t, a, sd in grid:  # the per-run CSVs travel with the results (checkpoints stay in runs/)
        src = run_dir(runs, t, a, sd) / "metrics.csv"
        dest = run_dir(results, t, a, sd) / "metrics.csv"
        if src.resolve() != dest.resolve():
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dest)
    if args.fresh:
        for t, a, sd in tqdm(grid, desc=f"fresh evaluation, {args.fresh} episodes per run"):
            fresh = fresh_success(run_dir(runs, t, a, sd), t, args.fresh)
            write_fresh(run_dir(results, t, a, sd), fresh)
    print(write_report(results, grid), end="")  # from the committed files, not from runs/
    # the grid's --set overrides go in every title (e.g. demonstration starts, UTD)
    setting = ", ".join(f"{k}={v}" for k, v in overrides.items())
    setting = f" ({setting})" if setting else ""
    for task in args.tasks:
        task_runs = [run_dir(results, t, a, s) for t, a, s in grid if t == task]
        plot(task_runs, results / f"{task}_success.png", f"{task}: success vs steps{setting}")
        plot(
            task_runs,
            results / f"{task}_final_distance.png",
            f"{task}: final distance to the goal (m){setting}",
            "eval/final_distance",
        )
        if {"lgr2", "lgr2_no_her"} <= set(args.algos):
            plot(
                [run_dir(results, t, a, s) for t, a, s in grid if t == task and a in ("lgr2", "lgr2_no_her")],
                results / f"{task}_no_her.png",
                f"{task}: HER ablation{setting}",
            )


if __name__ == "__main__":
    main()
