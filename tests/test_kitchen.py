"""Physics checks of the goal-conditioned Franka kitchen and its scripted expert."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from lgr2_ros.envs.camera import D435_FOVY_DEG
from lgr2_ros.envs.kitchen import DEFAULT_GOAL, KitchenEnv
from lgr2_ros.envs.kitchen_expert import GRASP_HEIGHT, KitchenExpert

EXPERT_SEEDS = range(100, 108)


@pytest.fixture(scope="module")
def env() -> KitchenEnv:
    e = KitchenEnv()
    yield e
    e.close()


def test_reset_is_deterministic_and_takes_a_goal(env: KitchenEnv) -> None:
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    c, _ = env.reset(seed=4)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["observation"], c["observation"])
    np.testing.assert_array_equal(a["desired_goal"], DEFAULT_GOAL)
    obs, _ = env.reset(seed=3, options={"goal": [-0.5, -0.7, -0.005]})
    np.testing.assert_array_equal(obs["desired_goal"], [-0.5, -0.7, -0.005])
    assert env.observation_space.contains(obs)


def test_out_of_range_actions_are_clipped_and_nan_rejected(env: KitchenEnv) -> None:
    env.reset(seed=5)
    clipped, *_ = env.step(np.array([1.0, -1.0, 1.0, 1.0]))
    env.reset(seed=5)
    wild, *_ = env.step(np.array([7.0, -3.0, 2.5, 40.0]))
    np.testing.assert_allclose(wild["observation"], clipped["observation"])
    for bad in (np.array([0.0, np.nan, 0.0, 0.0]), np.array([np.inf, 0.0, 0.0, 0.0]), np.zeros(3)):
        with pytest.raises(ValueError, match="4 finite numbers"):
            env.step(bad)
    with pytest.raises(ValueError, match="3 finite numbers"):
        env.reset(seed=0, options={"goal": [np.nan, -0.88, -0.01]})


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_offset_command_moves_the_end_effector_by_that_offset(
    env: KitchenEnv, axis: int, sign: float
) -> None:
    """Six unit steps along one axis, then a pause to let the servos settle: the hand ends up
    about ``6 * action_scale`` away along that axis (a little less where the arm is slower
    than commanded and the target's lead cap trims the command) and barely moves sideways."""
    env.reset(seed=6)
    start = env.ee_position
    action = np.zeros(4)
    action[axis] = sign
    for _ in range(6):
        env.step(action)
    for _ in range(6):
        env.step(np.zeros(4))
    moved = env.ee_position - start
    expected = 6 * env.action_scale
    assert 0.75 * expected < sign * moved[axis] < 1.05 * expected
    assert np.abs(np.delete(moved, axis)).max() < 0.01


def test_arm_holds_still_without_commands(env: KitchenEnv) -> None:
    env.reset(seed=7)
    start = env.ee_position
    for _ in range(25):
        env.step(np.array([0.0, 0.0, 0.0, 1.0]))
    assert np.linalg.norm(env.ee_position - start) < 2e-3


def test_compute_reward_batched_equals_per_sample(env: KitchenEnv) -> None:
    rng = np.random.default_rng(0)
    desired = np.broadcast_to(DEFAULT_GOAL, (4, 50, 3))
    achieved = desired + rng.uniform(-0.45, 0.45, size=(4, 50, 3))
    batched = env.compute_reward(achieved, desired, {})
    assert batched.shape == (4, 50)
    single = np.array(
        [
            [env.compute_reward(a, d, {}) for a, d in zip(ra, rd, strict=True)]
            for ra, rd in zip(achieved, desired, strict=True)
        ]
    )
    np.testing.assert_array_equal(batched, single)
    assert set(np.unique(batched)) == {-1.0, 0.0}


def test_success_needs_both_the_microwave_and_the_burner(env: KitchenEnv) -> None:
    goal = DEFAULT_GOAL
    both = goal + np.array([0.25, 0.2, 0.0])
    micro_only = goal + np.array([0.1, 0.35, 0.0])
    burner_only = goal + np.array([-0.31, 0.0, 0.0])
    np.testing.assert_array_equal(
        env.compute_reward(np.stack([both, micro_only, burner_only]), goal, {}), [0, -1, -1]
    )
    obs, info = env.reset(seed=1)
    assert info["is_success"] == 0.0
    obs, info = env.reset(seed=1, options={"goal": obs["achieved_goal"]})
    assert info["is_success"] == 1.0
    obs, reward, terminated, truncated, info = env.step(np.zeros(4))
    assert reward == info["is_success"] - 1.0 == 0.0
    assert not terminated and not truncated


def test_render_rgb_and_depth_from_the_d435() -> None:
    env = KitchenEnv(render_mode="rgb_array", width=160, height=120)
    try:
        env.reset(seed=0)
        rgb = env.render()
        assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8 and rgb.std() > 10
        rgb2, depth = env.render_rgbd()
        np.testing.assert_array_equal(rgb, rgb2)
        assert depth.shape == (120, 160) and depth.dtype == np.float32
        assert np.isfinite(depth).all() and depth.min() > 0.3 and depth.max() < 6.0
        info = env.camera_info()
        assert info.fy == pytest.approx(0.5 * 120 / np.tan(np.deg2rad(D435_FOVY_DEG) / 2))
        # The microwave handle's front surface is where the camera model says it is.
        handle = env.data.site_xpos[env.model.site("microhandle_site").id]
        u, v, z = info.project(handle)
        assert 0 <= u < 160 and 0 <= v < 120
        assert depth[round(v), round(u)] == pytest.approx(z, abs=0.05)
        np.testing.assert_allclose(info.deproject(u, v, z), handle, atol=1e-6)
    finally:
        env.close()


def test_gymnasium_env_checker_passes() -> None:
    env = KitchenEnv()
    try:
        check_env(env)
    finally:
        env.close()


def test_expert_opens_the_microwave_and_turns_the_knob(env: KitchenEnv) -> None:
    expert = KitchenExpert(env)
    successes = []
    for seed in EXPERT_SEEDS:
        obs, _ = env.reset(seed=seed)
        expert.reset()
        for _ in range(289):
            action = expert.act(obs)
            assert env.action_space.contains(action)
            obs, _, _, _, info = env.step(action)
            assert np.all(obs["achieved_goal"] >= env.subgoal_low - 0.02)
            assert np.all(obs["achieved_goal"] <= env.subgoal_high + 0.02)
        successes.append(info["is_success"])
    assert np.mean(successes) >= 0.95


def test_expert_without_a_model_reads_the_same_geometry(env: KitchenEnv) -> None:
    own, default = KitchenExpert(env.model), KitchenExpert()
    for angle in (0.0, -0.4, -0.8):
        np.testing.assert_allclose(default.handle(angle), own.handle(angle), atol=1e-9)
        np.testing.assert_allclose(default.push_point(angle), own.push_point(angle), atol=1e-9)
    # The grasp point follows the real handle as the door swings (it sits GRASP_HEIGHT above it).
    for door in (-0.3, -0.9):
        env.reset(seed=0)
        env.data.qpos[env.model.jnt_qposadr[env.model.joint("microwave").id]] = door
        obs, *_ = env.step(np.array([0.0, 0.0, 0.0, 1.0]))
        handle = env.data.site_xpos[env.model.site("microhandle_site").id]
        expected = handle + np.array([0.0, 0.0, GRASP_HEIGHT])
        np.testing.assert_allclose(own.handle(obs["achieved_goal"][0]), expected, atol=1e-3)


def test_expert_follows_a_different_goal(env: KitchenEnv) -> None:
    goal = np.array([-0.45, -0.55, -0.003])
    expert = KitchenExpert(env)
    obs, _ = env.reset(seed=9, options={"goal": goal})
    expert.reset()
    for _ in range(289):
        obs, _, _, _, info = env.step(expert.act(obs))
    assert info["is_success"] == 1.0
    default_success = env.compute_reward(obs["achieved_goal"], np.array([-0.75, -0.88, -0.01]), {})
    assert obs["achieved_goal"][0] > -0.7 and default_success == -1.0
