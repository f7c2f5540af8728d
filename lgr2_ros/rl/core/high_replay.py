"""Higher-level replay: one row per k-tick segment, relabeled when sampled (Algorithm 1, lines 10-17).

A row is (s_t, g*, g_t, r, s_{t+k}) plus its segment index; the episode also keeps the
achieved goal of every tick, so hindsight goals come from the same higher-level
trajectory. At sample time the reward is

- ``reward_fn is None`` (HIER): the stored reward, the sum of the k lower rewards;
- otherwise (LGR2, HAC): ``reward_fn(point, goal, obs=s_t)`` recomputed for the (possibly
  relabeled) goal, with ``point`` the achieved goal reached at the end of the segment
  (``score_on="reached"``) or the subgoal itself (``score_on="subgoal"``).

With ``n_step`` n > 1 (one row per segment only) a row's return sums the rewards of its
segment and the next n - 1 of the same episode, each scored as above for the row's (possibly
relabeled) goal and discounted by gamma per segment, and bootstraps from the state after the
last of them with gamma^n (the row's discount carries gamma^(n-1)); near the episode's end it
sums what is left. A sparse success a few segments later then reaches the row in one update
instead of n chained ones.

Nothing here looks at a policy: the reward of a stored row is a function of the stored
arrays and the goal only, so a changing lower policy cannot change it. Rows flagged
``fixed`` (HAC's subgoal-testing penalties) keep their stored reward and goal, and carry
their own discount (0: no bootstrapping after a penalty).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgr2_ros.rl.core.replay import Batch, RewardFn

SCORE_ON = ("reached", "subgoal")


@dataclass
class HighRows:
    """The higher-level rows of one episode (R rows; HAC stores up to two per segment)."""

    segment: np.ndarray  # (R,) int, segment index i: the row spans ticks i*k .. min((i+1)*k, L)
    obs: np.ndarray  # (R, obs_dim) s_t
    next_obs: np.ndarray  # (R, obs_dim) s_{t+k}
    goal: np.ndarray  # (R, goal_dim) g*
    action: np.ndarray  # (R, act_dim) the higher-level action (free subgoal coordinates, env units)
    subgoal: np.ndarray  # (R, goal_dim) the full subgoal the action stands for
    reward: np.ndarray  # (R,) stored reward
    discount: np.ndarray  # (R,) 1, or 0 where the row ends the higher-level return
    fixed: np.ndarray  # (R,) bool, keep the stored reward and goal (never relabeled)


class HighReplay:
    def __init__(
        self,
        capacity_episodes: int,
        horizon: int,
        k: int,
        rows_per_segment: int,
        obs_dim: int,
        goal_dim: int,
        act_dim: int,
        reward_fn: RewardFn | None,
        score_on: str = "reached",
        relabel_k: int = 4,
        n_step: int = 1,
        gamma: float = 1.0,
    ) -> None:
        if score_on not in SCORE_ON:
            raise ValueError(f"score_on must be one of {SCORE_ON}, got {score_on!r}")
        if n_step > 1 and rows_per_segment != 1:
            raise ValueError("n-step returns chain one row per segment; this method stores more")
        if reward_fn is None and relabel_k > 0:
            raise ValueError("hindsight goals need a reward function to recompute the reward")
        self.capacity, self.horizon, self.k = max(1, capacity_episodes), horizon, k
        self.reward_fn, self.score_on = reward_fn, score_on
        self.future_p = 1.0 - 1.0 / (1.0 + relabel_k) if relabel_k > 0 else 0.0
        self.n_step, self.gamma = n_step, float(gamma)
        n, rows = self.capacity, rows_per_segment * -(-horizon // k)
        self.max_rows = rows
        self.ag = np.zeros((n, horizon + 1, goal_dim), np.float32)
        self.length = np.zeros(n, np.int64)
        self.rows = np.zeros(n, np.int64)
        self.segment = np.zeros((n, rows), np.int64)
        self.obs = np.zeros((n, rows, obs_dim), np.float32)
        self.next_obs = np.zeros((n, rows, obs_dim), np.float32)
        self.goal = np.zeros((n, rows, goal_dim), np.float32)
        self.action = np.zeros((n, rows, act_dim), np.float32)
        self.subgoal = np.zeros((n, rows, goal_dim), np.float32)
        self.reward = np.zeros((n, rows), np.float32)
        self.discount = np.zeros((n, rows), np.float32)
        self.fixed = np.zeros((n, rows), bool)
        self.size = 0
        self.next = 0

    _ROW_FIELDS = ("segment", "obs", "next_obs", "goal", "action", "subgoal", "reward", "discount", "fixed")

    def add_episode(self, ag: np.ndarray, rows: HighRows) -> None:
        """``ag``: achieved goals of ticks 0..L (L+1 rows); ``rows``: this episode's higher-level rows."""
        length, r = ag.shape[0] - 1, rows.segment.shape[0]
        if not 0 < length <= self.horizon or not 0 < r <= self.max_rows:
            raise ValueError(f"episode of {length} ticks and {r} rows does not fit this buffer")
        i = self.next
        self.ag[i, : length + 1] = ag
        self.length[i], self.rows[i] = length, r
        for name in self._ROW_FIELDS:
            getattr(self, name)[i, :r] = getattr(rows, name)
        self.next = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def end_tick(self, ep: np.ndarray, segment: np.ndarray) -> np.ndarray:
        return np.minimum((segment + 1) * self.k, self.length[ep])

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        if self.size == 0:
            raise RuntimeError("sampling from an empty higher-level replay buffer")
        ep = rng.integers(0, self.size, batch_size)
        row = (rng.random(batch_size) * self.rows[ep]).astype(np.int64)
        seg = self.segment[ep, row]
        end = self.end_tick(ep, seg)
        fixed = self.fixed[ep, row]
        goal = self.goal[ep, row].copy()
        her = (rng.random(batch_size) < self.future_p) & ~fixed
        # A hindsight goal: the achieved goal of a tick from the end of this segment to the episode's end.
        length = self.length[ep]
        future = end + (rng.random(batch_size) * (length - end + 1)).astype(np.int64)
        goal[her] = self.ag[ep[her], future[her]]
        # Row i + j is segment i + j (one row per segment when n_step > 1); steps stop at the episode's end.
        steps = np.where(fixed, 1, np.minimum(self.n_step, self.rows[ep] - row))
        rows = np.minimum(row[:, None] + np.arange(self.n_step), self.rows[ep][:, None] - 1)
        row_ep = np.broadcast_to(ep[:, None], rows.shape)
        if self.reward_fn is None:
            rewards = self.reward[row_ep, rows]
        else:
            ends = self.end_tick(row_ep, self.segment[row_ep, rows])
            point = self.ag[row_ep, ends] if self.score_on == "reached" else self.subgoal[row_ep, rows]
            goals = np.broadcast_to(goal[:, None], point.shape)
            g, o = goal.shape[-1], self.obs.shape[-1]
            obs = self.obs[row_ep, rows].reshape(-1, o)
            scored = self.reward_fn(point.reshape(-1, g), goals.reshape(-1, g), obs=obs)
            rewards = np.asarray(scored, np.float32).reshape(rows.shape)
            rewards[:, 0] = np.where(fixed, self.reward[ep, row], rewards[:, 0])
        j = np.arange(self.n_step)
        reward = (rewards * np.where(j < steps[:, None], np.float32(self.gamma) ** j, 0)).sum(axis=1)
        last = rows[np.arange(batch_size), steps - 1]
        return Batch(
            obs=self.obs[ep, row],
            goal=goal,
            action=self.action[ep, row],
            reward=reward.astype(np.float32),
            next_obs=self.next_obs[ep, last],
            episode=ep,
            t=seg * self.k,
            goal_t=np.where(her, future, -1),
            discount=self.discount[ep, last] * np.float32(self.gamma) ** (steps - 1).astype(np.float32),
        )

    _ALL = ("ag", "length", "rows", *_ROW_FIELDS)

    def state_dict(self) -> dict:
        n = self.size
        return {
            **{name: getattr(self, name)[:n].copy() for name in self._ALL},
            "size": self.size,
            "next": self.next,
        }

    def load_state_dict(self, state: dict) -> None:
        n = int(state["size"])
        if n > self.capacity or state["obs"].shape[1:] != self.obs.shape[1:]:
            raise ValueError("higher-level replay checkpoint does not match this buffer's capacity or shapes")
        for name in self._ALL:
            getattr(self, name)[:n] = state[name]
        self.size, self.next = n, int(state["next"])
