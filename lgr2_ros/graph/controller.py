"""The controller's core: lower-level policy toward the subgoal, then the limits."""

from __future__ import annotations

import numpy as np

from lgr2_ros.control.limits import CommandLimiter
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
        obs = self.builder.build(s, subgoal)
        try:
            raw = np.asarray(self.low.act(obs), dtype=float)
        except (ValueError, FloatingPointError) as e:
            return self.limiter.stop(), [f"policy_error: {e}"]
        return self.limiter.limit(raw)
