"""The controller's command limits, as an arm's actuator applies them after any policy.

The 4-d action moves the gripper target by ``action * action_scale`` metres per control
tick, so an xyz action is a Cartesian velocity ``a * action_scale / dt``. The limiter
bounds the speed (norm, direction kept) and the change of velocity between ticks
(acceleration), and replaces non-finite output by a stop. A stop (watchdog, NaN) is not
acceleration limited: stopping at once is the safe reaction.

It lives with the environments because it is part of what a policy acts through: the
controller node applies it on the graph, ``ControllerLimits`` in an environment (training
with ``controller_limits: true``, ``lgr2 evaluate --controller-limits``), the same code.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np

from lgr2_ros.world import workspace as ws
from lgr2_ros.world.tasks import spec as task_spec


@dataclass(frozen=True)
class LimitConfig:
    max_speed: float = 1.0  # m/s; the full action (1.0) is 1.25 m/s per axis
    max_accel: float = 25.0  # m/s^2; 1.0 m/s of velocity change per 0.04 s tick
    dt: float = ws.CONTROL_DT
    action_scale: float = ws.ACTION_SCALE

    @classmethod
    def for_task(cls, task: str, **limits: float) -> LimitConfig:
        """``limits`` (max_speed, max_accel) on ``task``'s control tick: its period and action
        scale (the kitchen's differ from the arm tasks'), as the controller node applies them."""
        tick = task_spec(task)
        return cls(
            **{k: float(v) for k, v in limits.items()}, dt=tick.control_dt, action_scale=tick.action_scale
        )

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_accel", "dt", "action_scale"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")


class CommandLimiter:
    """Stateful clamp: remembers the last commanded velocity and gripper value."""

    def __init__(self, config: LimitConfig | None = None) -> None:
        self.config = config or LimitConfig()
        self.reset()

    def reset(self) -> None:
        self.velocity = np.zeros(3)
        self.grip = 1.0  # open, as every episode starts: a stop before any command must not close it

    def configure(self, **changes: float) -> LimitConfig:
        """New limits (``max_speed=...``, ``max_accel=...``) for the next command on.

        Raises ValueError, the limits unchanged, for a value LimitConfig refuses.
        """
        config = replace(self.config, **{k: float(v) for k, v in changes.items()})
        self.config = config  # one assignment: a command being limited sees the old or the new
        return config

    def velocity_of(self, action: np.ndarray) -> np.ndarray:
        c = self.config
        return np.asarray(action, dtype=float)[:3] * c.action_scale / c.dt

    def stop(self) -> np.ndarray:
        """Zero motion, gripper held where it was (opening it could drop a held block)."""
        self.velocity = np.zeros(3)
        return np.array([0.0, 0.0, 0.0, self.grip])

    def limit(self, action: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """The command to send and what was limited ("nan", "shape", "speed", "accel", "range")."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (4,):
            return self.stop(), ["shape"]
        if not np.all(np.isfinite(a)):
            return self.stop(), ["nan"]
        c = self.config
        reasons: list[str] = []
        if np.any(np.abs(a) > 1.0):
            reasons.append("range")
            a = np.clip(a, -1.0, 1.0)
        v = a[:3] * c.action_scale / c.dt
        speed = float(np.linalg.norm(v))
        if speed > c.max_speed:
            v *= c.max_speed / speed
            reasons.append("speed")
        dv = v - self.velocity
        max_dv = c.max_accel * c.dt
        if float(np.linalg.norm(dv)) > max_dv * (1 + 1e-9):
            v = self.velocity + dv * (max_dv / float(np.linalg.norm(dv)))
            reasons.append("accel")
            speed = float(np.linalg.norm(v))
            if speed > c.max_speed * (1 + 1e-9):  # slowing down from above a lowered limit
                v *= c.max_speed / speed
                reasons.append("speed")
        self.velocity = v
        self.grip = float(a[3])
        if "speed" not in reasons and "accel" not in reasons:
            return a.copy(), reasons  # unlimited: the action itself, to the bit (lockstep = in-process)
        return np.array([*(v * c.dt / c.action_scale), self.grip]), reasons


class ControllerLimits(gym.ActionWrapper):
    """``env`` whose actions pass the controller's limiter first, as they do on the deployed graph.

    A policy trained through it learns under the clamp; evaluated through it, one trained
    without shows what the limits cost. The limiter's memory (the last velocity) starts at rest
    with every episode.
    """

    def __init__(self, env: gym.Env, config: LimitConfig) -> None:
        super().__init__(env)
        self.limiter = CommandLimiter(config)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.limiter.reset()
        return self.env.reset(**kwargs)

    def action(self, action: Any) -> np.ndarray:
        return self.limiter.limit(action)[0]
