"""Training configuration: one dataclass, two presets, YAML files as overrides.

``paper`` is appendix A.1 of the LGR2 paper as written (3x512 tanh nets, batch 1024,
lr 1e-3, buffer 1e7, polyak 0.8, fixed alpha 0.05, 10 batches per cycle, random_eps 0.2,
noise_eps 0.05, obs clip 200, norm eps 0.01 / clip 5, HER future k=4). On two CPU cores
a 512/1024 update takes ~100 ms, so ``cpu`` keeps the algorithm and shrinks the cost:
3x256 ReLU nets, batch 256, one update per environment step (UTD 1), polyak 0.95 (the
paper's 0.8 moves targets 4x faster, which only pays with 10 large batches per cycle),
bf16 matmuls where the CPU has bf16 units (``bf16: auto``: AMX or AVX512-BF16; emulated bf16
made an update 2.4x slower than fp32 on an AVX-512 Xeon without them), a learned temperature
starting at the paper's 0.05, and one torch
thread: with two, every small op synchronises both cores, and when the other core is
busy (another process, the simulator) one update was measured at ~950 ms instead of ~20.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from lgr2_ros.rl.core.obs_encoding import ENCODINGS


@dataclass
class Config:
    preset: str = "cpu"
    # networks
    hidden: int = 256
    layers: int = 3
    activation: str = "relu"
    # SAC
    batch_size: int = 256
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    alpha_lr: float = 3e-4
    gamma: float = 0.98
    polyak: float = 0.95  # weight of the old target in target <- polyak * target + (1 - polyak) * online
    alpha: float = 0.05
    learn_alpha: bool = True
    target_entropy: float | None = None  # None: -action_dim
    clip_target: bool = True  # clip TD targets to the return range of a 0/-1 reward, [-1/(1-gamma), 0]
    # replay + HER
    buffer_size: int = 1_000_000
    relabel_k: int = 4
    # observation normalisation
    clip_obs: float = 200.0
    norm_eps: float = 0.01
    norm_clip: float = 5.0
    # what the networks see of the observation (obs_encoding.py): "raw", or "maze_layout" (wall
    # lines and gate centres in place of the maze's wall cells)
    obs_encoding: str = "raw"
    # exploration
    random_eps: float = 0.2
    noise_eps: float = 0.0
    warmup_steps: int = 1000  # uniformly random actions before the first update
    # schedule
    total_steps: int = 200_000
    episodes_per_cycle: int = 2
    utd: float = 1.0  # gradient updates per collected environment step
    updates_per_cycle: int = 0  # > 0 overrides utd with a fixed count (the paper's n_batches)
    eval_every_steps: int = 10_000
    eval_episodes: int = 20
    checkpoint_every_steps: int = 20_000
    # one demonstration + behaviour cloning (Nair et al. 2018, with the Q-filter)
    demo_episodes: int = 0
    demo_batch: int = 64
    bc_weight: float = 1.0
    q_filter: bool = True
    # fraction of training episodes that start from a state of the demonstration (demo_starts.py)
    demo_start_prob: float = 0.0
    # speed
    threads: int = 1  # see the module docstring: 2 intra-op threads collapse when the other core is busy
    bf16: bool | str = "auto"  # True, False, or "auto": on where the CPU has bf16 units (use_bf16)
    update_mode: str = "fused"  # "fused": one backward + one optimizer step; "sequential": textbook SAC order
    optimizer_impl: str = "fused"  # torch Adam implementation: "fused", "foreach" or "single"
    # both cores (docs/learning.md, "Both cores"): 2 runs the fused update's critic and actor halves on
    # two threads, which exchange weights every thread_sync_every updates (each half up to that many
    # updates behind the other; 1: the fused update's arithmetic); overlap collects the next cycle's
    # episodes in a thread while this cycle's updates run (one cycle of policy lag)
    update_threads: int = 1
    thread_sync_every: int = 8
    overlap: bool = False
    # the algorithm's own options (rl.algos.options: one typed dataclass per algorithm), kept in checkpoints
    extra: dict = field(default_factory=dict)
    # training episodes see the block as a camera does, with randomized dynamics (envs.sim_to_real)
    sim_to_real: dict = field(default_factory=dict)
    # every action (training and evaluation) through the controller node's speed and acceleration
    # limits at their defaults (envs.limits), so the policy learns the arm it will drive on the graph
    controller_limits: bool = False

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @property
    def use_bf16(self) -> bool:
        """Whether updates run under bf16 autocast on this machine."""
        return bf16_hardware() if self.bf16 == "auto" else bool(self.bf16)


def bf16_hardware() -> bool:
    """The CPU multiplies bf16 natively (AMX tiles or AVX512-BF16); elsewhere torch emulates it slowly."""
    import torch

    return bool(torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported())


PRESETS: dict[str, dict] = {
    "cpu": {},
    "paper": {
        "hidden": 512,
        "layers": 3,
        "activation": "tanh",
        "batch_size": 1024,
        "actor_lr": 1e-3,
        "critic_lr": 1e-3,
        "buffer_size": 10_000_000,
        "polyak": 0.8,
        "alpha": 0.05,
        "learn_alpha": False,
        "random_eps": 0.2,
        "noise_eps": 0.05,
        "clip_obs": 200.0,
        "norm_eps": 0.01,
        "norm_clip": 5.0,
        "relabel_k": 4,
        "episodes_per_cycle": 1,
        "updates_per_cycle": 10,
        "bf16": False,
    },
}


# Keys no longer in the Config: (the value saved run folders hold, why it went). A saved config.yaml
# still loads; asking for anything else is refused with the reason.
RETIRED: dict[str, tuple[Any, str]] = {
    "compile": (
        False,
        "torch.compile of the update was slower than eager on every CPU measured, with every setting "
        "tried (docs/learning.md, 'A cheaper update')",
    ),
}

# Smallest admissible value of the numeric keys that count or divide something.
AT_LEAST: dict[str, float] = {
    "hidden": 1,
    "layers": 1,
    "batch_size": 1,
    "buffer_size": 1,
    "relabel_k": 0,
    "warmup_steps": 0,
    "total_steps": 0,
    "episodes_per_cycle": 1,
    "utd": 0.0,
    "updates_per_cycle": 0,
    "eval_every_steps": 1,
    "eval_episodes": 1,
    "checkpoint_every_steps": 1,
    "demo_episodes": 0,
    "demo_batch": 1,
    "threads": 1,
    "thread_sync_every": 1,
    "clip_obs": 0.0,
    "norm_eps": 0.0,
    "norm_clip": 0.0,
}
_KINDS = {int: "an integer", float: "a number", bool: "true or false", str: "text", dict: "a mapping"}


def _unknown_key(key: str, known: list[str]) -> str:
    ratio = {k: difflib.SequenceMatcher(None, key, k).ratio() for k in known}
    best = max(ratio.values())
    close = sorted((k for k in known if ratio[k] >= max(0.6, best - 0.1)), key=lambda k: -ratio[k])[:3]
    if not close:
        return f"unknown config key {key!r} (a run folder's config.yaml lists every key)"
    return f"unknown config key {key!r}; did you mean {' or '.join(close)}?"


def _typed(key: str, value: Any, hint: Any) -> Any:
    """``value`` as the key's type (a number written as text, e.g. YAML's ``1e-3``, is converted),
    or a ValueError naming the key and what it takes."""
    union = typing.get_origin(hint) in (typing.Union, types.UnionType)
    kinds = typing.get_args(hint) if union else (hint,)
    if value is None and type(None) in kinds:
        return None
    if isinstance(value, bool):
        if bool in kinds:
            return value
    elif isinstance(value, dict):
        if dict in kinds:
            return value
    elif isinstance(value, str) and str in kinds:
        return value
    elif int in kinds or float in kinds:
        number = _number(value)
        if number is not None and float in kinds:
            return float(number)
        if number is not None and float(number).is_integer():
            return int(number)
    want = " or ".join(_KINDS.get(k, "null") for k in kinds)
    raise ValueError(f"config key {key!r} must be {want}, got {value!r}")


def _number(value: Any) -> float | int | None:
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            return None
    if isinstance(value, int | float) and math.isfinite(value):
        return value
    return None


def parse_overrides(items: list[str]) -> dict:
    """``KEY=VALUE`` strings (the CLI's ``--set``) -> a dict of YAML-typed values."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        out[key] = yaml.safe_load(value)
    return out


def make_config(preset: str = "cpu", overrides: dict | None = None) -> Config:
    """A preset with ``overrides`` applied; unknown keys are an error, not silently ignored."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose from {sorted(PRESETS)}")
    values = {**PRESETS[preset], **(overrides or {}), "preset": preset}
    for key, (saved, why) in RETIRED.items():
        if key in values and values.pop(key) != saved:
            raise ValueError(f"config key {key!r} was removed: {why}")
    known = [f.name for f in dataclasses.fields(Config)]
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError("; ".join(_unknown_key(k, known) for k in unknown))
    hints = typing.get_type_hints(Config)
    values = {k: _typed(k, v, hints[k]) for k, v in values.items()}
    for key, low in AT_LEAST.items():
        if key in values and values[key] < low:
            raise ValueError(f"config key {key!r} must be at least {low}, got {values[key]!r}")
    if not 0.0 <= values.get("gamma", 0.0) < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {values['gamma']!r}")
    if not 0.0 <= values.get("polyak", 0.0) <= 1.0:
        raise ValueError(f"polyak must be in [0, 1], got {values['polyak']!r}")
    if not 0.0 <= float(values.get("demo_start_prob", 0.0)) <= 1.0:
        raise ValueError(f"demo_start_prob must be in [0, 1], got {values['demo_start_prob']!r}")
    if values.get("sim_to_real"):
        from lgr2_ros.envs.sim_to_real import SimToRealOptions

        SimToRealOptions.from_dict(values["sim_to_real"])
    if values.get("obs_encoding", "raw") not in ENCODINGS:
        raise ValueError(f"obs_encoding must be one of {list(ENCODINGS)}, got {values['obs_encoding']!r}")
    if values.get("update_threads", 1) not in (1, 2):
        raise ValueError(f"update_threads must be 1 or 2, got {values['update_threads']!r}")
    if values.get("update_threads", 1) == 2 and values.get("update_mode", "fused") != "fused":
        raise ValueError("update_threads 2 splits the fused update: it needs update_mode fused")
    if values.get("bf16", "auto") not in (True, False, "auto"):
        raise ValueError(f"bf16 must be true, false or auto, got {values['bf16']!r}")
    return Config(**values)


def load_config(path: str | Path, preset: str | None = None) -> Config:
    """YAML file of overrides; its ``preset`` key (or the argument) picks the base.

    Every problem with the file (unreadable, not YAML, not a mapping, a bad key or value) is
    a ValueError of one line that names it.
    """
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except OSError as e:
        raise ValueError(f"{path}: cannot read ({e.strerror or e})") from None
    except (yaml.YAMLError, UnicodeDecodeError) as e:
        where = getattr(e, "problem_mark", None)
        at = f" at line {where.line + 1}" if where is not None else ""
        reason = getattr(e, "problem", None) or type(e).__name__
        raise ValueError(f"{path}: not a YAML file ({reason}{at})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of config keys")
    base = preset or data.pop("preset", "cpu")
    data.pop("preset", None)
    try:
        return make_config(base, data)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def changed_keys(saved: dict, cfg: Config) -> set[str]:
    """The keys whose value in ``cfg`` differs from a saved config's; a key the saved config
    lacks (written before the key existed) counts as its default."""
    defaults = Config().to_dict()
    return {k for k, v in cfg.to_dict().items() if saved.get(k, defaults[k]) != v}


def save_config(cfg: Config, path: str | Path) -> None:
    Path(path).write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
