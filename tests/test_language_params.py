"""RewardParams: JSON round trip, versioning, and validation against each task's workspace."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from lgr2_ros.language import RewardParams, TranslationError, ValidationError, translate, translate_program
from lgr2_ros.language.prompts import load_prompts
from lgr2_ros.world.maze_layout import MazeLayout

LAYOUT = MazeLayout(11, 11, wall_col=5, wall_row=5, gates=((2, 5), (8, 5), (5, 2), (5, 8)))
REQUIRED_KEYS = {
    "goal",
    "task",
    "tolerance",
    "version",
    "backend",
    "model",
    "prompt_hash",
    "instruction",
    "waypoints",
    "distance_weight",
    "waypoint_weight",
}


@pytest.mark.parametrize(
    ("task", "instruction"),
    [
        ("maze", "go to the top right room"),
        ("pick_place", "carry the block via x 1.2 y 0.6 z 0.5 then to x 1.4 y 0.9 z 0.6"),
        ("bin", "put the block in the bin at x 1.2 y 0.7"),
        ("bin", "put the block in the bin"),
        ("kitchen", "open the microwave and turn the knob"),
    ],
)
def test_json_round_trip_keeps_every_field(task: str, instruction: str) -> None:
    p = translate(task, instruction)
    d = json.loads(p.to_json())
    assert set(d) >= REQUIRED_KEYS
    assert all(isinstance(v, float) for v in d["goal"]) and len(d["goal"]) == 3
    assert d["prompt_hash"] == load_prompts(task).sha256 and d["version"] == 1
    assert RewardParams.from_json(p.to_json()) == p


def test_tolerances_are_the_tasks() -> None:
    got = {
        t: translate(t, i).tolerance
        for t, i in [
            ("maze", "go to cell (0, 0)"),
            ("pick_place", "x 1.3 y 0.8 z 0.5"),
            ("bin", "the bin"),
            ("kitchen", "open the microwave"),
        ]
    }
    assert got == {"maze": 0.05, "pick_place": 0.05, "bin": 0.04, "kitchen": 0.3}


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"version": 2}, "version 2 is not 1"),
        ({"colour": "red"}, "unknown reward params field"),
        ({"goal": [1.3, 0.8]}, "goal must be a list of 3 numbers"),
        ({"goal": [1.3, 0.8, float("nan")]}, "goal must be a finite number"),
        ({"goal": [1.3, 0.8, "0.5"]}, "goal must be a finite number"),
        ({"goal": [1.3, 0.8, 0.9]}, "z 0.90 is above the highest reachable 0.66"),
        ({"waypoints": [[1.3, 0.8, 0.1]]}, "waypoint 1: z 0.10 is below the table height"),
        ({"waypoints": [[1.3, 0.8, 0.5]] * 40}, "at most 32 points"),
        ({"tolerance": 0.0}, "tolerance 0 must be positive"),
        ({"tolerance": True}, "tolerance must be a finite number"),
        ({"distance_weight": -1.0}, r"distance_weight -1 must lie in \[0, 10\]"),
        ({"waypoint_weight": 11.0}, "waypoint_weight 11 must lie"),
        ({"task": "juggle"}, "unknown task 'juggle'"),
        ({"goal_source": "env"}, "only the bin task takes its goal from the environment"),
        ({"goal_source": "sky"}, "goal_source 'sky' is not one of"),
        ({"room": "top_left"}, "room belongs to the maze task, not pick_place"),
        ({"bin_center": [1.2, 0.7]}, "bin_center belongs to the bin task"),
        ({"model": 3}, "model must be a string"),
        ({"route_weight": 1.0}, "route_weight belongs to the maze task, not pick_place"),
        ({"subgoal_reach": 0.2}, "subgoal_reach belongs to the maze task"),
    ],
)
def test_from_dict_rejects_with_reason(change: dict, reason: str) -> None:
    d = {**translate("pick_place", "x 1.3 y 0.8 z 0.5").to_dict(), **change}
    with pytest.raises(ValidationError, match=reason):
        RewardParams.from_dict(d)


def test_from_json_rejects_non_json_and_non_objects() -> None:
    with pytest.raises(ValidationError, match="not JSON"):
        RewardParams.from_json("{goal")
    with pytest.raises(ValidationError, match="must be a JSON object"):
        RewardParams.from_json("[1, 2]")
    with pytest.raises(ValidationError, match="miss field"):
        RewardParams.from_json('{"version": 1, "task": "maze"}')


def test_maze_goal_checked_against_a_layout() -> None:
    free = translate("maze", "go to cell (2, 2)", layout=LAYOUT)
    assert (free.room, free.goal_cell) == ("bottom_left", [2, 2])
    with pytest.raises(ValidationError, match=r"inside a maze wall \(row 5, column 3\)"):
        translate("maze", "go to cell (5, 3)", layout=LAYOUT)
    with pytest.raises(ValidationError, match=r"is on a gate \(row 5, column 2\)"):
        translate("maze", "go to row 5 column 2", layout=LAYOUT)
    wall_xy = LAYOUT.cell_center(7, 5)
    with pytest.raises(ValidationError, match="inside a maze wall"):
        translate("maze", f"go to x {wall_xy[0]:.4f} y {wall_xy[1]:.4f}", layout=LAYOUT)
    with pytest.raises(ValidationError, match=r"waypoint 1: .* inside a maze wall"):
        translate("maze", "via cell (5, 0) to the top right room", layout=LAYOUT)
    # Without a layout only the grid bounds are known: the same cell passes.
    assert translate("maze", "go to cell (5, 3)").goal_cell == [5, 3]


@pytest.mark.parametrize("seed", range(20))
def test_room_corner_cells_are_inside_their_room_for_any_layout(seed: int) -> None:
    layout = MazeLayout.random(np.random.default_rng(seed))
    for words, room in [
        ("bottom left", "bottom_left"),
        ("bottom right", "bottom_right"),
        ("top left", "top_left"),
        ("top right", "top_right"),
    ]:
        p = translate("maze", f"go to the {words} room", layout=layout)
        assert p.room == room == layout.room_of(*p.goal_cell)


def test_bin_final_place_must_be_inside_the_bin() -> None:
    inside = translate_program("bin", "place_Bin(1.2, 0.7)\nset_Gripper_Pos(1.22, 0.72, 0.425)")
    assert inside.goal == [1.22, 0.72, 0.425] and inside.waypoints == []
    with pytest.raises(ValidationError, match=r"outside the bin centred at \(1.20, 0.70\)"):
        translate_program("bin", "place_Bin(1.2, 0.7)\nset_Gripper_Pos(1.4, 0.72, 0.425)")
    with pytest.raises(ValidationError, match="not where a block rests in the bin"):
        translate_program("bin", "place_Bin(1.2, 0.7)\nset_Gripper_Pos(1.2, 0.7, 0.6)")
    with pytest.raises(ValidationError, match="placed at random"):
        translate_program("bin", "generate_Bin()\nset_Gripper_Pos(1.2, 0.7, 0.425)")
    with pytest.raises(ValidationError, match="never places the bin"):
        translate_program("bin", "set_Gripper_Pos(1.2, 0.7, 0.5)")
    with pytest.raises(ValidationError, match=r"placed twice \(program lines 1 and 2\)"):
        translate_program("bin", "generate_Bin()\nplace_Bin(1.2, 0.7)")
    before = translate_program("bin", "set_Gripper_Pos(1.3, 0.6, 0.6)\nplace_Bin(1.2, 0.7)")
    assert before.waypoints == [[1.3, 0.6, 0.6]] and before.goal[:2] == [1.2, 0.7]


def test_kitchen_ranges_come_from_the_franka_kitchen_model() -> None:
    assert translate_program("kitchen", "set_gas_Knob_Pos(-0.88, -0.01)").goal == [0.0, -0.88, -0.01]
    assert translate_program("kitchen", "set_microwave_Pos(-2.094)").goal[0] == -2.094
    with pytest.raises(ValidationError, match=r"knob_a \(knob angle\) -1.80 is outside the joint range"):
        translate_program("kitchen", "set_gas_Knob_Pos(-1.8, -0.01)")
    with pytest.raises(ValidationError, match=r"waypoint 1: microwave 0\.50"):
        translate_program("kitchen", "set_microwave_Pos(0.5)\nset_microwave_Pos(-0.75)")
    with pytest.raises(ValidationError, match="sets no goal"):
        translate_program("kitchen", "reset_environment()\ndo_simulation()")


def test_weights_and_waypoints_from_the_program() -> None:
    p = translate_program(
        "pick_place",
        "set_Waypoint_Weight(0.5)\nset_Gripper_Pos(1.2, 0.6, 0.5)\nset_Gripper_Pos(1.4, 0.9, 0.6)\n"
        "set_Distance_Weight(2)",
    )
    assert (p.waypoint_weight, p.distance_weight) == (0.5, 2.0)
    assert p.waypoints == [[1.2, 0.6, 0.5]] and p.goal == [1.4, 0.9, 0.6]
    with pytest.raises(ValidationError, match="distance_weight 20 must lie"):
        translate_program("pick_place", "set_Distance_Weight(20)\nset_Gripper_Pos(1.2, 0.6, 0.5)")


def test_maze_route_and_reach_from_the_program() -> None:
    program = "generate_maze()\nset_Goal_Cell(0, 10)\nroute_Through_Gates(2)\nset_Subgoal_Reach(0.15)"
    p = translate_program("maze", program)
    assert (p.route_weight, p.subgoal_reach) == (2.0, 0.15)
    assert RewardParams.from_json(p.to_json()) == p
    for program, reason in (
        ("set_Goal_Cell(0, 10)\nroute_Through_Gates(11)", "route_weight 11 must lie"),
        ("set_Goal_Cell(0, 10)\nset_Subgoal_Reach(0)", r"subgoal_reach 0 m must lie in \(0, 1\] m"),
        ("set_Goal_Cell(0, 10)\nset_Subgoal_Reach(1.5)", "subgoal_reach 1.5 m must lie"),
    ):
        with pytest.raises(ValidationError, match=reason):
            translate_program("maze", program)


def test_validation_is_idempotent_and_frozen() -> None:
    p = translate("maze", "go to the bottom left room")
    assert p.validated() == p
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.goal = [0.0, 0.0, 0.0]  # type: ignore[misc]
    assert issubclass(ValidationError, TranslationError)


def test_g_star() -> None:
    assert translate("pick_place", "x 1.3 y 0.8 z 0.5").g_star().tolist() == [1.3, 0.8, 0.5]
    random_bin = translate("bin", "put it in the bin")
    with pytest.raises(ValueError, match="pass its desired goal"):
        random_bin.g_star()
    assert random_bin.g_star(np.array([1.2, 0.7, 0.425])).tolist() == [1.2, 0.7, 0.425]
