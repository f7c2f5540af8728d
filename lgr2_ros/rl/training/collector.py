"""Collection in a thread while the learner updates (the config's ``overlap: true``).

The serial cycle collects its episodes, stores them, then takes their updates, so one core
waits for the other half of the work. With overlap, cycle k stores the episodes the collector
finished during cycle k-1, refreshes the collector's copy of the actor and normalisers
(``ActingCopy.sync``, while nothing else runs), starts it on cycle k+1's episodes and takes cycle k's
updates meanwhile; the first cycle (and one after a run whose budget was spent) collects
before it updates. Storing, counting and the update budget are the serial cycle's, on the
same episodes with the same reset seeds.

Policy lag: cycle k+1's episodes are acted by the actor before cycle k's updates, one cycle
behind the serial loop: ``utd`` x the steps of one cycle (``episodes_per_cycle`` episodes), e.g.
100 updates at UTD 1 with two 50-step episodes, 10 at ``utd=0.1``; the normalisers are not
behind (they include cycle k's episodes, as in the serial loop).

Determinism: the collector acts with its own numpy generator (exploration) and its own torch
generator (the actor's noise), both seeded from the run's seed and saved in the checkpoint
with the episodes collected but not yet stored, while the learner keeps the algorithm's
generators (replay sampling) and torch's global one (its update noise). No stream is shared
between the threads, so a run is a function of its seed and resumes bit for bit; it is not
the serial run (other exploration draws, the lag above).
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from typing import Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

from lgr2_ros.rl.core.config import Config
from lgr2_ros.rl.core.rollout import Episode
from lgr2_ros.rl.core.sac import ActingCopy
from lgr2_ros.rl.training.demo_starts import DemoStarts

# the collector's streams, apart from the env's, the algorithm's and the demonstration starts'
_STREAM = 0xC011EC7

Block = list[tuple[Episode, dict[str, float]]]


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of training episode ``episode`` (the serial loop's too)."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


@runtime_checkable
class Overlappable(Protocol):
    """What an algorithm offers to be collected for in another thread (flat SAC + HER has it)."""

    def rollout_episode(
        self, env: gym.Env, seed: int, random_actions: bool, agent, rng: np.random.Generator
    ) -> tuple[Episode, dict[str, float]]: ...

    def store_episode(self, ep: Episode) -> None: ...

    def acting_copy(self, seed: int) -> ActingCopy: ...


class Collector:
    """Episodes for the next cycle, collected in one helper thread with a synced copy of the actor."""

    def __init__(self, algo: Overlappable, env: gym.Env, cfg: Config, seed: int) -> None:
        self.algo, self.env, self.cfg, self.seed = algo, env, cfg, seed
        torch_seed, np_seed = np.random.SeedSequence([seed, _STREAM]).generate_state(2, np.uint64)
        self.acting = algo.acting_copy(int(torch_seed))
        self.rng = np.random.default_rng(int(np_seed))
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="collector")
        self._running: Future | None = None

    def collect(self, steps: int, episodes: int) -> Block:
        """The next cycle's episodes, given the steps and episodes stored so far: as the serial
        cycle, at least one, none begun once ``total_steps`` is reached, random during warm-up."""
        cfg, block, taken = self.cfg, [], 0
        for i in range(cfg.episodes_per_cycle):
            if taken > 0 and steps + taken >= cfg.total_steps:
                break
            warm = steps + taken < cfg.warmup_steps
            seed = episode_seed(self.seed, episodes + i)
            ep, stats = self.algo.rollout_episode(self.env, seed, warm, self.acting, self.rng)
            if isinstance(self.env, DemoStarts):
                stats = {**stats, "demo_start": float(self.env.start_tick >= 0)}
            block.append((ep, stats))
            taken += ep.steps
        return block

    def collect_now(self, steps: int, episodes: int) -> Block:
        """``collect`` in this thread, with the actor as it is now."""
        self.acting.sync()
        return self.collect(steps, episodes)

    def start(self, steps: int, episodes: int) -> None:
        """Sync the acting copy (the learner is idle now), then ``collect`` in the collector's thread."""
        if self._running is not None:
            raise RuntimeError("the collector is already collecting; wait() for its block first")
        self.acting.sync()
        self._running = self._pool.submit(self.collect, steps, episodes)

    def wait(self) -> Block:
        """The block ``start`` began (its error, if the thread raised one)."""
        if self._running is None:
            return []
        running, self._running = self._running, None
        return running.result()

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "torch_rng": self.acting.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.acting.generator.set_state(state["torch_rng"])

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
