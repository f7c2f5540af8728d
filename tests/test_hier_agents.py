"""Each hierarchy-family algorithm (and DAC) trains end to end through the core trainer and exports a policy
that loads without it; subgoals stay in their box; DAC's absorbing states and export fold."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from lgr2_ros.envs import horizon
from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.algos.dac import DAC, with_absorbing
from lgr2_ros.rl.algos.hac import HAC
from lgr2_ros.rl.algos.hierarchy import HierarchicalPolicy, SubgoalSpace
from lgr2_ros.rl.algos.lgr2 import LGR2
from lgr2_ros.rl.algos.registry import load_policy
from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.core.evaluation import run_episode
from lgr2_ros.rl.core.replay import FinalGoalReplay
from lgr2_ros.rl.training.trainer import Trainer
from lgr2_ros.world.maze_route import Mazes

pytestmark = pytest.mark.usefixtures("one_torch_thread")


CASES = [
    ("lgr2", "maze"),
    ("lgr2_no_her", "pick_place"),
    ("hier", "maze"),
    ("hac", "pick_place"),
    ("dac", "pick_place"),
]


def tiny(task: str, **kw):
    h = horizon(make_env(task))
    return make_config(
        "cpu",
        {
            "hidden": 16,
            "layers": 2,
            "batch_size": 32,
            "total_steps": 2 * h,
            "warmup_steps": h,
            "eval_every_steps": 10 * h,
            "eval_episodes": 1,
            "checkpoint_every_steps": 10 * h,
            "episodes_per_cycle": 1,
            "utd": 0.2,
            **kw,
        },
    )


@pytest.mark.parametrize(("algo", "task"), CASES)
def test_trains_and_exports_a_loadable_policy(algo: str, task: str, tmp_path) -> None:
    demo = 1 if task == "pick_place" else 0
    trainer = Trainer(
        task, algo, 0, tiny(task, demo_episodes=demo), tmp_path, progress=False, tensorboard=False
    )
    trainer.train()
    assert trainer.algo.updates > 0
    env = make_env(task)
    policy = load_policy(tmp_path / "policy", env, task)
    meta = json.loads((tmp_path / "policy" / "metadata.json").read_text())
    assert meta["algorithm"] == algo
    live = trainer.algo.eval_policy()
    obs, _ = env.reset(seed=5)
    policy.reset()
    live.reset()
    np.testing.assert_allclose(policy.act(obs), live.act(obs), atol=1e-5)
    if algo != "dac":
        # the ROS split: the planner's subgoal(obs), the controller's act on {desired_goal: subgoal}
        sub = policy.subgoal(obs)
        np.testing.assert_allclose(sub, policy.current_subgoal)
        low_obs = {**obs, "desired_goal": sub}
        np.testing.assert_allclose(policy.low_level.act(low_obs), live.act(obs), atol=1e-5)
        assert meta["kind"] == "hierarchical" and meta["k"] == round(horizon(env) ** 0.5)
        assert set(meta["levels"]) == {"high", "low"}
        assert meta["levels"]["high"]["act_dim"] == int(np.sum(meta["subgoal_free"]))
    assert run_episode(env, policy, seed=1)["steps"] == horizon(env)


def test_registry_lists_every_algorithm() -> None:
    from lgr2_ros.rl.algos.registry import ALGORITHMS, algorithm_class

    assert {"lgr2", "lgr2_no_her", "hier", "hac", "dac"} <= set(ALGORITHMS)
    assert algorithm_class("lgr2") is LGR2


def test_subgoals_stay_inside_the_bounds() -> None:
    space = SubgoalSpace(np.array([1.0, 0.5, 0.42]), np.array([1.5, 1.0, 0.42]))
    assert space.free.tolist() == [True, True, False]
    g = space.subgoal(np.array([[9.0, -9.0], [1.2, 0.7]]))
    np.testing.assert_array_equal(g, [[1.5, 0.5, 0.42], [1.2, 0.7, 0.42]])
    np.testing.assert_array_equal(space.action(g), g[:, :2])
    env = make_env("easy_maze")
    algo = LGR2(env, "maze", make_config("cpu", {"hidden": 16, "layers": 2, "extra": {"k": 5}}), 0)
    with torch.no_grad():
        for p in algo.high.actor.parameters():
            p.normal_(0, 3.0)  # saturate tanh: subgoals at the corners of the box
    ep, _ = algo.run_episode(env, 0, random_actions=False)
    low, high = env.unwrapped.subgoal_low, env.unwrapped.subgoal_high
    assert np.all(ep.subgoal >= low - 1e-6) and np.all(ep.subgoal <= high + 1e-6)
    policy: HierarchicalPolicy = algo.eval_policy()
    obs, _ = env.reset(seed=1)
    policy.reset()
    seen = []
    for _ in range(12):
        obs, *_ = env.step(policy.act(obs))
        seen.append(policy.current_subgoal.copy())
    seen = np.asarray(seen)
    assert np.all(seen >= low - 1e-6) and np.all(seen <= high + 1e-6)
    assert len({tuple(s) for s in seen[:5]}) == 1  # held for k ticks


def test_relative_subgoals_stay_within_reach_of_the_segment_start(tmp_path) -> None:
    space = SubgoalSpace(np.array([1.0, 0.5, 0.42]), np.array([1.5, 1.0, 0.42]), radius=0.1)
    np.testing.assert_array_equal(space.action_low, [-0.1, -0.1])
    origin = np.array([[1.2, 0.7, 0.42], [1.45, 0.55, 0.42]])
    g = space.subgoal(np.array([[0.05, -0.1], [0.1, -0.1]]), origin)
    np.testing.assert_allclose(g, [[1.25, 0.6, 0.42], [1.5, 0.5, 0.42]])  # the second clipped to the box
    np.testing.assert_allclose(space.action(g, origin), [[0.05, -0.1], [0.05, -0.05]])
    far = np.array([[1.45, 0.95, 0.42], [1.0, 0.5, 0.42]])  # HAC's hindsight action saturates at r
    np.testing.assert_allclose(space.action(far, origin), [[0.1, 0.1], [-0.1, -0.05]])
    with pytest.raises(ValueError, match="relative or reach-cut subgoals need"):
        space.subgoal(np.zeros(2))
    with pytest.raises(ValueError, match="radius must be > 0"):
        SubgoalSpace(space.low, space.high, radius=0.0)
    env = make_env("easy_maze")
    cfg = make_config("cpu", {"hidden": 16, "layers": 2, "extra": {"k": 5, "subgoal_radius": 0.06}})
    algo = LGR2(env, "maze", cfg, 0)
    ep, _ = algo.run_episode(env, 0, random_actions=False)
    step = np.abs(ep.subgoal[ep.starts] - ep.ag[ep.starts])
    assert np.all(step <= 0.06 + 1e-6) and np.all(ep.subgoal[ep.starts] >= env.unwrapped.subgoal_low - 1e-6)
    policy = load_policy(algo.export(tmp_path / "policy", {}), env=env)
    obs, _ = env.reset(seed=3)
    assert policy.space.radius == 0.06
    np.testing.assert_allclose(policy.subgoal(obs), algo.eval_policy().subgoal(obs))
    assert np.all(np.abs(policy.subgoal(obs) - obs["achieved_goal"]) <= 0.06 + 1e-6)


def test_reach_cut_subgoals_are_straight_moves_short_of_the_walls(tmp_path) -> None:
    env = make_env("maze")
    obs, _ = env.reset(seed=3)
    space = SubgoalSpace.of(env, reach=0.15)
    acts = np.random.default_rng(0).uniform(space.action_low, space.action_high, (200, 2))
    g = space.subgoal(acts, obs["achieved_goal"], obs["observation"])
    step = np.linalg.norm(g[:, :2] - obs["achieved_goal"][:2], axis=-1)
    assert step.max() <= 0.15 + 1e-9 and step.max() > 0.14  # far asks are cut to R ...
    mazes = Mazes.from_obs(np.repeat(obs["observation"][None], 200, 0))
    assert mazes.line_of_sight(np.repeat(obs["achieved_goal"][None], 200, 0), g).all()  # ... and walls
    np.testing.assert_allclose(space.subgoal(acts[0], obs["achieved_goal"], obs["observation"]), g[0])
    with pytest.raises(ValueError, match="need the observation"):
        space.subgoal(acts, obs["achieved_goal"])
    with pytest.raises(ValueError, match="has none"):
        SubgoalSpace.of(make_env("pick_place"), reach=0.15)
    cfg = make_config("cpu", {"hidden": 16, "layers": 2, "extra": {"k": 5, "subgoal_reach": 0.1}})
    algo = LGR2(env, "maze", cfg, 0)
    ep, _ = algo.run_episode(env, 0, random_actions=True)
    hop = np.linalg.norm(ep.subgoal[ep.starts] - ep.ag[ep.starts], axis=-1)
    assert np.all(hop <= 0.1 + 1e-6)  # stored as float32
    policy = load_policy(algo.export(tmp_path / "policy", {}), env=env)
    assert policy.space.reach == 0.1
    np.testing.assert_allclose(policy.subgoal(obs), algo.eval_policy().subgoal(obs))


def test_absorbing_states() -> None:
    obs = np.arange(8, dtype=np.float32).reshape(4, 2)
    s, s2 = with_absorbing(obs, terminated=False)
    assert s.shape == (3, 3) and np.all(s[:, -1] == 0) and np.all(s2[:, -1] == 0)
    s, s2 = with_absorbing(obs, terminated=True)
    assert s.shape == (4, 3)
    np.testing.assert_array_equal(s2[2], [0, 0, 1])  # the last real state leads to the absorbing state
    np.testing.assert_array_equal(s[3], [0, 0, 1])
    np.testing.assert_array_equal(s2[3], [0, 0, 1])  # which loops on itself


def test_dac_discriminator_learns_to_separate_expert_from_random() -> None:
    torch.manual_seed(0)
    env = make_env("pick_place")
    dac = DAC(env, "pick_place", make_config("cpu", {"hidden": 32, "layers": 2, "batch_size": 64}), 0)
    dac.collect_episode(env, 1, random_actions=True)
    for _ in range(150):
        metrics = dac.discriminator_step(dac.replay.sample(64, dac.rng), dac.expert.sample(64, dac.rng))
    assert metrics[2] > 0.8 and metrics[3] > 0.8  # expert and policy accuracies
    assert (
        dac.reward(dac.expert.sample(64, dac.rng)).mean() > dac.reward(dac.replay.sample(64, dac.rng)).mean()
    )


@pytest.mark.parametrize("extra", [{"drift_every": 2}, {"drift_every": 2, "low_final_goal_p": 0.3}])
def test_resume_continues_bit_for_bit(extra: dict, tmp_path) -> None:
    """A run stopped at a checkpoint and extended equals the straight run (replays, RNGs, drift probe)."""
    cfg = tiny("reach", extra=extra)

    def run(out, total: int) -> Trainer:
        trainer = Trainer("reach", "lgr2", 0, cfg_with(cfg, total), out, progress=False, tensorboard=False)
        trainer.train()
        return trainer

    straight = run(tmp_path / "a", 250)
    run(tmp_path / "b", 150)
    resumed = run(tmp_path / "b", 250)
    for a, b in ((straight.algo.high, resumed.algo.high), (straight.algo.low, resumed.algo.low)):
        for p, q in zip(a.actor.parameters(), b.actor.parameters(), strict=True):
            assert torch.equal(p, q)
    assert straight.algo.learned_episodes == resumed.algo.learned_episodes


def cfg_with(cfg, total: int):
    return make_config(
        "cpu", {**{k: v for k, v in cfg.to_dict().items() if k != "preset"}, "total_steps": total}
    )


def test_lgr2_evaluate_loads_a_two_level_policy_in_a_fresh_process(tmp_path) -> None:
    """`lgr2 evaluate` must know the hierarchical kind without the hierarchy imported first."""
    import subprocess
    import sys

    Trainer("maze", "lgr2", 0, tiny("maze"), tmp_path, progress=False, tensorboard=False).train()
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "lgr2_ros.cli",
            "evaluate",
            "--policy",
            str(tmp_path / "policy"),
            "--episodes",
            "1",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["algorithm"] == "lgr2" and 0.0 <= out["success_rate"] <= 1.0


def test_high_relabel_k_sets_the_higher_levels_hindsight_share_only() -> None:
    env = make_env("maze")
    rng = np.random.default_rng(0)
    shares = {}
    for algo_name, cls in (("lgr2", LGR2), ("hac", HAC)):
        for high_k in (None, 1, 0):
            extra = {"k": 5} if high_k is None else {"k": 5, "high_relabel_k": high_k}
            cfg = make_config("cpu", {"hidden": 16, "layers": 2, "extra": extra})
            algo = cls(env, "maze", cfg, 0)
            algo.collect_episode(env, 0, random_actions=True)
            high = algo.high_replay.sample(4000, rng)
            low = algo.low_replay.sample(4000, rng)
            shares[algo_name, high_k] = (np.mean(high.goal_t >= 0), np.mean(low.goal_t >= 0))
    for algo_name in ("lgr2", "hac"):
        for high_k, want in ((None, 0.8), (1, 0.5), (0, 0.0)):
            high_share, low_share = shares[algo_name, high_k]
            assert low_share == pytest.approx(0.8, abs=0.03)  # the lower level's HER is untouched
            assert high_share == pytest.approx(want, abs=0.03)  # random actions: no subgoal-test rows
    for bad in (-1, 1.5, True):
        cfg = make_config("cpu", {"hidden": 16, "layers": 2, "extra": {"k": 5, "high_relabel_k": bad}})
        with pytest.raises(ValueError, match="high_relabel_k must be a whole number"):
            LGR2(env, "maze", cfg, 0)


def test_low_final_goal_p_trains_the_lower_level_on_g_star_too() -> None:
    env = make_env("maze")
    cfg = make_config("cpu", {"hidden": 16, "layers": 2, "extra": {"k": 5, "low_final_goal_p": 0.3}})
    algo = LGR2(env, "maze", cfg, 0)
    algo.collect_episode(env, 4, random_actions=True)
    algo.collect_episode(env, 5, random_actions=True)
    b = algo.low_replay.sample(4000, np.random.default_rng(0))
    final = b.goal_t == FinalGoalReplay.FINAL
    assert final.mean() == pytest.approx(0.3, abs=0.03)
    g_star = np.stack([make_env("maze").reset(seed=s)[0]["desired_goal"] for s in (4, 5)])
    np.testing.assert_allclose(b.goal[final], g_star[b.episode[final]])
    assert not np.allclose(b.goal[~final], g_star[b.episode[~final]])  # subgoals and hindsight goals
    with pytest.raises(ValueError, match="low_final_goal_p must lie in"):
        LGR2(env, "maze", make_config("cpu", {"hidden": 16, "extra": {"low_final_goal_p": 1.0}}), 0)


def test_high_gamma_discounts_the_higher_level_only() -> None:
    env = make_env("maze")
    cfg = make_config("cpu", {"hidden": 16, "layers": 2, "extra": {"k": 5, "high_gamma": 0.74}})
    algo = LGR2(env, "maze", cfg, 0)
    algo.collect_episode(env, 0, random_actions=True)
    rng = np.random.default_rng(0)
    high_discount = algo.high._tensors(algo.high_replay.sample(64, rng), None)[5]
    low_discount = algo.low._tensors(algo.low_replay.sample(64, rng), None)[5]
    np.testing.assert_allclose(high_discount.numpy(), 0.74, rtol=1e-6)
    np.testing.assert_allclose(low_discount.numpy(), cfg.gamma, rtol=1e-6)
    assert algo.high.target_low == pytest.approx(-1.0 / (1.0 - 0.74))  # the sparse floor follows it
    assert algo.low.target_low == pytest.approx(-1.0 / (1.0 - cfg.gamma))
    for bad in (1.0, 0.0, True, "0.7"):
        with pytest.raises(ValueError, match="high_gamma must lie in"):
            LGR2(env, "maze", make_config("cpu", {"hidden": 16, "extra": {"high_gamma": bad}}), 0)


def test_high_n_step_reaches_the_higher_replay_with_its_discount() -> None:
    env = make_env("maze")
    extra = {"k": 5, "high_gamma": 0.74, "high_n_step": 3}
    algo = LGR2(env, "maze", make_config("cpu", {"hidden": 16, "layers": 2, "extra": extra}), 0)
    algo.collect_episode(env, 0, random_actions=True)
    b = algo.high_replay.sample(256, np.random.default_rng(0))
    segments = algo.high_horizon
    full = b.t // 5 < segments - 2  # three segments left before the episode ends
    np.testing.assert_allclose(b.discount[full], 0.74**2, rtol=1e-6)
    np.testing.assert_allclose(b.discount[b.t // 5 == segments - 1], 1.0)
    assert algo.low_replay.sample(64, np.random.default_rng(0)).discount is None
    for bad in (0, True, 2.0):
        with pytest.raises(ValueError, match="high_n_step must be a whole number"):
            LGR2(env, "maze", make_config("cpu", {"hidden": 16, "extra": {"high_n_step": bad}}), 0)
    with pytest.raises(ValueError, match="one row per segment"):
        HAC(env, "maze", make_config("cpu", {"hidden": 16, "extra": {"high_n_step": 2}}), 0)


@pytest.mark.parametrize("algo", ["lgr2", "dac"])
def test_maze_layout_encoding_trains_and_exports_a_policy_that_encodes_itself(algo: str, tmp_path) -> None:
    cfg = tiny("maze", obs_encoding="maze_layout")
    trainer = Trainer("maze", algo, 0, cfg, tmp_path, progress=False, tensorboard=False)
    trainer.train()
    assert trainer.algo.updates > 0
    agents = [trainer.algo.agent] if algo == "dac" else [trainer.algo.high, trainer.algo.low]
    for agent in agents:  # DAC's states carry the absorbing flag after the 13 encoded numbers
        assert agent.actor.trunk[0].in_features == 13 + (algo == "dac") + 3
    env = make_env("maze")
    policy = load_policy(tmp_path / "policy", env, "maze")
    meta = json.loads((tmp_path / "policy" / "metadata.json").read_text())
    levels = [meta] if algo == "dac" else list(meta["levels"].values())
    assert {lvl["obs_encoding"] for lvl in levels} == {"maze_layout"}
    live = trainer.algo.eval_policy()
    for seed in (5, 6):
        obs, _ = env.reset(seed=seed)
        policy.reset()
        live.reset()
        np.testing.assert_allclose(policy.act(obs), live.act(obs), atol=1e-5)
