"""Two-level goal-conditioned SAC: the machinery LGR2, HIER and HAC share.

Every k ticks the higher level (SAC on [observation, final goal g*]) emits a subgoal in
the task's bounded subgoal space (its tanh action scaled onto ``subgoal_low..high``;
coordinates where low == high, such as the maze's table height, are fixed and not part of
its action). The lower level (SAC on [observation, subgoal], HER over the whole episode,
reward -1{||achieved - subgoal|| > eps} from the task's ``compute_reward``) acts every
tick. The subclasses differ only in what they store for the higher level and how it is
rewarded (``high_replay``), which is the question the paper asks.

Options are ``options.HierOptions`` (``cfg.extra``). Non-stationarity is measured as the mean
distance between each subgoal and the achieved goal k ticks later, per episode, and the
higher-level reward drift: the higher-level rows of one fixed probe episode re-simulated from
their saved MuJoCo states under the current and under an earlier lower policy, and re-scored.
"""

from __future__ import annotations

import copy
import dataclasses
from abc import abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import mujoco
import numpy as np
import torch

from lgr2_ros.envs import horizon
from lgr2_ros.envs.fetch_frame import SIM_STATE, sim_state
from lgr2_ros.envs.maze import MazeEnv
from lgr2_ros.rl.algos.base import Algorithm
from lgr2_ros.rl.algos.demos import (
    collect_demonstrations,
    demo_arrays,
    demo_buffer,
    demonstration_metadata,
    demonstration_weights,
)
from lgr2_ros.rl.algos.options import HierOptions
from lgr2_ros.rl.core import policy_io
from lgr2_ros.rl.core.config import Config
from lgr2_ros.rl.core.high_replay import HighReplay, HighRows
from lgr2_ros.rl.core.replay import EpisodeReplay, FinalGoalReplay, RewardFn, env_reward_fn
from lgr2_ros.rl.core.rollout import Episode
from lgr2_ros.rl.core.sac import METRICS, SACAgent
from lgr2_ros.world.maze_route import Mazes
from lgr2_ros.world.tasks import default_k

KIND = "hierarchical"


class SubgoalSpace:
    """The bounded achieved-goal box; the higher level outputs only its free (low < high) coordinates.

    ``radius=None`` (the paper's): the action is the subgoal's position in the box. With a
    ``radius`` r (HIRO-style relative subgoals) it is an offset in [-r, r] from ``origin``, the
    achieved goal where the segment starts, so every subgoal lies within one segment's reach;
    subgoals are clipped to the box either way. ``reach`` R (maze only) then cuts the subgoal to
    what a straight move from ``origin`` gets to: at most R away and short of the first wall on
    the way (read from the observation), so no subgoal asks the lower level to cross a wall.
    """

    WALL_MARGIN = 0.02  # m kept from the wall a reach-cut subgoal stops at

    def __init__(
        self, low: np.ndarray, high: np.ndarray, radius: float | None = None, reach: float | None = None
    ) -> None:
        self.low, self.high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        if self.low.shape != self.high.shape or np.any(self.high < self.low):
            raise ValueError(f"bad subgoal bounds {self.low} .. {self.high}")
        self.free = self.high > self.low
        if not self.free.any():
            raise ValueError("the subgoal space has no free coordinate")
        for name, v in (("radius", radius), ("reach", reach)):
            if v is not None and not v > 0:
                raise ValueError(f"subgoal {name} must be > 0 (or None), got {v}")
        self.radius = None if radius is None else float(radius)
        self.reach = None if reach is None else float(reach)

    @classmethod
    def of(cls, env: gym.Env, radius: float | None = None, reach: float | None = None) -> SubgoalSpace:
        u = env.unwrapped
        if reach is not None and not isinstance(u, MazeEnv):
            raise ValueError("subgoal_reach cuts subgoals at the maze's walls; this task has none")
        return cls(u.subgoal_low, u.subgoal_high, radius, reach)

    @property
    def action_low(self) -> np.ndarray:
        return self.low[self.free] if self.radius is None else np.full(int(self.free.sum()), -self.radius)

    @property
    def action_high(self) -> np.ndarray:
        return self.high[self.free] if self.radius is None else np.full(int(self.free.sum()), self.radius)

    def _origin(self, origin: np.ndarray | None) -> np.ndarray:
        if origin is None:
            raise ValueError("relative or reach-cut subgoals need the achieved goal the segment starts from")
        return np.asarray(origin, np.float64)

    def subgoal(
        self, action: np.ndarray, origin: np.ndarray | None = None, obs: np.ndarray | None = None
    ) -> np.ndarray:
        """Higher-level actions (..., n_free) -> full subgoals (..., goal_dim), clipped to the box
        (``obs``, the segment's first observation, only for ``reach``)."""
        full = np.broadcast_to(self.low, (*action.shape[:-1], self.low.shape[0])).copy()
        if self.radius is not None:
            action = self._origin(origin)[..., self.free] + action
        full[..., self.free] = action
        full = np.clip(full, self.low, self.high)
        if self.reach is None:
            return full
        if obs is None:
            raise ValueError("reach-cut subgoals need the observation (the maze's walls)")
        o = np.broadcast_to(self._origin(origin), full.shape).reshape(-1, full.shape[-1])
        flat = full.reshape(-1, full.shape[-1]).copy()
        step = flat[:, :2] - o[:, :2]
        scale = np.minimum(1.0, self.reach / np.maximum(np.linalg.norm(step, axis=-1), 1e-12))
        target = o[:, :2] + scale[:, None] * step
        mazes = Mazes.from_obs(np.broadcast_to(obs, (*full.shape[:-1], np.shape(obs)[-1])))
        flat[:, :2] = mazes.visible_point(o, target, self.WALL_MARGIN)
        return flat.reshape(full.shape)

    def action(self, subgoal: np.ndarray, origin: np.ndarray | None = None) -> np.ndarray:
        """Achieved goals -> the higher-level action that asks for them (HAC's hindsight action)."""
        g = np.clip(subgoal, self.low, self.high)[..., self.free]
        if self.radius is None:
            return g
        return np.clip(g - self._origin(origin)[..., self.free], -self.radius, self.radius)


def explore(
    agent: SACAgent,
    obs: np.ndarray,
    goal: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    cfg: Config,
    rng: np.random.Generator,
    random_action: bool,
) -> np.ndarray:
    """Appendix A.1 exploration: uniform with probability random_eps, else the SAC sample plus noise."""
    if random_action or rng.random() < cfg.random_eps:
        return rng.uniform(low, high)
    a = agent.act(obs[None], goal[None])[0]
    if cfg.noise_eps > 0:
        a = a + cfg.noise_eps * (high - low) / 2 * rng.standard_normal(a.shape[0])
    return np.clip(a, low, high)


@dataclass
class HierEpisode:
    """One two-level episode: per-tick arrays (L+1 or L rows) and per-segment ones (n rows)."""

    obs: np.ndarray  # (L+1, obs_dim)
    ag: np.ndarray  # (L+1, goal_dim)
    goal: np.ndarray  # (L, goal_dim) g*
    subgoal: np.ndarray  # (L, goal_dim) the subgoal active at each tick
    action: np.ndarray  # (L, act_dim)
    env_reward: np.ndarray  # (L,)
    high_action: np.ndarray  # (n, n_free)
    tested: np.ndarray  # (n,) bool, HAC subgoal test (lower level acted without noise)
    success: float
    k: int

    @property
    def steps(self) -> int:
        return self.action.shape[0]

    @property
    def starts(self) -> np.ndarray:
        return np.arange(self.high_action.shape[0]) * self.k

    @property
    def ends(self) -> np.ndarray:
        return np.minimum(self.starts + self.k, self.steps)

    def segment_return(self) -> np.ndarray:
        """Sum of the k environment rewards of each segment (HIER's higher-level reward)."""
        return np.add.reduceat(self.env_reward, self.starts).astype(np.float32)

    def subgoal_distance(self) -> np.ndarray:
        """||subgoal_i - achieved goal at the segment's end||: the non-stationarity the paper plots."""
        return np.linalg.norm(self.ag[self.ends] - self.subgoal[self.starts], axis=-1)

    def subgoal_goal_distance(self) -> np.ndarray:
        """||subgoal_i - g*||: near 0 everywhere means the higher level only passes g* on (no
        decomposition; the two levels then act as one flat goal-conditioned policy)."""
        return np.linalg.norm(self.goal[self.starts] - self.subgoal[self.starts], axis=-1)

    def subgoal_step(self) -> np.ndarray:
        """||subgoal_i - achieved goal at the segment's start||: how far the lower level is sent."""
        return np.linalg.norm(self.ag[self.starts] - self.subgoal[self.starts], axis=-1)


class LowLevelPolicy:
    """The lower level alone: ``act(obs)`` with ``obs["desired_goal"]`` = the current subgoal
    (the ROS controller node's contract, the README's ROS section)."""

    def __init__(self, low: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> None:
        self.low = low

    def reset(self) -> None:
        """Stateless between ticks."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.low(obs["observation"], obs["desired_goal"])


class HierarchicalPolicy:
    """The deterministic two-level controller: a subgoal every k ticks, a lower action every tick.

    ``act(obs)`` (``desired_goal`` = g*) runs both levels, as evaluation needs; ``subgoal(obs)``
    is the higher level alone (the ROS planner node calls it every k ticks) and ``low_level``
    the lower level alone (for the ROS controller node, whose ``desired_goal`` is the subgoal).
    """

    def __init__(
        self,
        high: Callable[[np.ndarray, np.ndarray], np.ndarray],
        low: Callable[[np.ndarray, np.ndarray], np.ndarray],
        space: SubgoalSpace,
        k: int,
    ) -> None:
        self.high, self.low, self.space, self.k = high, low, space, k
        self.low_level = LowLevelPolicy(low)
        self.t = 0
        self.current_subgoal = space.low.copy()

    def reset(self) -> None:
        self.t = 0

    def subgoal(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The higher level's subgoal (full achieved-goal coordinates, inside the bounds) for g*."""
        high = self.high(obs["observation"], obs["desired_goal"])
        return self.space.subgoal(high, obs["achieved_goal"], obs["observation"])

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        if self.t % self.k == 0:
            self.current_subgoal = self.subgoal(obs)
        self.t += 1
        return self.low(obs["observation"], self.current_subgoal)

    @classmethod
    def from_folder(cls, folder: Path, meta: dict) -> HierarchicalPolicy:
        """Load an exported two-level policy (see ``Hierarchical.metadata`` for the keys)."""
        levels = {}
        for name in ("high", "low"):
            level = meta["levels"][name]
            levels[name] = policy_io.FlatPolicy(level, policy_io.load_weights(folder, meta, level["weights"]))

        def call(p: policy_io.FlatPolicy) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
            return lambda o, g: p.act({"observation": o, "desired_goal": g})

        space = SubgoalSpace(
            np.asarray(meta["subgoal_low"]),
            np.asarray(meta["subgoal_high"]),
            meta.get("subgoal_radius"),
            meta.get("subgoal_reach"),
        )
        return cls(call(levels["high"]), call(levels["low"]), space, int(meta["k"]))


def _agent_call(agent: SACAgent) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    return lambda o, g: agent.act(o[None], g[None], deterministic=True)[0]


class DriftProbe:
    """Re-simulates one stored episode's segments under two lower policies and re-scores them.

    The probe is the first episode collected with the learned policies; its MuJoCo state at
    each segment start is saved, so a re-run from there replays the same physics with
    another lower policy. Reset with the episode's seed restores everything a state does
    not hold (maze walls, goal).
    """

    def __init__(self) -> None:
        self.seed: int | None = None
        self.states: np.ndarray | None = None
        self.obs = self.subgoal = self.goal = None

    @property
    def ready(self) -> bool:
        return self.seed is not None

    def record(self, seed: int, states: np.ndarray, ep: HierEpisode) -> None:
        self.seed, self.states = seed, states
        self.obs, self.subgoal, self.goal = ep.obs[ep.starts], ep.subgoal[ep.starts], ep.goal[ep.starts]

    def rerun(self, env: gym.Env, low: Callable[[np.ndarray, np.ndarray], np.ndarray], k: int):
        """(achieved goal after k ticks, sum of the k env rewards) per probe segment."""
        env.reset(seed=self.seed)
        u = env.unwrapped
        ends, returns = [], []
        for state, obs, subgoal in zip(self.states, self.obs, self.subgoal, strict=True):
            mujoco.mj_setState(u.model, u.data, state, SIM_STATE)
            mujoco.mj_forward(u.model, u.data)
            o, total = {"observation": obs}, 0.0
            for _ in range(k):
                o, r, *_ = u.step(low(o["observation"], subgoal))
                total += r
            ends.append(o["achieved_goal"])
            returns.append(total)
        return np.asarray(ends, np.float32), np.asarray(returns, np.float32)

    def state_dict(self) -> dict:
        return {
            "seed": self.seed,
            "states": self.states,
            "obs": self.obs,
            "subgoal": self.subgoal,
            "goal": self.goal,
        }

    def load_state_dict(self, state: dict) -> None:
        self.seed, self.states = state["seed"], state["states"]
        self.obs, self.subgoal, self.goal = state["obs"], state["subgoal"], state["goal"]


class Hierarchical(Algorithm):
    """Two SAC levels; subclasses define the higher-level rows, their reward and how it is re-scored."""

    kind: ClassVar[str] = KIND
    Options: ClassVar[type] = HierOptions
    rows_per_segment: ClassVar[int] = 1  # HAC: a hindsight-action row and maybe a penalty row
    uses_subgoal_tests: ClassVar[bool] = False

    def __init__(self, env: gym.Env, task: str, cfg: Config, seed: int) -> None:
        super().__init__(env, task, cfg, seed)
        self.horizon = horizon(env)
        self.opts = self.opts.resolved(self.horizon, default_k(self.horizon))
        self.k = self.opts.k
        self.space = SubgoalSpace.of(env, self.opts.subgoal_radius, self.opts.subgoal_reach)
        self.rng = np.random.default_rng(seed)
        self.low_reward = env_reward_fn(env)
        self.low = SACAgent(self.obs_dim, self.goal_dim, self.act_dim, cfg, self.act_low, self.act_high)
        low_args = (cfg.buffer_size, self.horizon, self.obs_dim, self.goal_dim, self.act_dim, self.low_reward)
        if self.opts.low_final_goal_p > 0:
            self.low_replay = FinalGoalReplay(*low_args, cfg.relabel_k, final_p=self.opts.low_final_goal_p)
        else:
            self.low_replay = EpisodeReplay(*low_args, cfg.relabel_k)
        n_free = int(self.space.free.sum())
        hg = self.opts.high_gamma
        high_cfg = cfg if hg is None else dataclasses.replace(cfg, gamma=float(hg))
        self.high = SACAgent(
            self.obs_dim,
            self.goal_dim,
            n_free,
            high_cfg,
            self.space.action_low,
            self.space.action_high,
            self.high_reward_low(),
            self.high_return_low(),
        )
        self.high_replay = HighReplay(
            self.low_replay.capacity,
            self.horizon,
            self.k,
            self.rows_per_segment,
            self.obs_dim,
            self.goal_dim,
            n_free,
            *self.high_reward(),
            n_step=self.opts.high_n_step,
            gamma=high_cfg.gamma,
        )
        self.demos: EpisodeReplay | None = None
        self.demo_episodes: list[Episode] = []
        if cfg.demo_episodes > 0:
            self.demo_episodes = collect_demonstrations(env, cfg.demo_episodes, seed)
            lower = [self.subgoal_demo(d) for d in self.demo_episodes]
            self.demos = demo_buffer(lower, self.horizon, self.low_reward, cfg.relabel_k)
            self.low.update_normalizers(*demo_arrays(lower))
        self.probe = DriftProbe()
        self.drift_reference: SACAgent | None = None
        self.learned_episodes = 0

    # ---- what the subclasses choose ---------------------------------------------------------------
    @abstractmethod
    def high_reward(self) -> tuple[RewardFn | None, str, int]:
        """(reward_fn or None for the stored reward, score_on, relabel_k) for the higher-level replay."""

    @abstractmethod
    def high_reward_low(self) -> float | None:
        """The most negative reward of one higher-level step (for the TD-target clip)."""

    def high_return_low(self) -> float | None:
        """The higher level's TD-target floor, if tighter than high_reward_low / (1 - gamma)."""
        return None

    @property
    def high_relabel_k(self) -> int:
        """Hindsight goals per real one for the higher level (``HierOptions.high_relabel_k``)."""
        return self.cfg.relabel_k if self.opts.high_relabel_k is None else self.opts.high_relabel_k

    @property
    def high_horizon(self) -> int:
        """Higher-level actions per episode: the segments of k ticks in the episode's length."""
        return -(-self.horizon // self.k)

    @abstractmethod
    def segment_reward(
        self,
        obs: np.ndarray,
        reached: np.ndarray,
        subgoal: np.ndarray,
        goal: np.ndarray,
        env_return: np.ndarray,
    ) -> np.ndarray:
        """The higher-level reward this method gives a segment from s_t (``obs``), for the drift probe."""

    def high_rows(self, ep: HierEpisode) -> HighRows:
        """One row per segment: (s_t, g*, g_t, sum of the k lower rewards, s_{t+k})."""
        s, e = ep.starts, ep.ends
        n = s.shape[0]
        return HighRows(
            segment=np.arange(n),
            obs=ep.obs[s],
            next_obs=ep.obs[e],
            goal=ep.goal[s],
            action=ep.high_action,
            subgoal=ep.subgoal[s],
            reward=ep.segment_return(),
            discount=np.ones(n, np.float32),
            fixed=np.zeros(n, bool),
        )

    # ---- demonstrations ---------------------------------------------------------------------------
    def subgoal_demo(self, demo: Episode) -> Episode:
        """A demonstration for the lower level: its goal at tick t is the achieved goal at the end of
        t's segment, the subgoal a perfect higher level would have set."""
        t = np.arange(demo.steps)
        end = np.minimum((t // self.k + 1) * self.k, demo.steps)
        return dataclasses.replace(demo, goal=demo.ag[end].copy())

    # ---- acting -----------------------------------------------------------------------------------
    def run_episode(
        self, env: gym.Env, seed: int, random_actions: bool, snapshot: bool = False
    ) -> tuple[HierEpisode, np.ndarray | None]:
        """Exploration episode; with ``snapshot`` also the MuJoCo state at each segment start."""
        obs, _ = env.reset(seed=seed)
        cfg, space, u = self.cfg, self.space, env.unwrapped
        tick: dict[str, list] = {
            "obs": [obs["observation"]],
            "ag": [obs["achieved_goal"]],
            "goal": [],
            "subgoal": [],
            "action": [],
            "env_reward": [],
        }
        high_actions, tested, states = [], [], []
        info: dict = {}
        t, subgoal, test = 0, space.low, False
        while True:
            if t % self.k == 0:
                ha = explore(
                    self.high,
                    obs["observation"],
                    obs["desired_goal"],
                    space.action_low,
                    space.action_high,
                    cfg,
                    self.rng,
                    random_actions,
                )
                subgoal = space.subgoal(ha, obs["achieved_goal"], obs["observation"])
                test = self.uses_subgoal_tests and not random_actions
                test = test and self.rng.random() < self.opts.subgoal_test_prob
                high_actions.append(ha)
                tested.append(test)
                if snapshot:
                    states.append(sim_state(u.model, u.data))
            if test:  # HAC's subgoal test: the lower level acts without exploration noise
                action = self.low.act(obs["observation"][None], subgoal[None], deterministic=True)[0]
            else:
                action = explore(
                    self.low,
                    obs["observation"],
                    subgoal,
                    self.act_low,
                    self.act_high,
                    cfg,
                    self.rng,
                    random_actions,
                )
            tick["goal"].append(obs["desired_goal"])
            tick["subgoal"].append(subgoal)
            obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
            tick["obs"].append(obs["observation"])
            tick["ag"].append(obs["achieved_goal"])
            tick["action"].append(action)
            tick["env_reward"].append(reward)
            t += 1
            if terminated or truncated:
                break
        ep = HierEpisode(
            **{name: np.asarray(v, np.float32) for name, v in tick.items()},
            high_action=np.asarray(high_actions, np.float32),
            tested=np.asarray(tested, bool),
            success=float(info.get("is_success", 0.0)),
            k=self.k,
        )
        return ep, (np.asarray(states) if snapshot else None)

    def collect_episode(self, env: gym.Env, seed: int, random_actions: bool) -> dict[str, float]:
        # the drift probe re-simulates from saved MuJoCo states: not possible through a ROS graph
        simulated = hasattr(env.unwrapped, "model")
        record = simulated and not random_actions and not self.probe.ready and self.opts.drift_every > 0
        ep, states = self.run_episode(env, seed, random_actions, snapshot=record)
        if record:
            self.probe.record(seed, states, ep)
        goals = [ep.subgoal, ep.ag]
        if isinstance(self.low_replay, FinalGoalReplay):  # the lower level also trains on g*
            self.low_replay.add_episode(ep.obs, ep.ag, ep.subgoal, ep.action, final_goal=ep.goal)
            goals.append(ep.goal)
        else:
            self.low_replay.add_episode(ep.obs, ep.ag, ep.subgoal, ep.action)
        self.low.update_normalizers(ep.obs, np.concatenate(goals))
        self.high_replay.add_episode(ep.ag, self.high_rows(ep))
        self.high.update_normalizers(ep.obs[ep.starts], np.concatenate([ep.goal, ep.ag]))
        stats = {
            "steps": ep.steps,
            "success": ep.success,
            "return": float(ep.env_reward.sum()),
            "subgoal_distance": float(ep.subgoal_distance().mean()),
            "subgoal_goal_distance": float(ep.subgoal_goal_distance().mean()),
            "subgoal_step": float(ep.subgoal_step().mean()),
        }
        if not random_actions:
            self.learned_episodes += 1
            if self.probe.ready and self.learned_episodes % max(self.opts.drift_every, 1) == 0:
                stats["hi_reward_drift"] = self.measure_drift(env)
        return stats

    # ---- non-stationarity -------------------------------------------------------------------------
    def probe_rewards(self, env: gym.Env, low: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
        """The probe segments' higher-level rewards with ``low(obs, subgoal) -> action`` as the lower
        policy, re-simulated in ``env`` (the training env between two episodes: each reset is seeded)."""
        reached, env_return = self.probe.rerun(env, low, self.k)
        return self.segment_reward(self.probe.obs, reached, self.probe.subgoal, self.probe.goal, env_return)

    def measure_drift(self, env: gym.Env) -> float:
        """Mean |r(current lower policy) - r(lower policy at the previous measurement)| on the probe."""
        now = self.probe_rewards(env, _agent_call(self.low))
        ref = self.drift_reference
        before = now if ref is None else self.probe_rewards(env, _agent_call(ref))
        self.drift_reference = copy.deepcopy(self.low)
        return float(np.abs(now - before).mean())

    # ---- learning ---------------------------------------------------------------------------------
    @property
    def updates(self) -> int:
        return self.low.updates

    def update(self, n: int) -> dict[str, float]:
        if n <= 0 or self.low_replay.size == 0:
            return {}
        m = max(1, round(n * self.opts.high_updates_ratio))
        low_total, high_total = torch.zeros(len(METRICS)), torch.zeros(len(METRICS))
        for _ in range(n):
            demo = None if self.demos is None else self.demos.sample(self.cfg.demo_batch, self.rng)
            low_total += self.low.update(self.low_replay.sample(self.cfg.batch_size, self.rng), demo)
        for _ in range(m):
            high_total += self.high.update(self.high_replay.sample(self.cfg.batch_size, self.rng))
        out = {f"train/low_{k}": v for k, v in zip(METRICS, (low_total / n).tolist(), strict=True)}
        out |= {f"train/high_{k}": v for k, v in zip(METRICS, (high_total / m).tolist(), strict=True)}
        return out

    def eval_policy(self) -> HierarchicalPolicy:
        return HierarchicalPolicy(_agent_call(self.high), _agent_call(self.low), self.space, self.k)

    # ---- state ------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "low": self.low.state_dict(),
            "high": self.high.state_dict(),
            "low_replay": self.low_replay.state_dict(),
            "high_replay": self.high_replay.state_dict(),
            "rng": self.rng.bit_generator.state,
            "probe": self.probe.state_dict(),
            "drift_reference": None if self.drift_reference is None else self.drift_reference.state_dict(),
            "learned_episodes": self.learned_episodes,
        }

    def load_state_dict(self, state: dict) -> None:
        self.low.load_state_dict(state["low"])
        self.high.load_state_dict(state["high"])
        self.low_replay.load_state_dict(state["low_replay"])
        self.high_replay.load_state_dict(state["high_replay"])
        self.rng.bit_generator.state = state["rng"]
        self.probe.load_state_dict(state["probe"])
        self.drift_reference = None
        if state["drift_reference"] is not None:
            self.drift_reference = copy.deepcopy(self.low)
            self.drift_reference.load_state_dict(state["drift_reference"])
        self.learned_episodes = int(state["learned_episodes"])

    # ---- export -----------------------------------------------------------------------------------
    def level_metadata(self, agent: SACAgent, weights: str) -> dict:
        """One level in the flat policy format, so ``policy_io.FlatPolicy`` (and a ROS node) loads it."""
        cfg = self.cfg
        return {
            "obs_dim": agent.obs_dim,
            "goal_dim": agent.goal_dim,
            "act_dim": agent.act_dim,
            "network": {"hidden": cfg.hidden, "layers": cfg.layers, "activation": cfg.activation},
            "obs_encoding": agent.encoding.name,
            "normalizer": {
                "obs_mean": agent.obs_norm.mean.tolist(),
                "obs_std": agent.obs_norm.std.tolist(),
                "goal_mean": agent.goal_norm.mean.tolist(),
                "goal_std": agent.goal_norm.std.tolist(),
                "clip": cfg.norm_clip,
                "clip_obs": cfg.clip_obs,
            },
            "action_scale": agent.action_scale.tolist(),
            "action_bias": agent.action_bias.tolist(),
            "weights": weights,
        }

    def extra_metadata(self) -> dict:
        return {}

    def metadata(self, info: dict) -> dict:
        return {
            **self.task_metadata(),
            "k": self.k,
            "horizon": self.horizon,
            "subgoal_low": self.space.low.tolist(),
            "subgoal_high": self.space.high.tolist(),
            "subgoal_free": self.space.free.tolist(),
            "subgoal_radius": self.space.radius,
            "subgoal_reach": self.space.reach,
            "levels": {
                "high": self.level_metadata(self.high, "high_actor"),
                "low": self.level_metadata(self.low, "low_actor"),
            },
            "demonstration": demonstration_metadata(self.demo_episodes, self.cfg.demo_start_prob),
            "options": dataclasses.asdict(self.opts),
            "preset": self.cfg.preset,
            "seed": self.seed,
            **self.extra_metadata(),
            **info,
        }

    def export(self, folder: Path, info: dict) -> Path:
        weights = {"high_actor": self.high.actor.state_dict(), "low_actor": self.low.actor.state_dict()}
        weights |= demonstration_weights(self.demo_episodes)
        return policy_io.write_policy_folder(folder, self.metadata(info), weights)
