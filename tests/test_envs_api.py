"""The gymnasium goal-env interface of the Fetch-frame tasks, rewards, experts, rendering."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lgr2_ros.envs as lgr2_envs
from lgr2_ros.envs.experts import make_expert
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.tasks import TASKS

FETCH_TASKS = ["maze", "pick_place", "bin", "reach"]


@pytest.fixture(scope="module", params=FETCH_TASKS)
def env(request):
    e = lgr2_envs.make(request.param, width=96, height=72)
    yield e
    e.close()


def test_ids_are_registered_for_gymnasium_make() -> None:
    for task in ("maze", "pick_place", "bin", "kitchen"):
        assert TASKS[task].gym_id in gym.registry
    e = gym.make("lgr2/PickPlace-v0", width=32, height=24)
    assert e.spec.max_episode_steps == 49
    e.close()


def test_unknown_task_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="unknown task 'kitchenette'"):
        lgr2_envs.make("kitchenette")


def test_check_env_passes(env) -> None:
    check_env(env.unwrapped, skip_render_check=True)


def test_reset_is_deterministic_given_a_seed(env) -> None:
    a, _ = env.reset(seed=123)
    b, _ = env.reset(seed=123)
    c, _ = env.reset(seed=124)
    for k in a:
        assert np.array_equal(a[k], b[k])
    assert any(not np.array_equal(a[k], c[k]) for k in a)


def test_observation_layout(env) -> None:
    obs, info = env.reset(seed=0)
    base = env.unwrapped
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    assert obs["achieved_goal"].shape == obs["desired_goal"].shape == (3,)
    assert "is_success" in info
    expected = {"maze": 3 + 121, "pick_place": 20, "reach": 20, "bin": 23}[base.task_name]
    assert obs["observation"].shape == (expected,)
    assert np.all(base.subgoal_low < base.subgoal_high + 1e-12)


def test_compute_reward_batched_equals_per_sample(env) -> None:
    base = env.unwrapped
    rng = np.random.default_rng(0)
    g = rng.uniform(ws.WORKSPACE_LOW, ws.WORKSPACE_HIGH, size=(256, 3))
    a = g + rng.normal(scale=base.distance_threshold, size=g.shape)
    batched = base.compute_reward(a, g, {})
    single = np.array([base.compute_reward(a[i], g[i], {}) for i in range(len(g))])
    assert batched.shape == (256,)
    assert np.array_equal(batched, single)
    assert set(np.unique(batched)) <= {0.0, -1.0}
    assert 0 < (batched == 0).sum() < 256
    assert base.compute_reward(g[:4].reshape(2, 2, 3), g[:4].reshape(2, 2, 3), {}).shape == (2, 2)


def test_goal_override_through_reset_options(env) -> None:
    base = env.unwrapped
    if base.task_name == "maze":
        obs, _ = env.reset(seed=0)
        goal = base._cell_xyz(base.layout.free_cells()[-1])
    elif base.task_name == "bin":
        obs, _ = env.reset(seed=0)
        goal = base.goal
    else:
        goal = np.array([1.35, 0.80, 0.55])
    obs, _ = env.reset(seed=0, options={"goal": goal})
    assert np.allclose(obs["desired_goal"], goal)
    with pytest.raises(ValueError, match="outside the workspace"):
        env.reset(seed=0, options={"goal": [3.0, 0.0, 0.5]})
    with pytest.raises(ValueError, match="3 finite numbers"):
        env.reset(seed=0, options={"goal": [np.nan, 0.7, 0.5]})


@pytest.mark.parametrize("task", ["maze", "pick_place", "bin"])
def test_scripted_expert_succeeds_on_95_percent_of_50_seeds(task: str) -> None:
    env = lgr2_envs.make(task, width=32, height=24)
    expert = make_expert(env)
    wins = 0
    for seed in range(50):
        obs, _ = env.reset(seed=seed)
        expert.reset()
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(expert.act(obs))
            done = term or trunc
        wins += info["is_success"]
    env.close()
    assert wins >= 48, f"{task} expert solved {wins}/50"


def test_random_actions_do_not_solve_pick_place() -> None:
    """Keeps the expert test honest: success needs the grasp, not luck."""
    env = lgr2_envs.make("pick_place", width=32, height=24)
    rng = np.random.default_rng(0)
    wins = 0
    for seed in range(10):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 4))
            done = term or trunc
        wins += info["is_success"]
    env.close()
    assert wins <= 1


def test_render_and_depth_match_the_table_geometry() -> None:
    env = lgr2_envs.make("pick_place", width=160, height=120, render_mode="rgb_array")
    env.reset(seed=0)
    base = env.unwrapped
    rgb = env.render()
    rgb2, depth = base.render_rgbd()
    info = base.camera_info()
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8 and rgb.std() > 10
    assert np.array_equal(rgb, rgb2)
    assert depth.shape == (120, 160) and depth.dtype == np.float32
    # A bare table point a little off the centre (clear of gripper and block).
    table_point = np.array([1.45, 0.55, ws.TABLE_TOP_Z])
    u, v, z = info.project(table_point)
    measured = depth[round(v), round(u)]
    assert measured == pytest.approx(z, abs=0.01)
    back = info.deproject(np.array(round(u)), np.array(round(v)), np.array(measured))
    assert back[2] == pytest.approx(ws.TABLE_TOP_Z, abs=0.01)
    # Intrinsics of a D435 colour stream (fy ~ 615 px at 480 rows).
    assert info.fy * 480 / 120 == pytest.approx(615, rel=0.02)
    env.close()


def test_block_is_visible_where_the_camera_model_says() -> None:
    env = lgr2_envs.make("pick_place", width=160, height=120)
    base = env.unwrapped
    env.reset(seed=4)
    rgb, depth = base.render_rgbd()
    u, v, z = base.camera_info().project(base.block_pos)
    px = rgb[round(v), round(u)].astype(int)
    assert px[0] > 150 and px[1] < 90 and px[2] < 90, f"expected the red block at ({u:.0f},{v:.0f}), saw {px}"
    assert depth[round(v), round(u)] == pytest.approx(z, abs=0.03)
    env.close()


@pytest.mark.parametrize("task", ["maze", "pick_place", "bin", "reach", "kitchen"])
def test_obs_layout_names_contiguous_slices_that_cover_the_observation(task) -> None:
    env = lgr2_envs.make(task, width=16, height=16)
    u = env.unwrapped
    obs, _ = env.reset(seed=0)
    spans = sorted(u.obs_layout.values())
    assert spans[0][0] == 0 and spans[-1][1] == obs["observation"].shape[0]
    assert all(a[1] == b[0] for a, b in itertools.pairwise(spans))
    assert isinstance(u.goal_layout, str) and u.goal_layout
    if "gripper_pos" in u.obs_layout:
        a, b = u.obs_layout["gripper_pos"]
        np.testing.assert_allclose(obs["observation"][a:b], u.grip_pos)
    if u.goal_layout.startswith("block"):
        a, b = u.obs_layout["block_pos"]
        np.testing.assert_allclose(obs["observation"][a:b], obs["achieved_goal"])
    env.close()


def test_a_variant_task_is_its_base_task_to_the_expert_and_the_language_stage() -> None:
    from lgr2_ros.world.tasks import spec

    env = lgr2_envs.make("easy_maze")
    assert env.unwrapped.task_name == spec("easy_maze").base == "maze"
    assert spec("maze").base == "maze"
    env.close()
