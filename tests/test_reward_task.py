"""Reward parameters serve only the task they were made for, wherever they enter (one check)."""

from __future__ import annotations

import importlib
import json
import re
from pathlib import Path

import pytest

from lgr2_ros.cli import main
from lgr2_ros.envs import ENTRY_POINTS
from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.core.reward_task import (
    RewardParamsError,
    check_reward_task,
    load_reward_params,
    reward_task,
)
from lgr2_ros.world.tasks import TASKS

ROOT = Path(__file__).resolve().parent.parent
MISMATCH = "reward params were made for task 'maze', not 'pick_place'"


@pytest.fixture(scope="module")
def maze_params() -> dict:
    from lgr2_ros.language import translate

    return translate("maze", "go to the bottom right room").to_dict()


@pytest.fixture()
def maze_file(tmp_path: Path, maze_params: dict) -> Path:
    path = tmp_path / "maze.json"
    path.write_text(json.dumps(maze_params))
    return path


def test_the_check_names_both_tasks_and_takes_records_mappings_and_nothing_else(maze_params) -> None:
    from lgr2_ros.language import RewardParams

    check_reward_task(maze_params, "maze")
    check_reward_task(RewardParams.from_dict(maze_params), "maze")
    with pytest.raises(RewardParamsError, match=MISMATCH):
        check_reward_task(maze_params, "pick_place")
    with pytest.raises(RewardParamsError, match=MISMATCH):
        check_reward_task(RewardParams.from_dict(maze_params), "pick_place")
    with pytest.raises(RewardParamsError, match="must be a JSON object, got list"):
        check_reward_task([1, 2], "maze")
    assert issubclass(RewardParamsError, ValueError)  # the nodes report ValueErrors as bad input


def test_the_easy_maze_takes_maze_params_as_its_environment_is_a_maze(maze_params) -> None:
    check_reward_task(maze_params, "easy_maze")
    assert load_reward_params(maze_params, "easy_maze").task == "maze"
    with pytest.raises(RewardParamsError, match="not 'reach'"):
        check_reward_task(maze_params, "reach")


def test_each_task_takes_the_params_of_its_environments_task_name() -> None:
    for task in TASKS:
        module, cls = ENTRY_POINTS[task].split(":")
        assert reward_task(task) == getattr(importlib.import_module(module), cls).task_name, task


def test_loading_names_the_file_for_every_failure(tmp_path: Path, maze_file: Path) -> None:
    with pytest.raises(RewardParamsError, match=re.escape(f"{maze_file}: {MISMATCH}")):
        load_reward_params(maze_file, "pick_place")
    with pytest.raises(RewardParamsError, match=r"nowhere\.json: cannot read reward params"):
        load_reward_params(tmp_path / "nowhere.json", "maze")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(RewardParamsError, match=r"bad\.json: reward params are not JSON"):
        load_reward_params(tmp_path / "bad.json", "maze")
    (tmp_path / "wrong.json").write_text(json.dumps({"task": "maze", "goal": [9, 9, 9], "version": 1}))
    with pytest.raises(RewardParamsError, match=r"wrong\.json: reward params miss field"):
        load_reward_params(tmp_path / "wrong.json", "maze")


@pytest.mark.parametrize("algo", ["l2r", "lgr2"])
def test_the_algorithms_refuse_params_of_another_task(algo: str, maze_params: dict) -> None:
    from lgr2_ros.rl.algos.registry import algorithm_class

    cfg = make_config("cpu", {"hidden": 16, "layers": 2, "extra": {"reward_params": maze_params}})
    with pytest.raises(RewardParamsError, match=MISMATCH):
        algorithm_class(algo)(make_env("pick_place"), "pick_place", cfg, 0)
    algo_on_easy_maze = algorithm_class(algo)(make_env("easy_maze"), "easy_maze", cfg, 0)
    assert algo_on_easy_maze.reward_params["task"] == "maze"


def test_train_refuses_params_of_another_task_before_any_work(
    tmp_path: Path, maze_file: Path, capsys
) -> None:
    out = tmp_path / "run"
    argv = ["train", "--task", "pick_place", "--algo", "l2r", "--steps", "10", "--out", str(out)]
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--reward-params", str(maze_file), "--no-progress", "--no-tensorboard"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.strip() == f"lgr2 train: {maze_file}: {MISMATCH}"
    assert not out.exists()


def test_evaluate_refuses_params_of_another_task(maze_file: Path, capsys) -> None:
    policy = ROOT / "policies" / "pick_place" / "lgr2"
    rc = main(["evaluate", "--policy", str(policy), "--reward-params", str(maze_file), "--episodes", "1"])
    assert rc == 2
    assert capsys.readouterr().err.strip() == f"lgr2 evaluate: {maze_file}: {MISMATCH}"
