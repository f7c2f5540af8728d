"""The controller's core: lower-level policy toward the subgoal, then the limits."""

from __future__ import annotations

import numpy as np

from lgr2_ros.envs.limits import CommandLimiter
from lgr2_ros.graph.policies import LowLevel
from lgr2_ros.graph.state import ObservationBuilder, Snapshot, snapshot_is_finite


class ControllerCore:
    def __init__(self, low: LowLevel, limiter: CommandLimiter, builder: ObservationBuilder) -> None:
        self.low, self.limiter, self.builder = low, limiter, builder

    def reset(self) -> None:
        self.low.reset()
        self.limiter.reset()
        self.builder.reset()

    def on_tick(self, s: Snapshot, subgoal: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """The limited command for this tick and what was limited or guarded."""
        if not snapshot_is_finite(s) or not np.all(np.isfinite(subgoal)):
            return self.limiter.stop(), ["nan_state"]
        try:
            obs = self.builder.build(s, subgoal)
        except ValueError as e:  # a state the task's observation cannot be made of
            return self.limiter.stop(), [f"observation_error: {e}"]
        try:
            raw = np.asarray(self.low.act(obs), dtype=float)
        except (ValueError, FloatingPointError) as e:
            return self.limiter.stop(), [f"policy_error: {e}"]
        return self.limiter.limit(raw)


class SubgoalPairing:
    """Which subgoal answers which state tick.

    ``stamp``: a tick waits for the subgoal with its own stamp (lockstep: deterministic, the
    planner is on every tick's critical path). ``latest``: a tick is answered at once with the
    newest subgoal if that one is at most ``max_lag_ns`` older (realtime and hardware: the
    planner runs beside the controller, so a new subgoal takes effect one tick later; without a
    recent subgoal, e.g. the goal was dropped, the tick waits as in ``stamp``).
    """

    PENDING = 64  # unanswered ticks kept per kind (no planner for a while must not grow memory)

    def __init__(self, mode: str, max_lag_ns: int) -> None:
        if mode not in ("stamp", "latest"):
            raise ValueError(f"subgoal_sync must be stamp or latest, got {mode!r}")
        self.mode, self.max_lag_ns = mode, max_lag_ns
        self.reset()

    def reset(self) -> None:
        self._states: dict[int, Snapshot] = {}
        self._subgoals: dict[int, np.ndarray] = {}
        self._latest: tuple[int, np.ndarray] | None = None
        self.answered = -1

    def add_state(self, s: Snapshot) -> tuple[Snapshot, np.ndarray] | None:
        if s.stamp_ns < self.answered:
            return None
        _put(self._states, s.stamp_ns, s, self.PENDING)
        if self.mode == "latest" and self._latest is not None and s.stamp_ns != self.answered:
            t, sg = self._latest
            if 0 <= s.stamp_ns - t <= self.max_lag_ns:
                return self._answer(s.stamp_ns, sg)
        return self._match(s.stamp_ns)

    def add_subgoal(self, stamp_ns: int, subgoal: np.ndarray) -> tuple[Snapshot, np.ndarray] | None:
        if self._latest is None or stamp_ns >= self._latest[0]:
            self._latest = (stamp_ns, subgoal)
        if stamp_ns < self.answered:
            return None
        _put(self._subgoals, stamp_ns, subgoal, self.PENDING)
        return self._match(stamp_ns)

    def is_repeat(self, stamp_ns: int) -> bool:
        """A re-sent tick (lockstep resend) that was answered already."""
        return stamp_ns == self.answered

    def _match(self, stamp: int) -> tuple[Snapshot, np.ndarray] | None:
        if stamp not in self._states or stamp not in self._subgoals:
            return None
        return self._answer(stamp, self._subgoals[stamp])

    def _answer(self, stamp: int, subgoal: np.ndarray) -> tuple[Snapshot, np.ndarray]:
        s = self._states.pop(stamp)
        self._subgoals.pop(stamp, None)
        for d in (self._states, self._subgoals):
            for old in [k for k in d if k <= stamp]:
                del d[old]
        self.answered = stamp
        return s, subgoal


def _put(d: dict, key: int, value: object, keep: int) -> None:
    d[key] = value
    if len(d) > keep:
        del d[min(d)]
