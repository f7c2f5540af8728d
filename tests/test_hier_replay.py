"""Higher-level relabeling (Algorithm 1, lines 10-17) and r_phi's independence from the lower policy."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lgr2_ros.envs import make as make_env
from lgr2_ros.language import RewardFunction, RewardParams, translate
from lgr2_ros.rl.algos.hier import HIER
from lgr2_ros.rl.algos.lgr2 import LGR2, LGR2NoHER
from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.core.high_replay import HighReplay, HighRows

pytestmark = pytest.mark.usefixtures("one_torch_thread")


EPS = 0.05
K, H, G = 3, 9, 3


def r_phi(achieved: np.ndarray, goal: np.ndarray, obs: np.ndarray | None = None) -> np.ndarray:
    return -(np.linalg.norm(achieved - goal, axis=-1) > EPS).astype(np.float32)


def episode(rng: np.random.Generator, offset: float) -> tuple[np.ndarray, HighRows]:
    """A random walk of H ticks, its 3 segments stored with a stored reward no r_phi can give (-7)."""
    ag = (offset + np.cumsum(rng.normal(0, 0.03, (H + 1, G)), axis=0)).astype(np.float32)
    obs = np.concatenate([ag, np.full((H + 1, 1), offset)], axis=1).astype(np.float32)
    s = np.arange(0, H, K)
    n = s.shape[0]
    sub = rng.normal(offset, 0.1, (n, G)).astype(np.float32)
    rows = HighRows(
        segment=np.arange(n),
        obs=obs[s],
        next_obs=obs[s + K],
        goal=np.full((n, G), offset + 0.1, np.float32),
        action=sub[:, :2],
        subgoal=sub,
        reward=np.full(n, -7.0, np.float32),
        discount=np.ones(n, np.float32),
        fixed=np.zeros(n, bool),
    )
    return ag, rows


def filled(score_on: str = "reached", relabel_k: int = 4, reward_fn=r_phi) -> HighReplay:
    rng = np.random.default_rng(0)
    buf = HighReplay(8, H, K, 1, G + 1, G, 2, reward_fn, score_on, relabel_k)
    for e in range(5):
        buf.add_episode(*episode(rng, float(e)))
    return buf


def test_rphi_replaces_the_stored_reward_without_her() -> None:
    buf = filled(relabel_k=0)
    b = buf.sample(512, np.random.default_rng(1))
    end = buf.end_tick(b.episode, b.t // K)
    assert np.all(b.goal_t == -1)
    np.testing.assert_array_equal(b.goal, buf.goal[b.episode, b.t // K])
    np.testing.assert_array_equal(b.reward, r_phi(buf.ag[b.episode, end], b.goal))
    assert not np.any(b.reward == -7.0)


def test_her_goals_come_from_later_in_the_same_trajectory_and_rewards_are_recomputed() -> None:
    buf = filled()
    b = buf.sample(4096, np.random.default_rng(2))
    her = b.goal_t >= 0
    assert 0.75 < her.mean() < 0.85  # relabel_k=4: 80 % hindsight goals
    end = buf.end_tick(b.episode, b.t // K)
    assert np.all(b.goal_t[her] >= end[her]) and np.all(b.goal_t[her] <= H)
    np.testing.assert_array_equal(b.goal[her], buf.ag[b.episode[her], b.goal_t[her]])
    # each episode's walk starts at its own offset: a goal from another episode would be far off
    assert np.all(np.abs(b.goal[her, 0] - b.episode[her]) < 0.5)
    np.testing.assert_array_equal(b.reward, r_phi(buf.ag[b.episode, end], b.goal))
    assert (b.reward[her] == 0).mean() > (b.reward[~her] == 0).mean()  # hindsight densifies r_phi


def test_rphi_on_subgoal_scores_the_subgoal() -> None:
    buf = filled("subgoal")
    b = buf.sample(1024, np.random.default_rng(3))
    row = b.t // K
    np.testing.assert_array_equal(b.reward, r_phi(buf.subgoal[b.episode, row], b.goal))


def test_stored_reward_without_reward_fn_and_fixed_rows() -> None:
    b = filled(relabel_k=0, reward_fn=None).sample(256, np.random.default_rng(4))
    assert np.all(b.reward == -7.0)
    with pytest.raises(ValueError, match="hindsight"):
        HighReplay(4, H, K, 1, 4, 3, 2, None, "reached", 4)
    buf = filled()
    buf.fixed[:, 0], buf.discount[:, 0] = True, 0.0
    b = buf.sample(2048, np.random.default_rng(5))
    first = b.t == 0
    assert (
        np.all(b.goal_t[first] == -1) and np.all(b.reward[first] == -7.0) and np.all(b.discount[first] == 0)
    )
    assert np.all(b.discount[~first] == 1)


def test_n_step_rows_sum_the_next_segments_and_bootstrap_after_the_last() -> None:
    gamma, n = 0.7, 2
    one, multi = filled("subgoal"), filled("subgoal")
    multi.n_step, multi.gamma = n, gamma
    a, b = one.sample(2048, np.random.default_rng(6)), multi.sample(2048, np.random.default_rng(6))
    for name in ("obs", "goal", "action", "episode", "t", "goal_t"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))  # the same draws
    for i in range(b.reward.shape[0]):
        e, row = b.episode[i], b.t[i] // K
        rows = list(range(row, min(row + n, multi.rows[e])))
        want = sum(gamma**j * r_phi(multi.subgoal[e, r], b.goal[i]) for j, r in enumerate(rows))
        assert b.reward[i] == pytest.approx(want, abs=1e-6)
        np.testing.assert_array_equal(b.next_obs[i], multi.next_obs[e, rows[-1]])
        assert b.discount[i] == pytest.approx(gamma ** (len(rows) - 1))
    last = b.t // K == H // K - 1
    assert last.any() and (~last).any()  # both a full window and one cut at the episode's end
    np.testing.assert_array_equal(a.reward[last], b.reward[last])
    assert np.any(a.reward[~last] != b.reward[~last])


def test_n_step_needs_one_row_per_segment() -> None:
    with pytest.raises(ValueError, match="one row per segment"):
        HighReplay(4, H, K, 2, 4, 3, 2, r_phi, "reached", 4, n_step=2)


def tiny_cfg(**extra) -> object:
    return make_config("cpu", {"hidden": 16, "layers": 2, "batch_size": 64, "extra": {"k": 15, **extra}})


@pytest.fixture(scope="module")
def maze_env():
    return make_env("maze")


def collect(algo, env, n: int = 3) -> None:
    for i in range(n):
        algo.collect_episode(env, 100 + i, random_actions=i == 0)


ROUTE = "go to the bottom right room through the gates, subgoals within 20 cm"


@pytest.mark.parametrize("cls", [LGR2, LGR2NoHER])
@pytest.mark.parametrize("instruction", [None, ROUTE])
def test_higher_level_rewards_do_not_depend_on_the_lower_policy(cls, instruction, maze_env) -> None:
    torch.manual_seed(0)
    params = None if instruction is None else translate("maze", instruction).to_dict()
    algo = cls(maze_env, "maze", tiny_cfg(drift_every=0, reward_params=params), 0)
    collect(algo, maze_env)
    before = algo.high_replay.sample(512, np.random.default_rng(7))
    with torch.no_grad():
        for p in algo.low.actor.parameters():
            p.normal_()  # a completely different lower policy
    after = algo.high_replay.sample(512, np.random.default_rng(7))
    np.testing.assert_array_equal(before.reward, after.reward)
    np.testing.assert_array_equal(before.goal, after.goal)
    assert not np.any(before.reward == -float(algo.k))  # never the stored k-step sum of a failed segment


def test_drift_probe_separates_hier_from_lgr2_on_subgoals() -> None:
    """Re-simulating the same stored segments under two lower policies changes HIER's reward
    (the sum of lower rewards) but not LGR2's r_phi of the subgoal."""
    env = make_env("easy_maze")
    goal = np.asarray(env.unwrapped.easy_goal)

    def stay(obs: np.ndarray, subgoal: np.ndarray) -> np.ndarray:
        return np.zeros(4)

    def to_goal(obs: np.ndarray, subgoal: np.ndarray) -> np.ndarray:
        return np.append(np.clip((goal - obs[:3]) / 0.05, -1, 1), 0.0)

    results = {}
    for name, cls, extra in (("hier", HIER, {}), ("lgr2", LGR2, {"rphi_on": "subgoal"})):
        torch.manual_seed(0)
        algo = cls(env, "maze", tiny_cfg(k=5, drift_every=1000, **extra), 0)
        collect(algo, env)
        assert algo.probe.ready
        a = algo.probe_rewards(env, stay)
        np.testing.assert_array_equal(a, algo.probe_rewards(env, stay))  # the re-simulation is deterministic
        results[name] = (a, algo.probe_rewards(env, to_goal))
    stayed, reached = results["hier"]
    assert np.all(reached >= stayed) and reached.sum() > stayed.sum()
    np.testing.assert_array_equal(*results["lgr2"])


def test_lgr2_scores_each_subgoal_from_its_own_segment_start(maze_env) -> None:
    """With the maze route terms r_phi is r^H(s_t, g*, g_t): the reward of a sampled row is r_phi of
    its subgoal and (relabeled) goal, read against the walls and gripper of that row's s_t."""
    torch.manual_seed(0)
    params = translate("maze", ROUTE).to_dict()
    algo = LGR2(maze_env, "maze", tiny_cfg(drift_every=0, reward_params=params), 0)
    collect(algo, maze_env)
    buf = algo.high_replay
    b = buf.sample(512, np.random.default_rng(3))
    subgoal = buf.subgoal[b.episode, b.t // algo.k]  # LGR2 stores one row per segment
    r_phi = RewardFunction(RewardParams.from_dict(params))
    np.testing.assert_allclose(b.reward, r_phi(subgoal, b.goal, obs=b.obs), rtol=1e-6)
    assert not np.all(np.isin(b.reward, [0.0, -1.0]))  # the dense terms are in
    shifted = b.obs.copy()
    shifted[:, :3] = b.goal  # the same subgoals seen from elsewhere score differently
    assert not np.allclose(r_phi(subgoal, b.goal, obs=shifted), b.reward)
