"""Demonstration starts: some training episodes begin from a state the demonstration passed through.

Exploration on pick_place almost never closes the fingers on the block, so hindsight goals
mostly say "the block stays where it is". Starting a fraction of the training episodes from
the one demonstration's states (Nair et al. 2018 reset to demonstration states; Andrychowicz
et al. 2017 began half of pick-and-place's training episodes with the box in the gripper) puts
the agent where grasping and carrying happen. The goal is still the task's fresh random goal,
and evaluation episodes start as usual, so success is measured on the unchanged task.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from lgr2_ros.rl.algos.demos import collect_demonstrations

# the stream that decides demonstration starts, apart from the env's and the agent's
_STREAM = 0x5D5


class DemoStarts(gym.Wrapper):
    """With probability ``prob`` a reset restores one of ``states`` (drawn uniformly), chosen from
    the reset's seed so that a resumed run makes the same choices; ``start_tick`` says which
    (-1: an ordinary start)."""

    def __init__(self, env: gym.Env, states: np.ndarray, prob: float) -> None:
        super().__init__(env)
        if not 0.0 < prob <= 1.0:
            raise ValueError(f"demo_start_prob must be in (0, 1], got {prob}")
        _check_startable(env)
        self.states = np.asarray(states, np.float64)
        if self.states.ndim != 2 or len(self.states) == 0:
            raise ValueError(
                f"states must be a non-empty (n, state_dim) array, got shape {self.states.shape}"
            )
        self.prob = prob
        self.start_tick = -1
        self._unseeded = np.random.default_rng(_STREAM)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        options = dict(options or {})
        rng = self._unseeded if seed is None else np.random.default_rng([seed, _STREAM])
        self.start_tick = -1
        if "state" not in options and rng.random() < self.prob:
            self.start_tick = int(rng.integers(len(self.states)))
            options["state"] = self.states[self.start_tick]
        return self.env.reset(seed=seed, options=options)


def _check_startable(env: gym.Env) -> None:
    u = env.unwrapped
    if not getattr(u, "accepts_start_state", False):
        name = getattr(u, "task_name", type(u).__name__)
        raise ValueError(f"{name} cannot start episodes from a recorded simulator state (demo_start_prob)")


def demo_starts(
    env: gym.Env, episodes: int, seed: int, prob: float, into: gym.Env | None = None
) -> DemoStarts:
    """``into`` (``env`` by default, or a wrapper of it) starting from the states of the
    demonstrations an algorithm seeded with ``seed`` gets, recorded on ``env`` itself."""
    _check_startable(env)
    demos = collect_demonstrations(env, episodes, seed, record_states=True)
    return DemoStarts(env if into is None else into, np.concatenate([d.states for d in demos]), prob)
