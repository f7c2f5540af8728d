"""Training for the camera: perception's faults in the observation, randomized dynamics, off by default."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from lgr2_ros.envs import make as make_env
from lgr2_ros.envs.sim_to_real import SimToReal, SimToRealOptions

LAY = {k: slice(*v) for k, v in make_env("pick_place").unwrapped.obs_layout.items()}


def _episode(opts: SimToRealOptions, seed: int = 3, steps: int = 20, task: str = "pick_place"):
    """Observations and true block positions of a seeded episode with fixed random actions."""
    env = SimToReal(make_env(task), opts)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 4))
    obs, _ = env.reset(seed=seed)
    seen, truth, rewards = [obs], [env.unwrapped.block_pos], []
    for a in actions:
        obs, r, *_ = env.step(a)
        seen.append(obs)
        truth.append(env.unwrapped.block_pos)
        rewards.append(r)
    return env, seen, np.array(truth), np.array(rewards)


def test_the_defaults_change_nothing() -> None:
    _, seen, _, rewards = _episode(SimToRealOptions())
    plain = make_env("pick_place")
    obs, _ = plain.reset(seed=3)
    np.testing.assert_array_equal(obs["observation"], seen[0]["observation"])
    for a, o, r in zip(np.random.default_rng(0).uniform(-1, 1, (20, 4)), seen[1:], rewards, strict=True):
        obs, reward, *_ = plain.step(a)
        np.testing.assert_array_equal(obs["observation"], o["observation"])
        assert reward == r


def test_latency_and_camera_rate_without_noise() -> None:
    _, seen, truth, _ = _episode(SimToRealOptions(camera_every=2, latency_ticks=3), steps=30)
    block = np.array([o["observation"][LAY["block_pos"]] for o in seen])
    for t in range(1, 31):
        frame = t - t % 2  # the last camera tick
        np.testing.assert_allclose(block[t], truth[max(frame - 3, 0)], atol=1e-12)
        np.testing.assert_allclose(
            seen[t]["observation"][LAY["block_rel_gripper"]],
            block[t] - seen[t]["observation"][LAY["gripper_pos"]],
            atol=1e-12,
        )
        np.testing.assert_array_equal(seen[t]["achieved_goal"], truth[t])  # the reward's truth stays


def test_latency_can_be_drawn_per_episode() -> None:
    """latency_ticks_max: each episode lags by one draw from U{latency_ticks..max}, kept all episode."""
    lags = set()
    for seed in range(12):
        _, seen, truth, _ = _episode(
            SimToRealOptions(latency_ticks=0, latency_ticks_max=2), seed=seed, steps=12
        )
        block = np.array([o["observation"][LAY["block_pos"]] for o in seen])
        moving = [t for t in range(3, 13) if np.abs(truth[t] - truth[t - 1]).max() > 1e-9]
        lag = [min(range(3), key=lambda k, t=t: np.abs(block[t] - truth[t - k]).max()) for t in moving]
        assert len(set(lag)) <= 1  # one latency the whole episode
        lags |= set(lag)
    assert lags == {0, 1, 2}
    with pytest.raises(ValueError, match="latency_ticks_max"):
        SimToRealOptions(latency_ticks=2, latency_ticks_max=1)


def test_noise_near_and_far_has_the_asked_spread_and_bias() -> None:
    opts = SimToRealOptions(block_noise_m=0.005, block_noise_near_m=0.012, block_bias_near_m=(0.0, 0.0, 0.01))
    env = SimToReal(make_env("pick_place"), opts)
    errors = {True: [], False: []}
    for seed in range(40):
        obs, _ = env.reset(seed=seed)
        for _ in range(10):
            obs, *_ = env.step(np.array([0.0, 0.0, 0.0, 1.0]))  # the gripper holds still: far
            x = obs["observation"]
            near = np.linalg.norm(env.unwrapped.block_pos - x[LAY["gripper_pos"]]) <= opts.near_m
            errors[bool(near)].append(x[LAY["block_pos"]] - env.unwrapped.block_pos)
    far = np.array(errors[False])
    assert len(far) > 300
    assert np.allclose(far.std(axis=0), 0.005, rtol=0.15) and np.all(np.abs(far.mean(axis=0)) < 0.001)
    env.unwrapped.data.qpos[0:3] = env.unwrapped.block_pos + np.array(
        [0.0, 0.0, 0.02]
    )  # the gripper over it: near
    near = []
    for _ in range(300):
        obs, *_ = env.step(np.array([0.0, 0.0, 0.0, 1.0]))
        near.append(obs["observation"][LAY["block_pos"]] - env.unwrapped.block_pos)
    near = np.array(near)
    assert np.allclose(near.std(axis=0), 0.012, rtol=0.2)
    np.testing.assert_allclose(near.mean(axis=0), [0.0, 0.0, 0.01], atol=0.003)


def test_a_hidden_block_keeps_its_last_estimate_and_reads_no_angular_velocity() -> None:
    _, seen, truth, _ = _episode(SimToRealOptions(occlusion_radius_m=1.0, zero_block_angvel=True), steps=15)
    for o in seen:
        np.testing.assert_array_equal(o["observation"][LAY["block_pos"]], truth[0])
        np.testing.assert_array_equal(o["observation"][LAY["block_angvel"]], 0.0)
        np.testing.assert_array_equal(o["observation"][LAY["block_linvel"]], 0.0)


def test_a_hidden_block_can_move_with_the_gripper() -> None:
    opts = SimToRealOptions(occlusion_radius_m=1.0, hidden_follows_gripper=True)
    _, seen, truth, _ = _episode(opts, steps=15)
    offset = truth[0] - seen[0]["observation"][LAY["gripper_pos"]]
    for o in seen:
        np.testing.assert_allclose(o["observation"][LAY["block_rel_gripper"]], offset, atol=1e-12)


def test_velocities_are_finite_differences_or_fixed() -> None:
    env, seen, _, _ = _episode(SimToRealOptions(latency_ticks=1), steps=10)
    for prev, o in itertools.pairwise(seen[1:]):
        for pos, vel in (("block_pos", "block_linvel"), ("gripper_pos", "gripper_vel")):
            diff = (o["observation"][LAY[pos]] - prev["observation"][LAY[pos]]) / env.dt
            np.testing.assert_allclose(o["observation"][LAY[vel]], diff, atol=1e-9)
    _, fixed, _, _ = _episode(SimToRealOptions(fixed_velocity=0.01), steps=5)
    for o in fixed:
        for name in ("block_linvel", "block_angvel", "gripper_vel"):
            np.testing.assert_array_equal(o["observation"][LAY[name]], 0.01)


def test_extrinsics_error_is_one_rigid_offset_per_episode() -> None:
    env = SimToReal(make_env("pick_place"), SimToRealOptions(extrinsics_m=0.01, extrinsics_deg=1.0))
    offsets = []
    for seed in (1, 2, 1):
        obs, _ = env.reset(seed=seed)
        first = obs["observation"][LAY["block_pos"]] - env.unwrapped.block_pos
        for _ in range(5):
            obs, *_ = env.step(np.array([0.0, 0.0, 0.0, 1.0]))
            err = obs["observation"][LAY["block_pos"]] - env.unwrapped.block_pos
            np.testing.assert_allclose(err, first, atol=1e-6)  # the block rests: the same error
        offsets.append(first)
    assert 0.002 < np.linalg.norm(offsets[0]) < 0.1
    assert not np.allclose(offsets[0], offsets[1])
    np.testing.assert_array_equal(offsets[0], offsets[2])  # drawn from the reset's seed


def test_bin_estimates_are_noisy_too() -> None:
    env = SimToReal(make_env("bin"), SimToRealOptions(bin_noise_m=0.004))
    bin_slice = slice(*env.unwrapped.obs_layout["bin_pos"])
    obs, _ = env.reset(seed=0)
    truth = make_env("bin").reset(seed=0)[0]["observation"][bin_slice]
    errs = [obs["observation"][bin_slice] - truth]
    for _ in range(100):
        obs, *_ = env.step(np.zeros(4))
        errs.append(obs["observation"][bin_slice] - truth)
    assert np.allclose(np.std(errs, axis=0), 0.004, rtol=0.3)


def test_dynamics_are_drawn_per_episode_within_their_ranges() -> None:
    opts = SimToRealOptions(mass_scale=(0.5, 2.0), friction_scale=(0.7, 1.3), gain_scale=(0.8, 1.2))
    env = SimToReal(make_env("pick_place"), opts)
    m = env.unwrapped.model
    block = env._block_body
    nominal_mass, nominal_kp = float(m.body_mass[block]), float(m.actuator_gainprm[env._arm[0], 0])
    draws = []
    for seed in range(6):
        env.reset(seed=seed)
        kp = m.actuator_gainprm[env._arm, 0]
        assert np.allclose(m.actuator_biasprm[env._arm, 1], -kp)  # a position servo stays one
        draws.append(
            (m.body_mass[block] / nominal_mass, m.geom_friction[env._block_geoms[0], 0], kp[0] / nominal_kp)
        )
    draws = np.array(draws)
    assert np.all((draws[:, 0] >= 0.5) & (draws[:, 0] <= 2.0)) and np.ptp(draws[:, 0]) > 0.2
    assert np.all((draws[:, 1] >= 0.7 * 1.5) & (draws[:, 1] <= 1.3 * 1.5))
    assert np.all((draws[:, 2] >= 0.8) & (draws[:, 2] <= 1.2))
    env.reset(seed=0)
    assert m.body_mass[block] / nominal_mass == draws[0, 0]


def test_substep_jitter_changes_the_control_period() -> None:
    env = SimToReal(make_env("pick_place"), SimToRealOptions(substep_jitter=5))
    env.reset(seed=0)
    nominal = env._nominal["substeps"]
    seen = set()
    for _ in range(40):
        env.step(np.zeros(4))
        seen.add(env.unwrapped.n_substeps)
    assert seen <= set(range(nominal - 5, nominal + 6)) and len(seen) > 3
    env.close()
    assert env.unwrapped.n_substeps == nominal


def test_bad_options_and_tasks_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown sim_to_real option"):
        SimToRealOptions.from_dict({"camera_hz": 30})
    with pytest.raises(ValueError, match="'mass_scale' must be 2 numbers"):
        SimToRealOptions.from_dict({"mass_scale": 2.0})
    with pytest.raises(ValueError, match="'camera_every' must be int"):
        SimToRealOptions.from_dict({"camera_every": 1.5})
    with pytest.raises(ValueError, match="0 < lo <= hi"):
        SimToRealOptions.from_dict({"friction_scale": [1.2, 0.8]})
    with pytest.raises(ValueError, match="camera_every must be >= 1"):
        SimToRealOptions(camera_every=0)
    assert SimToRealOptions.from_dict({"mass_scale": [0.5, 2], "fixed_velocity": None}).mass_scale == (
        0.5,
        2.0,
    )
    with pytest.raises(ValueError, match="tasks"):
        SimToReal(make_env("maze"), SimToRealOptions())


def test_the_trainer_wraps_its_training_episodes_only(tmp_path) -> None:
    from lgr2_ros.rl.core.config import make_config
    from lgr2_ros.rl.training.demo_starts import DemoStarts
    from lgr2_ros.rl.training.trainer import Trainer

    cfg = make_config(
        "cpu",
        {
            "total_steps": 98,
            "warmup_steps": 98,
            "eval_every_steps": 98,
            "eval_episodes": 1,
            "demo_start_prob": 0.5,
            "sim_to_real": {"block_noise_m": 0.01, "mass_scale": [0.5, 2.0]},
        },
    )
    trainer = Trainer("pick_place", "sac", 0, cfg, tmp_path, progress=False, tensorboard=False)
    assert isinstance(trainer.train_env, DemoStarts) and isinstance(trainer.train_env.env, SimToReal)
    assert trainer.train_env.env.opts.block_noise_m == 0.01
    # evaluations face the training faults, and the truth beside them
    assert isinstance(trainer.eval_env, SimToReal) and trainer.eval_env.opts == trainer.train_env.env.opts
    assert trainer.truth_env is not None and not isinstance(trainer.truth_env, SimToReal)
    last = trainer.train()
    assert trainer.counters["steps"] >= 98
    assert {"success_rate", "truth_success_rate", "truth_final_distance"} <= set(last)
    assert last["final_distance"] != last["truth_final_distance"]  # two different evaluations
    meta = json.loads((tmp_path / "policy" / "metadata.json").read_text())
    assert meta["sim_to_real"] == cfg.sim_to_real and meta["eval_success_truth"] == last["truth_success_rate"]
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "eval/success_rate" in header and "eval/truth_success_rate" in header
    with pytest.raises(ValueError, match="unknown sim_to_real option"):
        make_config("cpu", {"sim_to_real": {"noise": 0.01}})


def test_a_config_saved_before_a_key_existed_resumes() -> None:
    from lgr2_ros.rl.core.config import Config, changed_keys, make_config

    saved = Config().to_dict()
    del saved["sim_to_real"]
    assert changed_keys(saved, make_config("cpu", {})) == set()
    assert changed_keys(saved, make_config("cpu", {"sim_to_real": {"latency_ticks": 1}})) == {"sim_to_real"}


def test_evaluate_measures_a_shipped_policy_against_injected_faults(capsys) -> None:
    import json

    from lgr2_ros.cli import main

    policy = ["evaluate", "--policy", "policies/pick_place/lgr2", "--episodes", "4", "--seed", "11"]
    assert main(policy) == 0
    clean = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    # the block seen 20 cm off: the policy grasps at the wrong place
    assert (
        main([*policy, "--sim-to-real", "block_bias_near_m=[0.2, 0.2, 0]", "--sim-to-real", "near_m=1"]) == 0
    )
    faulty = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert faulty["sim_to_real"] == {"block_bias_near_m": [0.2, 0.2, 0], "near_m": 1}
    assert clean["success_rate"] >= 0.75 and faulty["success_rate"] == 0.0
    assert main([*policy, "--sim-to-real", "noise=1"]) == 2
    assert "unknown sim_to_real option" in capsys.readouterr().err
