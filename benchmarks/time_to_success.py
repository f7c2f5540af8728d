"""Time to success on pick_place, the figure a user feels: one core's time until an evaluation on
the 20 fixed episodes reaches ``--target`` success, for ours (L2R and LGR2 as shipped) against
SB3 and SBX (SAC + HER), all with the same demonstration-start protocol.

Protocol, the same for every method: the task's one scripted demonstration (the run's seed picks
it, as ours does), half of the training episodes started from one of its states
(``demo_start_prob 0.5``), evaluation on the episodes seeded ``EVAL_SEED + i`` (i < 20), starting as
usual. Ours additionally learns from the demonstration itself (its BC loss and demonstration
buffer: what ships); SB3 and SBX take only the demonstration starts, since they have no such loss.

Settings: ours as shipped (the cpu preset, ``utd 0.1``, ``demo_episodes 1``, an evaluation every
15 000 steps); SB3 and SBX at rl-zoo's SAC + HER settings for the Fetch goal tasks (its
``FetchReach`` entry: gamma 0.95, learning rate 1e-3, batch 256, a 1M buffer, HER ``future`` with 4
goals, learning starts 1000, observations normalised; UTD 1) with 3x256 networks (ours; the zoo's
pick-and-place entry is TQC with 3x512), an evaluation every 5 000 steps (``--eval-every``).

Each run is one process pinned to one CPU (``--cpu``; torch at one thread, and the affinity is what
XLA obeys), so its process CPU time is its wall-clock on a core of its own: the time axis
(``time/cpu_s``) is CPU seconds spent training, evaluations left out, and several runs can share the
machine without changing it. A run stops at the first evaluation >= ``--target``, or when its CPU
time passes ``--cap-cpu-s``; it checkpoints every 4 evaluations (ours: every 2) and rerunning the
same command resumes it (SB3/SBX: model, replay buffer and normaliser; not bit for bit).

    .venv/bin/python benchmarks/time_to_success.py run --method l2r --seed 0 --cpu 0
    <a venv with lgr2_ros[sbx]>/bin/python benchmarks/time_to_success.py run --method sbx --seed 0 --cpu 1
    .venv/bin/python benchmarks/time_to_success.py report

``report`` copies each run's ``metrics.csv`` to ``<results>/pick_place/<method>/seed<N>/`` and writes
``<results>/summary.csv`` (per run: CPU seconds and steps to the target, or the success and time at
the cap) and ``<results>/success_vs_time.png`` from those copies.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from lgr2_ros.argtypes import at_least
from lgr2_ros.rl.training.metrics import write_rows

TASK = "pick_place"
OURS = ("l2r", "lgr2")
PEERS = ("sb3", "sbx")
DEMO_START_PROB = 0.5
EVAL_EPISODES = 20
OURS_SETTINGS = {
    "demo_episodes": 1,
    "demo_start_prob": DEMO_START_PROB,
    "utd": 0.1,
    "eval_episodes": EVAL_EPISODES,
}
OURS_EVAL_EVERY = 15_000
# rl-zoo's SAC + HER entry for the Fetch goal tasks, 3x256 networks (see the module docstring)
ZOO = {
    "gamma": 0.95,
    "learning_rate": 1e-3,
    "batch_size": 256,
    "buffer_size": 1_000_000,
    "learning_starts": 1000,
    "ent_coef": "auto",
    "train_freq": 1,
    "gradient_steps": 1,
}
NET = [256, 256, 256]
SUCCESS, CPU, WALL = "eval/success_rate", "time/cpu_s", "time/train_s"


def pin(cpu: int) -> None:
    """One core for the whole process (its threads inherit it) before torch or jax start pools."""
    os.sched_setaffinity(0, {cpu})
    os.environ["OMP_NUM_THREADS"] = "1"


def run_ours(args: argparse.Namespace, out: Path) -> dict:
    """Ours through the one trainer, evaluating as shipped (every 15 000 steps)."""
    from lgr2_ros.rl.core.config import make_config
    from lgr2_ros.rl.training.trainer import Trainer

    overrides = {
        **OURS_SETTINGS,
        "total_steps": args.max_steps,
        "eval_every_steps": OURS_EVAL_EVERY,
        "checkpoint_every_steps": 2 * OURS_EVAL_EVERY,
    }
    trainer = Trainer(
        TASK, args.method, args.seed, make_config("cpu", overrides), out, progress=True, tensorboard=False
    )
    try:
        # the trainer's own cap is wall-clock, never below the CPU time: stopping on it is conservative
        return trainer.train(target=args.target, max_seconds=args.cap_cpu_s - trainer.counters["train_s"])
    finally:
        trainer.close()


class PeerPolicy:
    """An SB3/SBX model as our evaluation's policy: normalise as in training, act deterministically."""

    def __init__(self, model, normalizer) -> None:
        self.model, self.normalizer = model, normalizer

    def reset(self) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        batch = self.normalizer.normalize_obs({k: np.asarray(v)[None] for k, v in obs.items()})
        action, _ = self.model.predict(batch, deterministic=True)
        return np.asarray(action)[0]


def run_peer(args: argparse.Namespace, out: Path) -> dict:
    """SB3 or SBX in chunks of ``--eval-every`` steps of their own ``learn``, evaluated between."""
    import torch
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    from tqdm import tqdm

    from lgr2_ros.envs import make as make_env
    from lgr2_ros.rl.core.evaluation import evaluate
    from lgr2_ros.rl.core.seeds import EVAL_SEED
    from lgr2_ros.rl.training.demo_starts import demo_starts

    torch.set_num_threads(1)
    method, seed, target, max_steps, eval_every = (
        args.method,
        args.seed,
        args.target,
        args.max_steps,
        args.eval_every,
    )
    if method == "sbx":
        import sbx

        learner = sbx.SAC
    else:
        import stable_baselines3

        learner = stable_baselines3.SAC
    model_path, replay_path, norm_path, state_path = (
        out / n for n in ("model.zip", "replay.pkl", "vecnormalize.pkl", "state.json")
    )
    base = make_env(TASK)
    venv = DummyVecEnv([lambda: demo_starts(base, 1, seed, DEMO_START_PROB)])
    resumed = state_path.is_file()
    if resumed:
        state = json.loads(state_path.read_text())
        venv = VecNormalize.load(str(norm_path), venv)
        model = learner.load(str(model_path), env=venv)
        model.load_replay_buffer(str(replay_path))
    else:
        state = {"steps": 0, "train_s": 0.0, "cpu_s": 0.0, "rows": []}
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=ZOO["gamma"])
        kwargs = dict(
            ZOO,
            replay_buffer_class=HerReplayBuffer,
            replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
            policy_kwargs={"net_arch": NET},
            seed=seed,
            verbose=0,
        )
        model = learner("MultiInputPolicy", venv, **kwargs)
    eval_env = make_env(TASK)
    policy = PeerPolicy(model, venv)

    def save_learner() -> None:
        model.save(str(model_path))
        model.save_replay_buffer(str(replay_path))
        venv.save(str(norm_path))

    rows: list[dict] = state["rows"]
    bar = tqdm(total=max_steps, initial=state["steps"], unit="step", desc=f"{method}/{TASK}/s{seed}")
    last_eval: dict = rows[-1] if rows else {}
    while state["steps"] < max_steps and state["cpu_s"] < args.cap_cpu_s:
        if rows and rows[-1][SUCCESS] >= target:
            break
        wall, cpu = time.perf_counter(), time.process_time()
        model.learn(eval_every, reset_num_timesteps=False, progress_bar=False)
        state["steps"] = int(model.num_timesteps)
        if state["steps"] % (4 * eval_every) == 0:
            save_learner()  # inside the timed block, as ours counts its checkpoints
        state["train_s"] += time.perf_counter() - wall
        state["cpu_s"] += time.process_time() - cpu
        venv.training = False
        result = evaluate(eval_env, policy, EVAL_EPISODES, EVAL_SEED)
        venv.training = True
        last_eval = {
            "step": state["steps"],
            "steps_per_s": round(eval_every / max(time.perf_counter() - wall, 1e-9), 2),
            WALL: round(state["train_s"], 1),
            CPU: round(state["cpu_s"], 1),
            SUCCESS: result["success_rate"],
            "eval/final_distance": round(result["final_distance"], 6),
        }
        rows.append(last_eval)
        write_rows(out / "metrics.csv", rows)
        if state["steps"] % (4 * eval_every) == 0:
            state_path.write_text(json.dumps(state))
        bar.update(eval_every)
        bar.set_postfix(success=f"{result['success_rate']:.2f}", cpu_s=f"{state['cpu_s']:.0f}")
    bar.close()
    save_learner()
    state_path.write_text(json.dumps(state))
    return last_eval


def first_at(rows: list[dict[str, str]], target: float) -> dict[str, str] | None:
    return next((r for r in rows if float(r[SUCCESS]) >= target), None)


def add_ratios(summary: list[dict]) -> None:
    """Each of our runs that reached the target, against the faster peer of the same seed: a peer
    still short of the target at its cap took longer than its cap, so the ratio over the cap is an
    upper bound; exact when the faster peer did reach it."""
    for row in summary:
        peers = [r for r in summary if r["algo"] in PEERS and r["seed"] == row["seed"]]
        if row["algo"] not in OURS or not row["reached"] or not peers:
            continue
        floor = min(peers, key=lambda r: float(r["cpu_s_to_target"] if r["reached"] else r["cpu_s_last"]))
        time_floor = float(floor["cpu_s_to_target"] if floor["reached"] else floor["cpu_s_last"])
        row["ratio_vs_faster_peer"] = round(float(row["cpu_s_to_target"]) / time_floor, 3)
        row["ratio_is"] = "exact" if floor["reached"] else "upper bound"
        row["faster_peer"] = f"{floor['algo']}/seed{floor['seed']}"


def report(runs: Path, results: Path, target: float) -> Path:
    """Copy every run's metrics.csv into ``results/<task>/<method>/seed<N>/`` (the layout ``lgr2
    report`` reads), then summarise and plot from the copies."""
    for metrics in sorted(runs.glob("*/seed*/metrics.csv")):
        copy = results / TASK / metrics.parent.parent.name / metrics.parent.name
        copy.mkdir(parents=True, exist_ok=True)
        shutil.copy(metrics, copy / "metrics.csv")
    curves: dict[str, list[dict[str, str]]] = {}
    for copy in sorted((results / TASK).glob("*/seed*/metrics.csv")):
        with copy.open(newline="") as f:
            curves[f"{copy.parent.parent.name}/{copy.parent.name}"] = list(csv.DictReader(f))
    if not curves:
        raise SystemExit(f"time_to_success: no metrics under {results} (nor runs under {runs})")
    summary = []
    for name, rows in curves.items():
        hit, last = first_at(rows, target), rows[-1]
        method, seed = name.split("/")
        summary.append(
            {
                "task": TASK,
                "algo": method,
                "seed": int(seed.removeprefix("seed")),
                "reached": hit is not None,
                "cpu_s_to_target": hit[CPU] if hit else "",
                "steps_to_target": hit["step"] if hit else "",
                "cpu_s_last": last[CPU],
                "steps_last": last["step"],
                "final_success": last[SUCCESS],
                "success_best": max(float(r[SUCCESS]) for r in rows),
            }
        )
    add_ratios(summary)
    write_rows(results / "summary.csv", summary)
    plot(curves, results / "success_vs_time.png", target)
    return results / "summary.csv"


def plot(curves: dict[str, list[dict[str, str]]], path: Path, target: float) -> None:
    """Success against CPU time (what a user waits for) and against env steps (what the learner
    needs), one colour per method and one line style per seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = sorted({name.split("/")[0] for name in curves})
    colours = {m: f"C{i}" for i, m in enumerate(methods)}
    styles = ("-", "--", ":", "-.")
    fig, (by_time, by_steps) = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for name, rows in curves.items():
        method, seed = name.split("/")
        look = {"color": colours[method], "linestyle": styles[int(seed.removeprefix("seed")) % 4]}
        success = [float(r[SUCCESS]) for r in rows]
        by_time.plot([float(r[CPU]) / 60 for r in rows], success, marker=".", label=name, **look)
        by_steps.plot([int(r["step"]) / 1000 for r in rows], success, marker=".", **look)
    for ax in (by_time, by_steps):
        ax.axhline(target, color="grey", linestyle=":", linewidth=1)
        ax.set_ylim(-0.02, 1.02)
    by_time.set_xlabel("minutes of one core spent training (process CPU time, evaluations left out)")
    by_steps.set_xlabel("thousands of environment steps")
    by_time.set_ylabel(f"success on {EVAL_EPISODES} fixed episodes")
    fig.suptitle(f"{TASK}, demonstration starts {DEMO_START_PROB}: time to {target:.1f} success")
    by_time.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", type=Path, default=Path("runs/time_to_success"))
    parser.add_argument("--results", type=Path, default=Path("results/time_to_success"))
    parser.add_argument("--target", type=at_least(0.0, float), default=0.8, help="success that ends a run")
    sub = parser.add_subparsers(dest="command", required=True)
    one = sub.add_parser("run", help="train one method on one core until the target or the cap")
    one.add_argument("--method", choices=[*OURS, *PEERS], required=True)
    one.add_argument("--seed", type=at_least(0), default=0)
    one.add_argument("--cpu", type=at_least(0), default=0, help="the CPU the run is pinned to")
    one.add_argument(
        "--cap-cpu-s", type=at_least(1), default=6 * 3600, help="CPU seconds of training at most"
    )
    one.add_argument(
        "--eval-every", type=at_least(1), default=5000, help="SB3/SBX: steps between evaluations"
    )
    one.add_argument("--max-steps", type=at_least(1), default=3_000_000, help="environment steps at most")
    sub.add_parser("report", help="summary.csv and success_vs_time.png from the runs there are")
    args = parser.parse_args()
    if args.command == "report":
        print(report(args.runs, args.results, args.target))
        return 0
    pin(args.cpu)
    out = args.runs / args.method / f"seed{args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    train = run_ours if args.method in OURS else run_peer
    last = train(args, out)
    finite = {k: v for k, v in last.items() if not (isinstance(v, float) and math.isnan(v))}
    print(json.dumps({**finite, "method": args.method, "seed": args.seed}))  # the run's seed, not the eval's
    return 0


if __name__ == "__main__":
    sys.exit(main())
