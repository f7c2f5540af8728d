"""Typed algorithm options: each algorithm declares a frozen dataclass, parsed from the config here.

The options travel in the config's ``extra`` mapping (YAML ``extra: {k: 5}``, or ``--set
extra="{k: 5}"``), so a run folder's ``config.yaml`` and its checkpoint keep them. Parsing
happens once, when the algorithm is built (``Algorithm.__init__``): a key the algorithm does not
declare is refused with the names it does declare, a choice is turned into its enum (refused
with the allowed values), and each dataclass checks its own ranges in ``__post_init__`` with an
error that names the option.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any, TypeVar

T = TypeVar("T")


class RphiOn(str, Enum):
    """What LGR2's r_phi scores for a higher-level row (the paper leaves it open)."""

    SUBGOAL = "subgoal"
    REACHED = "reached"


def parse_options(cls: type[T], values: Any, algo: str) -> T:
    """``cls(**values)`` for an options dataclass, with clear errors for unknown keys and bad choices."""
    if values is None:
        values = {}
    if not isinstance(values, Mapping):
        raise ValueError(f"extra must be a mapping of {algo} options, got {values!r}")
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    unknown = sorted(set(values) - set(names))
    if unknown:
        known = ", ".join(names) if names else "none"
        raise ValueError(f"{algo} has no option {', '.join(map(repr, unknown))}; its options are: {known}")
    hints = typing.get_type_hints(cls)
    return cls(**{k: _choice(k, v, hints[k]) for k, v in values.items()})


def _choice(name: str, value: Any, hint: Any) -> Any:
    """An enum-typed option's value as its enum member; any other value unchanged."""
    args = typing.get_args(hint) if typing.get_origin(hint) in (typing.Union, types.UnionType) else (hint,)
    enums = [a for a in args if isinstance(a, type) and issubclass(a, Enum)]
    if not enums or (value is None and type(None) in args):
        return value
    try:
        return enums[0](value)
    except ValueError:
        allowed = [e.value for e in enums[0]]
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}") from None


def is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def is_whole(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


@dataclass(frozen=True)
class NoOptions:
    """An algorithm without options of its own."""


@dataclass(frozen=True)
class FlatOptions:
    """Flat SAC + HER (``sac``)."""

    goal_explore_eps: float = 0.0
    """Share of k-tick blocks in which the actor pursues a random goal (0: off, the paper's)."""
    goal_explore_k: int | None = None
    """Ticks per drawn goal (None: round(sqrt(horizon)), the hierarchies' k)."""

    def __post_init__(self) -> None:
        eps = self.goal_explore_eps
        check(is_number(eps) and 0.0 <= eps <= 1.0, f"goal_explore_eps must lie in [0, 1], got {eps!r}")
        k = self.goal_explore_k
        check(k is None or (is_whole(k) and k >= 1), f"goal_explore_k must be a whole number >= 1, got {k!r}")


@dataclass(frozen=True)
class L2ROptions(FlatOptions):
    """L2R: flat SAC + HER on the language reward."""

    reward_params: str | dict | None = None
    """RewardParams from ``lgr2 translate`` (a JSON file's path, or the dict); None: the task's reward."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_reward_params(self.reward_params)


def check_reward_params(value: Any) -> None:
    check(
        value is None or isinstance(value, str | dict),
        f"reward_params must be a RewardParams JSON path or mapping, got {value!r}",
    )


@dataclass(frozen=True)
class DACOptions:
    """DAC: discriminator actor-critic from the demonstration."""

    gp_weight: float = 10.0
    """Weight of the discriminator's gradient penalty (Kostrikov et al. 2019 use 10)."""

    def __post_init__(self) -> None:
        g = self.gp_weight
        check(is_number(g) and g >= 0.0, f"gp_weight must be a number >= 0, got {g!r}")


@dataclass(frozen=True)
class HierOptions:
    """The two-level hierarchies (``hier``, ``hac``; LGR2 adds its reward parameters)."""

    k: int | None = None
    """Ticks per subgoal (None: round(sqrt(horizon)): 15 maze, 7 pick_place, 8 bin, 17 kitchen)."""
    rphi_on: RphiOn = RphiOn.SUBGOAL
    """LGR2: r_phi scores the subgoal or the state reached k ticks later (see high_replay)."""
    high_updates_ratio: float = 0.5
    """Higher-level updates per lower-level update (the higher level sees k times fewer rows)."""
    subgoal_test_prob: float = 0.3
    """HAC's subgoal-testing rate lambda."""
    drift_every: int = 25
    """Episodes between reward-drift measurements (0: off)."""
    subgoal_radius: float | None = None
    """None: subgoals anywhere in the box (the paper's); r: offsets within [-r, r] of the segment start."""
    subgoal_reach: float | None = None
    """Maze: None, or R to cut every subgoal to a straight move of at most R short of the walls."""
    high_relabel_k: int | None = None
    """Hindsight goals per real one at the higher level of LGR2 and HAC (None: the relabel_k)."""
    low_final_goal_p: float = 0.0
    """Share of lower-level samples conditioned on g* instead of the subgoal (0: the paper's)."""
    high_gamma: float | None = None
    """The higher level's discount per segment (None: the config's gamma, as the lower level's per tick)."""
    high_n_step: int = 1
    """Segments summed into one higher-level return before it bootstraps (1: the paper's one step)."""

    def __post_init__(self) -> None:
        k = self.k
        check(k is None or is_whole(k), f"k must be a whole number, got {k!r}")
        r = self.high_updates_ratio
        check(is_number(r) and r > 0, f"high_updates_ratio must be a number > 0, got {r!r}")
        p = self.subgoal_test_prob
        check(is_number(p) and 0.0 <= p <= 1.0, f"subgoal_test_prob must lie in [0, 1], got {p!r}")
        d = self.drift_every
        check(is_whole(d) and d >= 0, f"drift_every must be a whole number >= 0, got {d!r}")
        for name in ("subgoal_radius", "subgoal_reach"):
            v = getattr(self, name)
            check(v is None or is_number(v), f"{name} must be a number or null, got {v!r}")
        hk = self.high_relabel_k
        ok = hk is None or (is_whole(hk) and hk >= 0)
        check(ok, f"high_relabel_k must be a whole number >= 0, got {hk!r}")
        fp = self.low_final_goal_p
        check(is_number(fp) and 0.0 <= fp < 1.0, f"low_final_goal_p must lie in [0, 1), got {fp!r}")
        hg = self.high_gamma
        check(hg is None or (is_number(hg) and 0.0 < hg < 1.0), f"high_gamma must lie in (0, 1), got {hg!r}")
        n = self.high_n_step
        check(is_whole(n) and n >= 1, f"high_n_step must be a whole number >= 1, got {n!r}")

    def resolved(self, horizon_steps: int, default_k: int) -> HierOptions:
        """These options with k filled in and checked against the episode length."""
        k = default_k if self.k is None else self.k
        check(1 <= k <= horizon_steps, f"k={k} must lie in 1..{horizon_steps} (the episode length)")
        return dataclasses.replace(self, k=k)


@dataclass(frozen=True)
class LGR2Options(HierOptions):
    """LGR2 and LGR2-No-HER."""

    reward_params: str | dict | None = None
    """RewardParams defining r_phi (a JSON file's path, or the dict); None: the task's reward."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_reward_params(self.reward_params)
