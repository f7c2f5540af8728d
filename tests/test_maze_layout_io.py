"""The maze layout JSON: a documented format, a way to produce one, and clear errors for bad files."""

from __future__ import annotations

import json

import pytest

import lgr2_ros.envs as lgr2_envs
from lgr2_ros.cli import main
from lgr2_ros.world.maze_layout import LAYOUT_FORMAT, MazeLayout


def test_the_documented_example_is_a_valid_layout() -> None:
    example = json.loads(LAYOUT_FORMAT.split(" (")[0])
    assert MazeLayout.from_dict(example).to_dict() == example


def test_dump_layout_prints_the_maze_of_that_seed(capsys) -> None:
    assert main(["translate", "--task", "maze", "--dump-layout", "2000003"]) == 0
    dumped = json.loads(capsys.readouterr().out)
    env = lgr2_envs.make("maze")
    env.reset(seed=2000003)
    assert dumped == env.unwrapped.layout.to_dict()
    env.close()


def test_a_dumped_layout_checks_a_goal(tmp_path, capsys) -> None:
    path = tmp_path / "layout.json"
    path.write_text(json.dumps(MazeLayout(11, 11, 5, 5, ((2, 5), (8, 5), (5, 2), (5, 8))).to_dict()))
    assert main(["translate", "--task", "maze", "--layout", str(path), "go to cell (5, 5)"]) == 2
    assert "wall" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ({"width": 11}, "lacks height, wall_col, wall_row, gates; the format is"),
        ({"width": 11, "height": 11, "wall_col": 5, "wall_row": 5, "gates": [[1], [2]]}, "the format is"),
        ({"width": "x", "height": 11, "wall_col": 5, "wall_row": 5, "gates": []}, "the format is"),
        ([1, 2], "a maze layout is a JSON object"),
    ],
)
def test_bad_layout_files_are_one_line_errors(tmp_path, capsys, content, message: str) -> None:
    path = tmp_path / "layout.json"
    path.write_text(json.dumps(content))
    assert main(["translate", "--task", "maze", "--layout", str(path), "go to the top left room"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_dump_layout_is_for_the_maze_only(capsys) -> None:
    assert main(["translate", "--task", "bin", "--dump-layout", "1"]) == 2
    assert "--dump-layout is for the maze" in capsys.readouterr().err
