"""SAC+HER training speed: ours vs stable-baselines3 and SBX side by side, update FLOP rate, ablation.

All learners train on the same task with 3x256 networks, batch 256 and one gradient update
per environment step (UTD 1), in one process. SBX is SB3's SAC in JAX (``sbx.SAC`` with SB3's
``HerReplayBuffer``); it is optional (``pip install lgr2_ros[sbx]``) and its JIT compile runs in
an untimed warm-up. Timed blocks alternate (ours, SB3, SBX, ours, ...) so machine load shared
with other work hits all alike; the figures are medians over blocks. Each learner is timed
twice per round: at its default threading (ours: the cpu preset's threads; SB3 both at ours'
thread count and at torch's default; SBX: XLA's default pool) and at one core (torch at one
thread and every thread of the process pinned to one CPU, the only limit XLA obeys: it ignores
its intra-op thread flags). Each block reports its process CPU time per wall time, which shows
the one-core limit held (<= 1). Ours is also timed on both cores (docs/learning.md, "Both
cores"): ``ours_split`` with the update's critic and actor halves on two threads
(``update_threads: 2``), ``ours_overlap`` with that and the next block's episodes collected in a
thread meanwhile (``overlap: true``); ``ratio_vs_sbx`` divides the best of ours at default
threading (``ratio_vs_sbx_ours`` names which) by SBX's. The update micro-benchmark times one update
per configuration on real replay batches (again alternating, medians) and divides the analytic
FLOP count of an update (``sac.update_flops``) by the time.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import platform
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from lgr2_ros.argtypes import at_least
from lgr2_ros.envs import horizon
from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.algos.sac_her import SACHER
from lgr2_ros.rl.core.allocator import tune_allocator
from lgr2_ros.rl.core.config import bf16_hardware, make_config
from lgr2_ros.rl.core.networks import EnsembleCritic
from lgr2_ros.rl.core.records import dumps
from lgr2_ros.rl.core.sac import SACAgent, update_flops
from lgr2_ros.rl.training.collector import Block, Collector

HIDDEN, LAYERS, BATCH = 256, 3, 256
SBX_HINT = "pip install lgr2_ros[sbx]"  # setup.py's extras_require["sbx"]: sbx-rl 0.28 on jax 0.4.38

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
# Not a step of the one-core ablation: the shipped update's critic and actor halves on two threads.
SPLIT = ("the shipped update, its two halves on two threads (update_threads 2)", {"update_threads": 2})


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
    parser.add_argument("--no-sb3", action="store_true", help="skip stable-baselines3")
    parser.add_argument("--no-sbx", action="store_true", help="skip SBX (SB3's SAC in JAX) even if installed")
    parser.add_argument(
        "--sb3-default-threads",
        action="store_true",
        help="accepted for older scripts: SB3 at torch's default thread count is always timed now",
    )
    parser.add_argument(
        "--no-one-core", action="store_true", help="skip the one-core blocks (each learner pinned to one CPU)"
    )
    parser.add_argument(
        "--no-both-cores", action="store_true", help="skip ours on both cores (update_threads 2, overlap)"
    )
    parser.add_argument(
        "--core", type=int, default=None, help="CPU for the one-core blocks (default: the first allowed)"
    )
    parser.add_argument("--no-ablation", action="store_true", help="skip the per-optimisation ablation")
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


class _Overlapped:
    """Ours with collection overlapped (the trainer's overlapped cycle, without its bookkeeping): a
    block stores the episodes collected during the previous one and updates on them while the
    collector gathers the next block's."""

    def __init__(self, algo: SACHER, env, episodes: int, first_seed: int) -> None:
        cfg = dataclasses.replace(algo.cfg, episodes_per_cycle=episodes, warmup_steps=0)
        self.algo, self.collector = algo, Collector(algo, env, cfg, first_seed)
        self.steps = self.episodes = 0
        self.pending: Block = self.collector.collect_now(0, 0)  # the first block: before timing

    def block(self) -> tuple[float, float, float]:
        """(steps/s wall, steps/s of process CPU time, updates/s wall), as ``_ours_block``."""
        t0, c0 = time.perf_counter(), time.process_time()
        steps = 0
        for ep, _ in self.pending:
            self.algo.store_episode(ep)
            steps += ep.steps
        self.steps, self.episodes = self.steps + steps, self.episodes + len(self.pending)
        self.collector.start(self.steps, self.episodes)
        t1 = time.perf_counter()
        self.algo.update(steps)
        self.pending = self.collector.wait()
        t2, c2 = time.perf_counter(), time.process_time()
        return steps / (t2 - t0), steps / (c2 - c0), steps / (t2 - t1)


def _timed(learn: Callable[[int], None], steps: int) -> tuple[float, float]:
    """(steps/s wall, process CPU time per wall time) of ``learn(steps)``."""
    t, c = time.perf_counter(), time.process_time()
    learn(steps)
    wall = time.perf_counter() - t
    return steps / wall, (time.process_time() - c) / wall


def _set_affinity(cpus: set[int]) -> None:
    """Every thread of this process (XLA's pool included) onto ``cpus``; new threads inherit it."""
    for tid in os.listdir("/proc/self/task"):
        with contextlib.suppress(ProcessLookupError):  # a thread that ended meanwhile
            os.sched_setaffinity(int(tid), cpus)


@contextlib.contextmanager
def _threading(torch_threads: int, cpu: int | None) -> Iterator[None]:
    """torch at ``torch_threads`` and, with ``cpu``, the whole process pinned to that CPU, restored after."""
    before_threads, before_cpus = torch.get_num_threads(), os.sched_getaffinity(0)
    torch.set_num_threads(torch_threads)
    if cpu is not None:
        _set_affinity({cpu})
    try:
        yield
    finally:
        if cpu is not None:
            _set_affinity(before_cpus)
        torch.set_num_threads(before_threads)


def _sbx_status() -> tuple[object | None, str]:
    """(the sbx module or None, what the JSON says about it)."""
    try:
        import sbx
    except ImportError as e:
        return None, f"not installed ({SBX_HINT}: {e})"
    except Exception as e:  # a broken jax / tensorflow-probability pairing raises anything
        return None, f"not usable ({SBX_HINT}: {type(e).__name__}: {e})"
    import jax

    version = getattr(sbx, "__version__", "?")
    return sbx, f"sbx {version}, jax {jax.__version__}, backend {jax.default_backend()}"


def _sb3_kwargs(env, seed: int) -> dict:
    """SB3's and SBX's SAC settings: our nets, batch and UTD, HER future k = 4."""
    from stable_baselines3 import HerReplayBuffer

    return {
        "replay_buffer_class": HerReplayBuffer,
        "replay_buffer_kwargs": {"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        "policy_kwargs": {"net_arch": [HIDDEN] * LAYERS},
        "batch_size": BATCH,
        "train_freq": 1,
        "gradient_steps": 1,
        "learning_starts": 2 * horizon(env),
        "buffer_size": 200_000,
        "seed": seed,
        "verbose": 0,
    }


def _make_sbx(sbx, task: str, seed: int):
    env = make_env(task)
    return sbx.SAC("MultiInputPolicy", env, **_sb3_kwargs(env, seed))


def _cpu_model() -> dict:
    """The CPU's model name and whether it has AVX-512 / AMX (from /proc/cpuinfo, Linux)."""
    model, flags = platform.processor() or platform.machine(), set()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name":
                model = value.strip()
            elif key.strip() == "flags":
                flags = set(value.split())
                break
    return {
        "cpu_model": model,
        "cpu_avx512": sorted(f for f in flags if f.startswith("avx512")),
        "cpu_amx": sorted(f for f in flags if f.startswith("amx")),
    }


def _make_sb3(task: str, seed: int):
    from stable_baselines3 import SAC

    env = make_env(task)
    return SAC("MultiInputPolicy", env, device="cpu", **_sb3_kwargs(env, seed))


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
    both: SACHER | None = None  # ours on both cores: the update's halves on two threads
    if not args.no_both_cores:
        both = SACHER(env, args.task, _bench_cfg(threads=cfg.threads, **SPLIT[1]), seed=0)
        for i in range(2):
            both.collect_episode(env, 10_000 + i, random_actions=True)
        both.update(20)
        overlapped = _Overlapped(both, env, args.block_episodes, 30_000)
    sb3 = None
    if not args.no_sb3:
        sb3 = _make_sb3(args.task, seed=0)
        sb3.learn(3 * horizon(env))  # learning_starts + first updates; not timed
    sbx_mod, sbx_note = (None, "skipped (--no-sbx)") if args.no_sbx else _sbx_status()
    sbx_model = None
    if sbx_mod is not None:
        sbx_model = _make_sbx(sbx_mod, args.task, seed=0)
        sbx_model.learn(3 * horizon(env))  # warm-up: JIT compile of the update and the actor; not timed
    default_threads = _default_threads()
    load: dict[str, list[float]] = {"before": [round(x, 2) for x in os.getloadavg()]}
    allowed = sorted(os.sched_getaffinity(0))
    core = None if args.no_one_core else (allowed[0] if args.core is None else args.core)
    if core is not None and core not in allowed:
        raise SystemExit(f"lgr2 bench sac: --core {core} is not among this process's CPUs {allowed}")
    steps = args.block_episodes * horizon(env)
    seeds = iter(range(20_000, 10**9, args.block_episodes))
    ours_extra: dict[str, list[tuple[float, float]]] = {}  # block -> (steps/s of CPU time, updates/s)

    def ours_block(name: str) -> tuple[float, float]:
        learner = both if name == "ours_split" else ours
        if name == "ours_overlap":
            rate, cpu_rate, upd = overlapped.block()
        else:
            rate, cpu_rate, upd = _ours_block(learner, env, args.block_episodes, next(seeds))
        ours_extra.setdefault(name, []).append((cpu_rate, upd))
        return rate, rate / cpu_rate

    def sb3_like(model) -> Callable[[str], tuple[float, float]]:
        return lambda name: _timed(lambda n: model.learn(n, reset_num_timesteps=False), steps)

    # name -> (time one block, torch threads, CPU to pin to or None)
    blocks: dict[str, tuple[Callable[[str], tuple[float, float]], int, int | None]] = {
        "ours": (ours_block, cfg.threads, None)
    }
    if both is not None:
        blocks["ours_split"] = (ours_block, cfg.threads, None)
        blocks["ours_overlap"] = (ours_block, cfg.threads, None)
    if sb3 is not None:
        blocks["sb3"] = (sb3_like(sb3), cfg.threads, None)
        blocks["sb3_default"] = (sb3_like(sb3), default_threads, None)
    if sbx_model is not None:
        blocks["sbx"] = (sb3_like(sbx_model), default_threads, None)
    if core is not None:
        for name in [n for n in blocks if n in ("ours", "sb3", "sbx")]:
            blocks[f"{name}_1core"] = (blocks[name][0], 1, core)
    rates: dict[str, list[float]] = {name: [] for name in blocks}
    cpu_per_wall: dict[str, list[float]] = {name: [] for name in blocks}
    for _ in range(args.rounds):
        for name, (block, threads, cpu) in blocks.items():
            with _threading(threads, cpu):
                rate, cpu_frac = block(name)
            rates[name].append(rate)
            cpu_per_wall[name].append(cpu_frac)
    load["after"] = [round(x, 2) for x in os.getloadavg()]
    ours_rates, sb3_rates = rates["ours"], rates.get("sb3", [])
    ours_cpu_rates = [c for c, _ in ours_extra["ours"]]
    ours_update_rates = [u for _, u in ours_extra["ours"]]
    ours_updates = {name: [u for _, u in v] for name, v in ours_extra.items()}  # updates/s wall per block
    sb3_cpu_rates = [r / c for r, c in zip(sb3_rates, cpu_per_wall.get("sb3", []), strict=True)]
    sb3_default_rates = rates.get("sb3_default", [])

    obs_dim, goal_dim, act_dim = ours.obs_dim, ours.goal_dim, ours.act_dim
    flops = update_flops(obs_dim, goal_dim, act_dim, HIDDEN, LAYERS, BATCH)
    batches = [ours.replay.sample(BATCH, np.random.default_rng(i)) for i in range(16)]
    ship = len(ABLATION) - (1 if make_config("cpu").use_bf16 else 2)
    variants = ABLATION if not args.no_ablation else [ABLATION[ship]]
    if both is not None:
        variants = [*variants, (SPLIT[0], {**ABLATION[ship][1], **SPLIT[1]})]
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

    def med(name: str, of: dict[str, list[float]] = rates, digits: int = 1) -> float | None:
        return round(float(np.median(of[name])), digits) if of.get(name) else None

    def ratio(a: str, b: str) -> float | None:
        if not (rates.get(a) and rates.get(b)):
            return None
        return round(float(np.median(rates[a]) / np.median(rates[b])), 2)

    # ours at default threading, the best of the serial loop and the two both-core modes
    best = max(("ours", "ours_split", "ours_overlap"), key=lambda n: med(n) or 0.0)
    comparison = {
        "sbx": sbx_note,
        "sbx_steps_per_s": med("sbx"),
        "sbx_steps_per_s_blocks": [round(x, 1) for x in rates.get("sbx", [])],
        "ratio_vs_sbx": ratio(best, "sbx"),
        "ratio_vs_sbx_ours": best,
        "ratio_vs_sbx_serial": ratio("ours", "sbx"),
        **{
            key: value
            for name in ("ours_split", "ours_overlap")
            for key, value in (
                (f"{name}_steps_per_s", med(name)),
                (f"{name}_steps_per_s_blocks", [round(x, 1) for x in rates.get(name, [])]),
                (f"{name}_cpu_per_wall", med(name, cpu_per_wall, 2)),
                (f"{name}_updates_per_s", med(name, ours_updates)),
                (f"ratio_{name}_vs_ours", ratio(name, "ours")),
            )
        },
        # process CPU time per wall time of each block (median): > 1 means more than one core was busy
        "ours_cpu_per_wall": med("ours", cpu_per_wall, 2),
        "sb3_cpu_per_wall": med("sb3", cpu_per_wall, 2),
        "sb3_default_threads_cpu_per_wall": med("sb3_default", cpu_per_wall, 2),
        "sbx_cpu_per_wall": med("sbx", cpu_per_wall, 2),
        "one_core": core,  # the CPU the *_1core blocks were pinned to (torch at 1 thread)
        **{
            key: value
            for name in ("ours", "sb3", "sbx")
            for key, value in (
                (f"{name}_steps_per_s_1core", med(f"{name}_1core")),
                (f"{name}_steps_per_s_1core_blocks", [round(x, 1) for x in rates.get(f"{name}_1core", [])]),
                (f"{name}_cpu_per_wall_1core", med(f"{name}_1core", cpu_per_wall, 2)),
            )
        },
        "ratio_vs_sb3_1core": ratio("ours_1core", "sb3_1core"),
        "ratio_vs_sbx_1core": ratio("ours_1core", "sbx_1core"),
        "ratio_vs_sb3_default_threads": ratio("ours", "sb3_default"),
    }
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
        **comparison,
        "updates_per_s": shipped["updates_per_s"],
        "updates_per_s_in_training": round(float(np.median(ours_update_rates)), 1),
        "update_gflop": round(flops / 1e9, 3),
        "gflops_per_s": shipped["gflops_per_s"],
        "ablation": ablation,
        "critic_fusion": _critic_fusion(obs_dim + goal_dim + act_dim),
        "torch": torch.__version__,
        "cpu": platform.processor() or platform.machine(),
        **_cpu_model(),
        "load_average": load,  # os.getloadavg() (1, 5, 15 min) before and after the timed blocks
        "cpu_bf16_units": bf16_hardware(),  # whether the cpu preset's bf16 "auto" is on here
        "malloc_tuned": malloc_tuned,  # allocator.py; LGR2_MALLOC_TUNE=0 measures without it
        "note": "medians of alternating blocks in one process; the machine is shared, so absolute "
        "numbers are noisy but ours, SB3 and SBX see the same load",
    }
    print(dumps(result))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(dumps(result, indent=2) + "\n")
    return 0
