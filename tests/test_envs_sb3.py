"""stable-baselines3's HerReplayBuffer accepts the Fetch-frame tasks (the usual tool works)."""

from __future__ import annotations

import numpy as np
import pytest

import lgr2_ros.envs as lgr2_envs

sb3 = pytest.importorskip("stable_baselines3")


@pytest.mark.parametrize("task", ["maze", "pick_place", "bin"])
def test_sb3_sac_with_her_trains_a_few_hundred_steps(task: str) -> None:
    from stable_baselines3 import SAC, HerReplayBuffer

    env = lgr2_envs.make(task, width=32, height=24)
    model = SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_starts=250,
        batch_size=32,
        policy_kwargs={"net_arch": [32, 32]},
        train_freq=8,
        gradient_steps=1,
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=400)
    buf = model.replay_buffer
    assert buf.size() * buf.n_envs >= 400 - 1
    # Relabeled rewards come from our vectorised compute_reward: only 0 / -1.
    batch = buf.sample(64)
    assert set(np.unique(batch.rewards.numpy())) <= {0.0, -1.0}
    env.close()
