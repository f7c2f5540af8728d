"""Demonstration starts: recorded simulator states restore exactly, the wrapper's choices follow the
reset seed, the trainer uses them for training episodes only, bad states and tasks fail clearly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.algos.demos import collect_demonstrations
from lgr2_ros.rl.algos.registry import load_policy
from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.training.demo_starts import DemoStarts, demo_starts
from lgr2_ros.rl.training.trainer import Trainer


@pytest.fixture(scope="module")
def demo():
    env = make_env("pick_place")
    return collect_demonstrations(env, 1, seed=3, record_states=True)[0]


def test_recorded_states_match_the_episode(demo) -> None:
    assert demo.states.shape[0] == demo.steps
    env = make_env("pick_place")
    for t in (0, demo.steps // 2, demo.steps - 1):
        obs, _ = env.reset(seed=123, options={"state": demo.states[t]})
        np.testing.assert_allclose(obs["observation"], demo.obs[t], atol=1e-9)
        np.testing.assert_allclose(obs["achieved_goal"], demo.ag[t], atol=1e-9)


def test_a_restored_state_continues_like_the_demonstration(demo) -> None:
    env = make_env("pick_place")
    t = demo.steps // 3
    env.reset(seed=5, options={"state": demo.states[t]})
    for a in demo.action[t : t + 5]:
        obs, *_ = env.step(a)
    np.testing.assert_allclose(obs["observation"], demo.obs[t + 5], atol=1e-6)


def test_the_goal_stays_the_resets_own(demo) -> None:
    env = make_env("pick_place")
    plain, _ = env.reset(seed=11)
    started, _ = env.reset(seed=11, options={"state": demo.states[-1]})
    np.testing.assert_array_equal(started["desired_goal"], plain["desired_goal"])
    assert not np.allclose(started["achieved_goal"], plain["achieved_goal"])


def test_bad_states_are_refused(demo) -> None:
    env = make_env("pick_place")
    with pytest.raises(ValueError, match="finite numbers"):
        env.reset(options={"state": demo.states[0][:-1]})
    bad = demo.states[0].copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="finite numbers"):
        env.reset(options={"state": bad})
    maze = make_env("maze")
    with pytest.raises(ValueError, match="cannot start"):
        maze.reset(options={"state": maze.unwrapped.sim_state()})


def test_choices_follow_the_seed_at_the_asked_rate(demo) -> None:
    a = DemoStarts(make_env("pick_place"), demo.states, prob=0.5)
    b = DemoStarts(make_env("pick_place"), demo.states, prob=0.5)
    ticks = []
    for seed in range(400):
        obs_a, _ = a.reset(seed=seed)
        obs_b, _ = b.reset(seed=seed)
        assert a.start_tick == b.start_tick
        np.testing.assert_array_equal(obs_a["observation"], obs_b["observation"])
        if a.start_tick >= 0:
            np.testing.assert_allclose(obs_a["observation"], demo.obs[a.start_tick], atol=1e-9)
        ticks.append(a.start_tick)
    started = np.asarray(ticks) >= 0
    assert 0.4 < started.mean() < 0.6
    assert len(set(np.asarray(ticks)[started])) > demo.steps // 2  # spread over the demonstration


def test_an_explicit_state_is_left_alone(demo) -> None:
    w = DemoStarts(make_env("pick_place"), demo.states, prob=1.0)
    obs, _ = w.reset(seed=0, options={"state": demo.states[0]})
    assert w.start_tick == -1
    np.testing.assert_allclose(obs["observation"], demo.obs[0], atol=1e-9)


def test_wrapper_refuses_bad_arguments(demo) -> None:
    with pytest.raises(ValueError, match="demo_start_prob"):
        DemoStarts(make_env("pick_place"), demo.states, prob=0.0)
    with pytest.raises(ValueError, match="non-empty"):
        DemoStarts(make_env("pick_place"), demo.states[:0], prob=0.5)
    with pytest.raises(ValueError, match="cannot start"):
        demo_starts(make_env("maze"), 1, 0, 0.5)
    with pytest.raises(ValueError, match="demo_start_prob"):
        make_config("cpu", {"demo_start_prob": 1.5})


def test_trainer_starts_training_episodes_only(tmp_path: Path) -> None:
    cfg = make_config(
        "cpu",
        {
            "hidden": 32,
            "layers": 2,
            "batch_size": 32,
            "total_steps": 6 * 49,
            "warmup_steps": 100,
            "eval_every_steps": 6 * 49,
            "eval_episodes": 2,
            "checkpoint_every_steps": 10_000,
            "demo_episodes": 1,
            "demo_start_prob": 1.0,
        },
    )
    trainer = Trainer("pick_place", "sac", 0, cfg, tmp_path, progress=False, tensorboard=False)
    assert isinstance(trainer.train_env, DemoStarts) and trainer.eval_env is not trainer.train_env
    trainer.train()
    header, *rows = (tmp_path / "metrics.csv").read_text().splitlines()
    column = header.split(",").index("train/demo_start")
    assert float(rows[-1].split(",")[column]) == 1.0
    # the demonstration the agent imitates is an ordinary start, not a restored state
    np.testing.assert_allclose(trainer.algo.demos.obs[0, 0, :3], [1.30, 0.75, 0.52], atol=1e-9)
    # the exported policy records the demonstration and how training used it, and still loads
    meta = json.loads((tmp_path / "policy" / "metadata.json").read_text())
    assert meta["demonstration"] == {
        "episodes": 1,
        "source": "lgr2_ros.envs.experts scripted expert",
        "weights": "demonstration",
        "start_prob": 1.0,
    }
    demo = torch.load(tmp_path / "policy" / "demonstration.pt", weights_only=True)
    assert demo["action"].shape == (49, 4)
    load_policy(tmp_path / "policy", env=make_env("pick_place"), task="pick_place")


def test_kitchen_states_restore_the_arm_its_target_and_the_devices() -> None:
    env = make_env("kitchen")
    demo = collect_demonstrations(env, 1, seed=3, record_states=True)[0]
    layout = env.unwrapped.obs_layout
    ee, target = slice(*layout["ee_pos"]), slice(*layout["ee_target"])
    t = demo.steps // 2  # the microwave open, the knob being turned
    obs, _ = env.reset(seed=7, options={"state": demo.states[t]})
    np.testing.assert_allclose(obs["achieved_goal"], demo.ag[t], atol=1e-9)
    # a step's site position is from its last substep's start, a restored one from the state: 2 ms apart
    np.testing.assert_allclose(obs["observation"][ee], demo.obs[t][ee], atol=1e-4)
    np.testing.assert_allclose(obs["observation"][target], demo.obs[t][target], atol=1e-9)
    for a in demo.action[t : t + 5]:
        obs, *_ = env.step(a)
    # that 2 ms offset moves the first target a little; the knob is in contact: within 1 mm, 0.01 rad
    np.testing.assert_allclose(obs["observation"][ee], demo.obs[t + 5][ee], atol=1e-3)
    np.testing.assert_allclose(obs["achieved_goal"], demo.ag[t + 5], atol=1e-2)
    with pytest.raises(ValueError, match="finite numbers from kitchen"):
        env.reset(options={"state": demo.states[t][:-1]})
