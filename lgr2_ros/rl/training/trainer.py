"""The training loop: cycles of episode collection and gradient updates, with evaluation,
metrics, atomic checkpoints and exact resume.

A cycle collects ``episodes_per_cycle`` episodes, then takes ``utd`` updates per collected
step (fractions carry over) or a fixed ``updates_per_cycle``. Episodes are whole, so a run
takes ``total_steps`` rounded up to the end of the episode that reaches it: the last cycle
collects no episode beyond that one (a finished run given more steps continues from there).
Training episode i is reset with a seed derived from (seed, i), and checkpoints are taken
only between cycles, so the checkpoint (algorithm state, RNG states, counters) is the whole
state: a run killed at any moment and resumed from its last checkpoint continues bit for
bit as if never stopped. Evaluation runs the deterministic policy on a fixed set of seeded
episodes in its own environment and touches no training RNG.

``overlap: true`` collects cycle k+1's episodes in a thread while cycle k's updates run
(``collector.py``: the policy lag, what stays deterministic); checkpoints are still taken between
cycles and then also hold the collector's generators and its finished, not yet stored, episodes.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from lgr2_ros.envs import make as make_env
from lgr2_ros.envs.limits import ControllerLimits, LimitConfig
from lgr2_ros.envs.sim_to_real import SimToReal, SimToRealOptions
from lgr2_ros.rl.algos.base import Algorithm
from lgr2_ros.rl.algos.registry import algorithm_class
from lgr2_ros.rl.core.allocator import tune_allocator
from lgr2_ros.rl.core.config import Config, changed_keys, save_config
from lgr2_ros.rl.core.evaluation import evaluate
from lgr2_ros.rl.core.seeds import EVAL_SEED
from lgr2_ros.rl.training.collector import Block, Collector, Overlappable, episode_seed
from lgr2_ros.rl.training.demo_starts import DemoStarts, demo_starts
from lgr2_ros.rl.training.metrics import MetricsLog

CHECKPOINT = "checkpoint.pt"
METRICS_CSV = "metrics.csv"
# A progress bar on a terminal redraws as tqdm likes; one written to a file (nohup, a Ray worker's
# log, CI) at most once a minute, so the log keeps readable progress lines instead of a redraw
# every half second for hours.
LOG_BAR_INTERVAL_S = 60.0


def bar_interval() -> float:
    """tqdm's ``mininterval`` for a bar on stderr."""
    return 0.1 if sys.stderr.isatty() else LOG_BAR_INTERVAL_S


# Config keys a resumed run may change (more steps, other logging cadence, other thread count).
RESUMABLE_CHANGES = {"total_steps", "eval_every_steps", "eval_episodes", "checkpoint_every_steps", "threads"}
CHECKPOINT_KEYS = ("task", "algo", "seed", "config", "counters", "window", "last_eval", "torch_rng", "state")


def atomic_torch_save(obj: object, path: Path) -> None:
    """Write to a temporary file in the same folder, then rename: a kill never leaves half a file."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    os.close(fd)
    try:
        torch.save(obj, tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _check_overlap(algo: str, env_factory: Callable[[], gym.Env] | None) -> None:
    if env_factory is not None:
        raise ValueError("overlap steps the trainer's own simulator in a thread, not an env_factory")
    if not issubclass(algorithm_class(algo), Overlappable):
        raise ValueError(
            f"overlap is not available for {algo!r}: it collects with a copy of one SAC actor "
            "(algorithms sac and l2r); the hierarchies and DAC store more than a flat episode"
        )


class Trainer:
    def __init__(
        self,
        task: str,
        algo: str,
        seed: int,
        cfg: Config,
        out_dir: str | Path,
        progress: bool = True,
        tensorboard: bool = True,
        env_factory: Callable[[], gym.Env] | None = None,
    ) -> None:
        self.task, self.algo_name, self.seed, self.cfg = task, algo, seed, cfg
        self.out = Path(out_dir)
        self.progress, self.tensorboard = progress, tensorboard
        torch.set_num_threads(cfg.threads)
        tune_allocator()
        torch.manual_seed(seed)
        if cfg.overlap:
            _check_overlap(algo, env_factory)
        # env_factory (e.g. the ROS graph): one environment; evaluations run between its episodes
        try:
            self.env = env_factory() if env_factory is not None else make_env(task)
            self.eval_env = self.env if env_factory is not None else make_env(task)
        except gym.error.Error as e:  # an unknown or unregistered gymnasium id
            raise ValueError(f"task {task!r}: {e}") from None
        if cfg.controller_limits:  # the clamp is part of the arm: every episode acts through it
            limits = LimitConfig.for_task(task)
            self.env = ControllerLimits(self.env, limits)
            self.eval_env = self.env if env_factory is not None else ControllerLimits(self.eval_env, limits)
        self.algo: Algorithm = algorithm_class(algo)(self.env, task, cfg, seed)
        # training episodes only; evaluation and the algorithm's own demonstrations start as usual
        self.train_env: gym.Env = self.env
        # With sim_to_real, evaluations face the training episodes' faults (eval/success_rate, what
        # the run optimizes: scored on the truth alone, a policy trained for a camera's latency read
        # 0.00 while it succeeded on 0.6 of camera-like episodes) and the truth beside them
        # (eval/truth_success_rate, the figure deployment on the lockstep graph compares with).
        self.truth_env: gym.Env | None = None
        if cfg.sim_to_real:
            opts = SimToRealOptions.from_dict(cfg.sim_to_real)
            self.train_env = SimToReal(self.env, opts)
            self.truth_env, self.eval_env = self.eval_env, SimToReal(self.eval_env, opts)
        if cfg.demo_start_prob > 0:
            self.train_env = demo_starts(
                self.env, max(1, cfg.demo_episodes), seed, cfg.demo_start_prob, into=self.train_env
            )
        self.counters = {
            "steps": 0,
            "episodes": 0,
            "cycles": 0,
            "update_credit": 0.0,
            "next_eval": cfg.eval_every_steps,
            "next_checkpoint": cfg.checkpoint_every_steps,
            "train_s": 0.0,
            "cpu_s": 0.0,
        }
        self.window: dict[str, list[float]] = {}
        self.last_eval: dict = {}
        self.collector: Collector | None = None
        self.pending: Block = []  # overlap: episodes collected for the next cycle, not yet stored
        if cfg.overlap:
            self.collector = Collector(self.algo, self.train_env, cfg, seed)
        self.out.mkdir(parents=True, exist_ok=True)  # only now: a refused run leaves no folder behind
        self.log = MetricsLog(self.out / METRICS_CSV)
        if (self.out / CHECKPOINT).exists():
            self.load_checkpoint()
        else:
            self.log.truncate(-1)
        save_config(cfg, self.out / "config.yaml")

    # ---- checkpoints ------------------------------------------------------------------------------
    def checkpoint(self) -> None:
        atomic_torch_save(
            {
                "task": self.task,
                "algo": self.algo_name,
                "seed": self.seed,
                "config": self.cfg.to_dict(),
                "counters": dict(self.counters),
                "window": self.window,
                "last_eval": self.last_eval,
                "torch_rng": torch.get_rng_state(),
                "state": self.algo.state_dict(),
                **self._collector_state(),
            },
            self.out / CHECKPOINT,
        )

    def _collector_state(self) -> dict:
        if self.collector is None:
            return {}
        return {"collector": self.collector.state_dict(), "pending": self.pending}

    def load_checkpoint(self) -> None:
        path = self.out / CHECKPOINT
        try:
            ckpt = torch.load(path, map_location="cpu", weights_only=False)
            missing = [k for k in CHECKPOINT_KEYS if k not in ckpt]
        except Exception as exc:  # truncated, not a torch file, unpickling junk: all the same to a user
            raise ValueError(
                f"{path} is corrupt or not a checkpoint ({type(exc).__name__} while loading it); "
                "delete it to start the run again, or use another --out"
            ) from None
        if missing:
            raise ValueError(f"{path} is not a checkpoint of this trainer (no {', '.join(missing)})")
        for key, mine in (("task", self.task), ("algo", self.algo_name), ("seed", self.seed)):
            if ckpt[key] != mine:
                raise ValueError(
                    f"{self.out / CHECKPOINT} is a run with {key}={ckpt[key]!r}, not {mine!r}; "
                    "use another --out"
                )
        changed = changed_keys(ckpt["config"], self.cfg) - RESUMABLE_CHANGES
        if changed:
            raise ValueError(
                f"{self.out / CHECKPOINT} was trained with different settings for {sorted(changed)}"
            )
        try:
            self.algo.load_state_dict(ckpt["state"])
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise ValueError(f"{path} does not fit this run ({type(exc).__name__}: {exc})") from None
        self.counters = {"train_s": 0.0, "cpu_s": 0.0, **ckpt["counters"]}  # older runs: no clocks
        self.window, self.last_eval = ckpt["window"], ckpt["last_eval"]
        torch.set_rng_state(ckpt["torch_rng"])
        if self.collector is not None:
            self.collector.load_state_dict(ckpt["collector"])
            self.pending = ckpt["pending"]
        self.log.truncate(self.counters["steps"])

    # ---- one cycle --------------------------------------------------------------------------------
    def _record(self, values: dict[str, float]) -> None:
        for k, v in values.items():
            self.window.setdefault(k, []).append(float(v))

    def _count(self, stats: dict[str, float]) -> int:
        """Count one stored training episode and record its statistics; returns its steps."""
        c = self.counters
        c["steps"] += int(stats["steps"])
        c["episodes"] += 1
        self._record(
            {
                "train/success_rate": stats["success"],
                "train/return_mean": stats["return"],
                **{f"train/{k}": v for k, v in stats.items() if k not in ("steps", "success", "return")},
            }
        )
        return int(stats["steps"])

    def _updates_due(self, steps: int) -> int:
        """Updates this cycle owes for its ``steps``: none in warm-up, else utd's (fractions carried)."""
        cfg, c = self.cfg, self.counters
        if c["steps"] < cfg.warmup_steps:
            return 0
        if cfg.updates_per_cycle > 0:
            return cfg.updates_per_cycle
        c["update_credit"] += cfg.utd * steps
        n = int(c["update_credit"])
        c["update_credit"] -= n
        return n

    def cycle(self) -> int:
        """Collect, then update; returns the environment steps taken."""
        if self.collector is not None:
            return self._overlapped_cycle(self.collector)
        cfg, c = self.cfg, self.counters
        steps = 0
        for _ in range(cfg.episodes_per_cycle):
            if steps > 0 and c["steps"] >= cfg.total_steps:
                break  # the budget is spent: no episode beyond the one that reached it
            warm = c["steps"] < cfg.warmup_steps
            stats = self.algo.collect_episode(self.train_env, episode_seed(self.seed, c["episodes"]), warm)
            if isinstance(self.train_env, DemoStarts):
                stats = {**stats, "demo_start": float(self.train_env.start_tick >= 0)}
            steps += self._count(stats)
        if c["steps"] >= cfg.warmup_steps:
            self._record(self.algo.update(self._updates_due(steps)))
        c["cycles"] += 1
        return steps

    def _overlapped_cycle(self, collector: Collector) -> int:
        """Store the episodes collected during the last cycle (or collect them now), start the
        collector on the next cycle's, and update meanwhile."""
        c = self.counters
        block = self.pending or collector.collect_now(c["steps"], c["episodes"])
        self.pending = []
        steps = 0
        for ep, stats in block:
            self.algo.store_episode(ep)
            steps += self._count(stats)
        n = self._updates_due(steps)
        if c["steps"] < self.cfg.total_steps:
            collector.start(c["steps"], c["episodes"])
        try:
            if c["steps"] >= self.cfg.warmup_steps:
                self._record(self.algo.update(n))
        finally:
            self.pending = collector.wait()
        c["cycles"] += 1
        return steps

    def evaluate(self) -> dict:
        policy, n = self.algo.eval_policy(), self.cfg.eval_episodes
        result = evaluate(self.eval_env, policy, n, EVAL_SEED)
        if self.truth_env is not None:
            truth = evaluate(self.truth_env, policy, n, EVAL_SEED)
            result |= {f"truth_{k}": truth[k] for k in ("success_rate", "return_mean", "final_distance")}
        self.last_eval = {"step": self.counters["steps"], **result}
        return result

    # ---- the loop ---------------------------------------------------------------------------------
    def train(self, target: float | None = None, max_seconds: float = math.inf) -> dict:
        """Train to ``cfg.total_steps``, or until an evaluation reaches ``target`` success or
        ``max_seconds`` have passed; returns the last evaluation. Exports to ``<out>/policy``."""
        cfg, c = self.cfg, self.counters
        t0 = time.perf_counter()
        writer = None
        if self.tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            writer = SummaryWriter(str(self.out / "tb"), purge_step=c["steps"])
        bar = tqdm(
            total=cfg.total_steps,
            initial=c["steps"],
            unit="step",
            disable=not self.progress,
            dynamic_ncols=True,
            mininterval=bar_interval(),
            desc=f"{self.algo_name}/{self.task}/s{self.seed}",
        )
        t_last, cpu_last, s_last = time.perf_counter(), time.process_time(), c["steps"]
        try:
            while c["steps"] < cfg.total_steps and time.perf_counter() - t0 < max_seconds:
                bar.update(self.cycle())
                if c["steps"] >= c["next_eval"] or c["steps"] >= cfg.total_steps:
                    now = time.perf_counter()
                    rate = (c["steps"] - s_last) / max(now - t_last, 1e-9)
                    c["train_s"] += now - t_last
                    c["cpu_s"] += time.process_time() - cpu_last
                    row = self._log_row(rate, writer)
                    t_last, cpu_last, s_last = time.perf_counter(), time.process_time(), c["steps"]
                    c["next_eval"] = (c["steps"] // cfg.eval_every_steps + 1) * cfg.eval_every_steps
                    success, tty = f"{row['eval/success_rate']:.2f}", sys.stderr.isatty()
                    bar.set_postfix(success=success, sps=f"{rate:.0f}", refresh=tty)
                    if target is not None and row["eval/success_rate"] >= target:
                        break
                if c["steps"] >= c["next_checkpoint"]:
                    self.checkpoint()
                    c["next_checkpoint"] = (
                        c["steps"] // cfg.checkpoint_every_steps + 1
                    ) * cfg.checkpoint_every_steps
        finally:
            bar.close()
            if writer is not None:
                writer.close()
        self.checkpoint()
        self.algo.export(
            self.out / "policy",
            {
                "training_steps": c["steps"],
                "eval_success": self.last_eval.get("success_rate"),
                **({"controller_limits": True} if cfg.controller_limits else {}),
                **(
                    {
                        "sim_to_real": cfg.sim_to_real,
                        "eval_success_truth": self.last_eval.get("truth_success_rate"),
                    }
                    if cfg.sim_to_real
                    else {}
                ),
            },
        )
        return self.last_eval

    def close(self) -> None:
        if self.collector is not None:
            self.collector.close()
        self.env.close()
        if self.eval_env.unwrapped is not self.env.unwrapped:
            self.eval_env.close()

    def _log_row(self, rate: float, writer) -> dict:
        c = self.counters
        result = self.evaluate()
        row = {
            "step": c["steps"],
            "episodes": c["episodes"],
            "updates": getattr(self.algo, "updates", ""),
            "steps_per_s": round(rate, 2),
            "time/train_s": round(c["train_s"], 1),
            "time/cpu_s": round(c["cpu_s"], 1),
            **{f"eval/{k}": v for k, v in result.items() if k not in ("episodes", "seed")},
        }
        row |= {k: float(np.mean(v)) for k, v in self.window.items() if v}
        self.window = {}
        row = {k: (round(v, 6) if isinstance(v, float) and math.isfinite(v) else v) for k, v in row.items()}
        self.log.append(row)
        if writer is not None:
            for k, v in row.items():
                if k != "step" and isinstance(v, int | float):
                    writer.add_scalar(k, v, c["steps"])
            writer.flush()
        return row
