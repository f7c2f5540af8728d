"""Presets and YAML overrides: the paper preset is appendix A.1; unknown keys are errors."""

from __future__ import annotations

import pytest

from lgr2_ros.rl.algos import registry
from lgr2_ros.rl.algos.registry import algorithm_class, register_algorithm
from lgr2_ros.rl.core.config import load_config, make_config, parse_overrides, save_config


def test_paper_preset_is_appendix_a1() -> None:
    cfg = make_config("paper")
    assert (cfg.hidden, cfg.layers, cfg.activation) == (512, 3, "tanh")
    assert (cfg.actor_lr, cfg.critic_lr, cfg.batch_size, cfg.buffer_size) == (1e-3, 1e-3, 1024, 10_000_000)
    assert (cfg.polyak, cfg.alpha, cfg.learn_alpha) == (0.8, 0.05, False)
    assert (cfg.random_eps, cfg.noise_eps, cfg.clip_obs) == (0.2, 0.05, 200)
    assert (cfg.norm_eps, cfg.norm_clip) == (0.01, 5)
    assert (cfg.relabel_k, cfg.updates_per_cycle, cfg.episodes_per_cycle) == (4, 10, 1)


def test_yaml_round_trip_and_overrides(tmp_path) -> None:
    path = tmp_path / "c.yaml"
    save_config(make_config("cpu", {"hidden": 64, "extra": {"k": 7}}), path)
    cfg = load_config(path)
    assert cfg.preset == "cpu" and cfg.hidden == 64 and cfg.extra == {"k": 7}
    path.write_text("preset: paper\nbatch_size: 128\n")
    cfg = load_config(path)
    assert cfg.hidden == 512 and cfg.batch_size == 128
    path.write_text("hiden: 3\n")
    with pytest.raises(ValueError, match="hiden"):
        load_config(path)
    with pytest.raises(ValueError, match="preset"):
        make_config("gpu")


def test_cli_overrides_are_yaml_typed() -> None:
    got = parse_overrides(["utd=0.1", "demo_episodes=1", "bf16=false", "extra={k: 5, rphi_on: reached}"])
    assert got == {"utd": 0.1, "demo_episodes": 1, "bf16": False, "extra": {"k": 5, "rphi_on": "reached"}}
    assert make_config("cpu", got).extra == {"k": 5, "rphi_on": "reached"}
    for bad in ("utd", "=0.1"):
        with pytest.raises(ValueError, match="KEY=VALUE"):
            parse_overrides([bad])


def test_algorithm_registry_is_open(monkeypatch) -> None:
    monkeypatch.setattr(registry, "ALGORITHMS", dict(registry.ALGORITHMS))
    assert algorithm_class("sac").name == "sac" and algorithm_class("l2r").name == "l2r"
    register_algorithm("flat_again", "lgr2_ros.rl.algos.sac_her:SACHER")
    assert algorithm_class("flat_again").name == "sac"
    with pytest.raises(ValueError, match="unknown algorithm"):
        algorithm_class("dac_not_yet")


def test_bf16_auto_follows_the_cpu_and_other_values_are_refused(monkeypatch) -> None:
    import lgr2_ros.rl.core.config as config

    cfg = make_config("cpu")
    assert cfg.bf16 == "auto"
    for hardware in (True, False):
        monkeypatch.setattr(config, "bf16_hardware", lambda hardware=hardware: hardware)
        assert cfg.use_bf16 is hardware
        assert make_config("cpu", {"bf16": False}).use_bf16 is False
        assert make_config("cpu", {"bf16": True}).use_bf16 is True
    with pytest.raises(ValueError, match="bf16 must be true, false or auto"):
        make_config("cpu", {"bf16": "yes"})
