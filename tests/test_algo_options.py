"""Typed algorithm options: every algorithm declares a documented dataclass, parsed in one place."""

from __future__ import annotations

import ast
import dataclasses
import inspect
from pathlib import Path

import pytest

from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.algos import options
from lgr2_ros.rl.algos.options import HierOptions, LGR2Options, RphiOn, parse_options
from lgr2_ros.rl.algos.registry import ALGORITHMS, algorithm_class
from lgr2_ros.rl.core.config import load_config, make_config

ROOT = Path(__file__).resolve().parent.parent


def test_every_algorithm_declares_an_options_dataclass() -> None:
    for name in ALGORITHMS:
        cls = algorithm_class(name).Options
        assert dataclasses.is_dataclass(cls), name
        assert cls.__dataclass_params__.frozen, name


def test_every_option_has_a_docstring_line() -> None:
    tree = ast.parse(inspect.getsource(options))
    undocumented = []
    for cls in (n for n in tree.body if isinstance(n, ast.ClassDef)):
        body = cls.body
        for i, stmt in enumerate(body):
            if isinstance(stmt, ast.AnnAssign):
                nxt = body[i + 1] if i + 1 < len(body) else None
                documented = isinstance(nxt, ast.Expr) and isinstance(
                    getattr(nxt, "value", None), ast.Constant
                )
                if not documented:
                    undocumented.append(f"{cls.name}.{stmt.target.id}")
    assert undocumented == []


def test_unknown_options_are_refused_with_the_known_names() -> None:
    with pytest.raises(ValueError, match=r"lgr2 has no option 'kk'; its options are: k, rphi_on, "):
        parse_options(LGR2Options, {"kk": 5}, "lgr2")
    with pytest.raises(ValueError, match=r"sac has no option 'gp_weight'; its options are: goal_explore_eps"):
        algorithm_class("sac")(make_env("reach"), "reach", make_config("cpu", {"extra": {"gp_weight": 1}}), 0)
    # the language reward is LGR2's and L2R's: the vanilla hierarchy refuses it rather than ignoring it
    cfg = make_config("cpu", {"hidden": 16, "extra": {"reward_params": {"task": "maze"}}})
    with pytest.raises(ValueError, match=r"hier has no option 'reward_params'"):
        algorithm_class("hier")(make_env("easy_maze"), "easy_maze", cfg, 0)
    with pytest.raises(ValueError, match="extra must be a mapping of dac options"):
        parse_options(algorithm_class("dac").Options, [1, 2], "dac")


def test_choices_become_enums_and_bad_choices_name_the_allowed_values() -> None:
    opts = parse_options(HierOptions, {"rphi_on": "reached"}, "hier")
    assert opts.rphi_on is RphiOn.REACHED and opts.rphi_on == "reached"
    with pytest.raises(ValueError, match=r"rphi_on must be one of \['subgoal', 'reached'\], got 'state'"):
        parse_options(HierOptions, {"rphi_on": "state"}, "lgr2")


@pytest.mark.parametrize(
    ("algo", "extra", "message"),
    [
        ("dac", {"gp_weight": -1}, "gp_weight must be a number >= 0"),
        ("dac", {"gp_weight": "ten"}, "gp_weight must be a number >= 0"),
        ("hac", {"subgoal_test_prob": 2.0}, r"subgoal_test_prob must lie in \[0, 1\]"),
        ("hier", {"drift_every": 0.5}, "drift_every must be a whole number"),
        ("lgr2", {"high_updates_ratio": 0}, "high_updates_ratio must be a number > 0"),
        ("lgr2", {"k": "five"}, "k must be a whole number"),
        ("lgr2", {"reward_params": 3}, "reward_params must be a RewardParams JSON path or mapping"),
        ("l2r", {"goal_explore_k": 0}, "goal_explore_k must be a whole number >= 1"),
    ],
)
def test_bad_values_name_the_option(algo: str, extra: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_options(algorithm_class(algo).Options, extra, algo)


def test_k_defaults_to_the_tasks_and_is_checked_against_the_episode() -> None:
    assert parse_options(HierOptions, {}, "hier").resolved(225, 15).k == 15
    assert parse_options(HierOptions, {"k": 5}, "hier").resolved(30, 5).k == 5
    with pytest.raises(ValueError, match=r"k=31 must lie in 1..30"):
        parse_options(HierOptions, {"k": 31}, "hier").resolved(30, 5)


def test_committed_run_configs_still_load_and_build_their_algorithm() -> None:
    for path in sorted(ROOT.glob("results/*/*/*/seed*/config.yaml")):
        cfg = load_config(path)
        algo = path.parts[-3]
        parse_options(algorithm_class(algo).Options, cfg.extra, algo)
