"""HER relabeling: future goals come from later in the same episode, rewards are recomputed; final goals."""

from __future__ import annotations

import numpy as np
import pytest

from lgr2_ros.rl.core.replay import EpisodeReplay, FinalGoalReplay

H, OBS, G, A = 10, 5, 3, 2


def tagged_episode(ep: int, length: int = H) -> tuple[np.ndarray, ...]:
    """Achieved goal at time t of episode ep is (ep, t, 0): every goal names where it came from."""
    t = np.arange(length + 1, dtype=np.float32)
    ag = np.stack([np.full_like(t, ep), t, np.zeros_like(t)], axis=1)
    obs = np.repeat(ag[:, :1], OBS, axis=1) + t[:, None] * 0.01
    goal = np.tile(np.array([[-1.0, -1.0, float(ep)]], np.float32), (length, 1))
    action = np.full((length, A), 0.5, np.float32)
    return obs, ag, goal, action


def reward_fn(achieved: np.ndarray, goal: np.ndarray, obs: np.ndarray | None = None) -> np.ndarray:
    return -(np.linalg.norm(achieved - goal, axis=-1) > 0.5).astype(np.float32)


@pytest.fixture
def buffer() -> EpisodeReplay:
    buf = EpisodeReplay(6 * H, H, OBS, G, A, reward_fn, relabel_k=4)
    for ep in range(9):  # wraps around the 6-episode ring
        buf.add_episode(*tagged_episode(ep, H if ep % 3 else H - 3))
    return buf


def test_ring_keeps_latest_episodes(buffer: EpisodeReplay) -> None:
    assert buffer.size == 6 and buffer.episodes_added == 9
    assert sorted(buffer.ag[:, 0, 0].astype(int)) == [3, 4, 5, 6, 7, 8]


def test_future_goals_are_later_achieved_goals_of_the_same_episode(buffer: EpisodeReplay) -> None:
    b = buffer.sample(20_000, np.random.default_rng(0))
    her = b.goal_t >= 0
    stored_ep = buffer.ag[b.episode, 0, 0]
    length = buffer.length[b.episode]
    # relabeled goals: same episode tag, strictly later time, within the episode
    assert np.all(b.goal[her, 0] == stored_ep[her])
    assert np.all(b.goal[her, 1] == b.goal_t[her])
    assert np.all(b.goal_t[her] > b.t[her])
    assert np.all(b.goal_t[her] <= length[her])
    assert np.all(b.t < length)
    # the others keep the episode's own desired goal
    assert np.all(b.goal[~her] == np.array([-1.0, -1.0, 0.0]) + np.array([0, 0, 1.0]) * stored_ep[~her, None])
    assert her.mean() == pytest.approx(0.8, abs=0.01)
    # t+1 reaches the final achieved goal: the future range includes the last state
    assert np.any(b.goal_t[her] == length[her])


def test_rewards_are_recomputed_with_the_plugged_in_function(buffer: EpisodeReplay) -> None:
    b = buffer.sample(4096, np.random.default_rng(1))
    next_ag = buffer.ag[b.episode, b.t + 1]
    np.testing.assert_array_equal(b.reward, reward_fn(next_ag, b.goal))
    # relabeled with the very next achieved goal -> success reward 0
    hit = b.goal_t == b.t + 1
    assert hit.any() and np.all(b.reward[hit] == 0.0)
    np.testing.assert_array_equal(b.next_obs, buffer.obs[b.episode, b.t + 1])
    buffer.reward_fn = lambda achieved, goal, obs: np.full(len(goal), 7.0, np.float32)
    assert np.all(buffer.sample(16, np.random.default_rng(2)).reward == 7.0)


def test_no_relabeling_with_k0_and_state_round_trip(buffer: EpisodeReplay) -> None:
    plain = EpisodeReplay(6 * H, H, OBS, G, A, reward_fn, relabel_k=0)
    plain.load_state_dict(buffer.state_dict())
    b = plain.sample(1000, np.random.default_rng(3))
    assert np.all(b.goal_t == -1)
    again = EpisodeReplay(6 * H, H, OBS, G, A, reward_fn)
    again.load_state_dict(buffer.state_dict())
    x, y = buffer.sample(64, np.random.default_rng(4)), again.sample(64, np.random.default_rng(4))
    np.testing.assert_array_equal(x.obs, y.obs)
    np.testing.assert_array_equal(x.goal, y.goal)


def test_bad_episode_shapes_are_rejected(buffer: EpisodeReplay) -> None:
    obs, ag, goal, action = tagged_episode(0)
    with pytest.raises(ValueError):
        buffer.add_episode(obs[:-1], ag, goal, action)
    with pytest.raises(ValueError):
        long = tagged_episode(0, H + 1)
        buffer.add_episode(*long)


def test_final_goal_replay_mixes_in_the_stored_final_goal() -> None:
    buf = FinalGoalReplay(6 * H, H, OBS, G, A, reward_fn, relabel_k=4, final_p=0.25)
    for ep in range(9):
        obs, ag, goal, action = tagged_episode(ep, H if ep % 3 else H - 3)
        final = np.tile(np.array([[7.0, float(ep), 7.0]], np.float32), (action.shape[0], 1))
        buf.add_episode(obs, ag, goal, action, final_goal=final)
    b = buf.sample(20_000, np.random.default_rng(0))
    stored_ep = buf.ag[b.episode, 0, 0]
    final = b.goal_t == FinalGoalReplay.FINAL
    assert final.mean() == pytest.approx(0.25, abs=0.01)
    assert np.all(
        b.goal[final] == np.stack([np.full(final.sum(), 7.0), stored_ep[final], np.full(final.sum(), 7.0)], 1)
    )
    her = b.goal_t >= 0  # the rest: HER at 0.8, the subgoal otherwise, as EpisodeReplay
    assert her.mean() == pytest.approx(0.75 * 0.8, abs=0.015)
    assert np.all(b.goal[her, 1] == b.goal_t[her]) and np.all(b.goal[~her & ~final, 0] == -1.0)
    np.testing.assert_array_equal(b.reward, reward_fn(buf.ag[b.episode, b.t + 1], b.goal))
    again = FinalGoalReplay(6 * H, H, OBS, G, A, reward_fn, relabel_k=4, final_p=0.25)
    again.load_state_dict(buf.state_dict())
    c = again.sample(512, np.random.default_rng(3))
    np.testing.assert_array_equal(c.goal, buf.sample(512, np.random.default_rng(3)).goal)
    plain = EpisodeReplay(6 * H, H, OBS, G, A, reward_fn)
    plain.add_episode(*tagged_episode(0))
    with pytest.raises(ValueError, match="no final goals"):
        again.load_state_dict(plain.state_dict())
    with pytest.raises(ValueError, match="must have the goal's shape"):
        buf.add_episode(*tagged_episode(0), final_goal=np.zeros((H - 1, G), np.float32))
    with pytest.raises(ValueError, match="final_p must lie in"):
        FinalGoalReplay(6 * H, H, OBS, G, A, reward_fn, final_p=1.0)
