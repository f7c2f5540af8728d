"""SAC+HER training speed: ours vs stable-baselines3 side by side, update FLOP rate, ablation.

Both learners train on the same task with 3x256 networks, batch 256 and one gradient
update per environment step (UTD 1), in one process with the same thread setting. Timed
blocks alternate (ours, SB3, ours, ...) so machine load shared with other work hits both
alike; the figures are medians over blocks. The update micro-benchmark times one update
per configuration on real replay batches (again alternating, medians) and divides the
analytic FLOP count of an update (``sac.update_flops``) by the time.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from lgr2_ros.envs import horizon
from lgr2_ros.envs import make as make_env
from lgr2_ros.envs.bench import at_least
from lgr2_ros.rl.algos.sac_her import SACHER
from lgr2_ros.rl.core.allocator import tune_allocator
from lgr2_ros.rl.core.config import bf16_hardware, make_config
from lgr2_ros.rl.core.networks import EnsembleCritic
from lgr2_ros.rl.core.records import dumps
from lgr2_ros.rl.core.sac import SACAgent, update_flops

HIDDEN, LAYERS, BATCH = 256, 3, 256

# Each step adds one optimisation to the previous row; the shipped cpu preset is the last row where
# the CPU has bf16 units and the one before it elsewhere (``bf16: auto``).
ABLATION: list[tuple[str, dict]] = [
    (
        "textbook: sequential SAC update, per-tensor Adam, fp32",
        {"update_mode": "sequential", "optimizer_impl": "single", "bf16": False},
    ),
    (
        "+ fused Adam (one kernel for all parameters)",
        {"update_mode": "sequential", "optimizer_impl": "fused", "bf16": False},
    ),
    (
        "+ fused update (one backward, one optimizer step)",
        {"update_mode": "fused", "optimizer_impl": "fused", "bf16": False},
    ),
    (
        "+ bf16 autocast (native on AMX or AVX512-BF16, emulated elsewhere)",
        {"update_mode": "fused", "optimizer_impl": "fused", "bf16": True},
    ),
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", default="pick_place", help="task name or gymnasium id")
    parser.add_argument("--rounds", type=at_least(1), default=5, help="alternating timed blocks per learner")
    parser.add_argument("--block-episodes", type=at_least(1), default=3, help="episodes per timed block")
    parser.add_argument(
        "--threads", type=at_least(1), default=None, help="torch threads (default: the cpu preset's)"
    )
    parser.add_argument(
        "--updates", type=at_least(1), default=40, help="updates per micro-benchmark repetition"
    )
    parser.add_argument("--no-sb3", action="store_true", help="skip stable-baselines3 (ours only)")
    parser.add_argument(
        "--sb3-default-threads",
        action="store_true",
        help="also time SB3 at torch's default thread count (as users run it)",
    )
    parser.add_argument("--no-ablation", action="store_true", help="skip the per-optimisation ablation")
    parser.add_argument("--compile", action="store_true", help="also time torch.compile of the fused losses")
    parser.add_argument("--out", default=None, help="also write the JSON to this file")


def _bench_cfg(**overrides):
    base = {
        "hidden": HIDDEN,
        "layers": LAYERS,
        "batch_size": BATCH,
        "utd": 1.0,
        "warmup_steps": 0,
        "buffer_size": 200_000,
    }
    return make_config("cpu", {**base, **overrides})


def _ours_block(algo: SACHER, env, episodes: int, first_seed: int) -> tuple[float, float, float]:
    """(steps/s wall, steps/s of process CPU time, updates/s wall) of one collect + update block."""
    t0, c0 = time.perf_counter(), time.process_time()
    steps = 0
    for i in range(episodes):
        steps += int(algo.collect_episode(env, first_seed + i, random_actions=False)["steps"])
    t1 = time.perf_counter()
    algo.update(steps)
    t2, c2 = time.perf_counter(), time.process_time()
    return steps / (t2 - t0), steps / (c2 - c0), steps / (t2 - t1)


def _make_sb3(task: str, seed: int):
    from stable_baselines3 import SAC, HerReplayBuffer

    env = make_env(task)
    return SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        policy_kwargs={"net_arch": [HIDDEN] * LAYERS},
        batch_size=BATCH,
        train_freq=1,
        gradient_steps=1,
        learning_starts=2 * horizon(env),
        buffer_size=200_000,
        device="cpu",
        seed=seed,
        verbose=0,
    )


def _default_threads() -> int:
    """torch's own default: one intra-op thread per core available to this process."""
    return len(os.sched_getaffinity(0))


def _time_updates(agent: SACAgent, batches, n: int, reps: int) -> list[float]:
    out = []
    for r in range(reps):
        t = time.perf_counter()
        for i in range(n):
            m = agent.update(batches[(r * n + i) % len(batches)])
        m.sum().item()
        out.append((time.perf_counter() - t) / n)
    return out


def _critic_fusion(in_dim: int, reps: int = 5, n: int = 30) -> dict:
    """Critic forward + backward: two separate MLPs called in sequence vs one 2-member ensemble."""

    def mlp() -> nn.Sequential:
        layers: list[nn.Module] = []
        d = in_dim
        for _ in range(LAYERS):
            layers += [nn.Linear(d, HIDDEN), nn.ReLU()]
            d = HIDDEN
        return nn.Sequential(*layers, nn.Linear(d, 1))

    q1, q2 = mlp(), mlp()
    ens = EnsembleCritic(in_dim, HIDDEN, LAYERS, 2)
    x = torch.randn(BATCH, in_dim - 4)
    a = torch.randn(BATCH, 4)
    y = torch.randn(BATCH)

    def separate() -> None:
        xa = torch.cat([x, a], -1)
        (((q1(xa).squeeze(-1) - y) ** 2).mean() + ((q2(xa).squeeze(-1) - y) ** 2).mean()).backward()

    def fused() -> None:
        ((ens(x, a) - y) ** 2).mean(1).sum().backward()

    times: dict[str, list[float]] = {"separate": [], "ensemble": []}
    for _ in range(reps):
        for name, fn in (("separate", separate), ("ensemble", fused)):
            t = time.perf_counter()
            for _ in range(n):
                fn()
            times[name].append((time.perf_counter() - t) / n)
    sep, fus = float(np.median(times["separate"])), float(np.median(times["ensemble"]))
    return {
        "separate_ms": round(sep * 1e3, 3),
        "ensemble_ms": round(fus * 1e3, 3),
        "speedup": round(sep / fus, 2),
    }


def run(args: argparse.Namespace) -> int:
    cfg = _bench_cfg(**({"threads": args.threads} if args.threads else {}))
    torch.set_num_threads(cfg.threads)
    malloc_tuned = tune_allocator()  # process-wide: SB3's blocks get it too
    torch.manual_seed(0)
    try:
        env = make_env(args.task)
    except (ValueError, gym.error.Error) as e:
        raise SystemExit(f"lgr2 bench sac: {e}") from None
    ours = SACHER(env, args.task, cfg, seed=0)
    for i in range(2):  # fill the buffer and normalisers; not timed
        ours.collect_episode(env, 10_000 + i, random_actions=True)
    ours.update(20)
    sb3 = None
    if not args.no_sb3:
        sb3 = _make_sb3(args.task, seed=0)
        sb3.learn(3 * horizon(env))  # learning_starts + first updates; not timed
    default_threads = _default_threads()
    ours_rates, ours_cpu_rates, ours_update_rates, sb3_rates, sb3_cpu_rates, sb3_default_rates = (
        [] for _ in range(6)
    )
    for r in range(args.rounds):
        rate, cpu_rate, upd = _ours_block(ours, env, args.block_episodes, 20_000 + r * args.block_episodes)
        ours_rates.append(rate)
        ours_cpu_rates.append(cpu_rate)
        ours_update_rates.append(upd)
        if sb3 is not None:
            steps = args.block_episodes * horizon(env)
            t, c = time.perf_counter(), time.process_time()
            sb3.learn(steps, reset_num_timesteps=False)
            sb3_rates.append(steps / (time.perf_counter() - t))
            sb3_cpu_rates.append(steps / (time.process_time() - c))
            if args.sb3_default_threads:
                torch.set_num_threads(default_threads)
                t = time.perf_counter()
                sb3.learn(steps, reset_num_timesteps=False)
                sb3_default_rates.append(steps / (time.perf_counter() - t))
                torch.set_num_threads(cfg.threads)

    obs_dim, goal_dim, act_dim = ours.obs_dim, ours.goal_dim, ours.act_dim
    flops = update_flops(obs_dim, goal_dim, act_dim, HIDDEN, LAYERS, BATCH)
    batches = [ours.replay.sample(BATCH, np.random.default_rng(i)) for i in range(16)]
    ship = len(ABLATION) - (1 if make_config("cpu").use_bf16 else 2)
    variants = ABLATION if not args.no_ablation else [ABLATION[ship]]
    if args.compile:
        compiled = {**ABLATION[ship][1], "compile": True}
        variants = [*variants, ("+ torch.compile of the fused losses", compiled)]
    agents = []
    for _, overrides in variants:
        agent = SACAgent(obs_dim, goal_dim, act_dim, _bench_cfg(threads=cfg.threads, **overrides))
        agent.obs_norm.load_state_dict(ours.agent.obs_norm.state_dict())
        agent.goal_norm.load_state_dict(ours.agent.goal_norm.state_dict())
        _time_updates(agent, batches, 5, 1)  # warm-up (and compilation)
        agents.append(agent)
    per_variant: list[list[float]] = [[] for _ in variants]
    for _ in range(5):
        for i, agent in enumerate(agents):
            per_variant[i] += _time_updates(agent, batches, args.updates // 5 or 1, 1)
    ablation = []
    for (name, overrides), times in zip(variants, per_variant, strict=True):
        t = float(np.median(times))
        ablation.append(
            {
                "variant": name,
                "config": overrides,
                "update_ms": round(t * 1e3, 3),
                "updates_per_s": round(1.0 / t, 1),
                "gflops_per_s": round(flops / t / 1e9, 1),
            }
        )
    shipped = ablation[ship] if not args.no_ablation else ablation[0]

    ours_sps = float(np.median(ours_rates))
    result = {
        "task": args.task,
        "env_id": env.spec.id if env.spec else args.task,
        "threads": cfg.threads,
        "hidden": HIDDEN,
        "layers": LAYERS,
        "batch": BATCH,
        "utd": 1.0,
        "rounds": args.rounds,
        "block_steps": args.block_episodes * horizon(env),
        "ours_steps_per_s": round(ours_sps, 1),
        "ours_steps_per_s_blocks": [round(x, 1) for x in ours_rates],
        "sb3_steps_per_s": round(float(np.median(sb3_rates)), 1) if sb3_rates else None,
        "sb3_steps_per_s_blocks": [round(x, 1) for x in sb3_rates],
        "ratio_vs_sb3": round(ours_sps / float(np.median(sb3_rates)), 2) if sb3_rates else None,
        # steps per second of process CPU time: what each learner costs, whatever else the box runs
        "ours_steps_per_cpu_s": round(float(np.median(ours_cpu_rates)), 1),
        "sb3_steps_per_cpu_s": round(float(np.median(sb3_cpu_rates)), 1) if sb3_cpu_rates else None,
        "ratio_vs_sb3_cpu_time": round(float(np.median(ours_cpu_rates) / np.median(sb3_cpu_rates)), 2)
        if sb3_cpu_rates
        else None,
        "sb3_default_threads": default_threads if sb3_default_rates else None,
        "sb3_default_threads_steps_per_s": round(float(np.median(sb3_default_rates)), 1)
        if sb3_default_rates
        else None,
        "updates_per_s": shipped["updates_per_s"],
        "updates_per_s_in_training": round(float(np.median(ours_update_rates)), 1),
        "update_gflop": round(flops / 1e9, 3),
        "gflops_per_s": shipped["gflops_per_s"],
        "ablation": ablation,
        "critic_fusion": _critic_fusion(obs_dim + goal_dim + act_dim),
        "torch": torch.__version__,
        "cpu": platform.processor() or platform.machine(),
        "cpu_bf16_units": bf16_hardware(),  # whether the cpu preset's bf16 "auto" is on here
        "malloc_tuned": malloc_tuned,  # allocator.py; LGR2_MALLOC_TUNE=0 measures without it
        "note": "medians of alternating blocks in one process; the machine is shared, so absolute "
        "numbers are noisy but ours and SB3 see the same load",
    }
    print(dumps(result))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(dumps(result, indent=2) + "\n")
    return 0
