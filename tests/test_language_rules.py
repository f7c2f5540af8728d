"""The offline ``rules`` backend: many phrasings, exact determinism, rejections with reasons."""

from __future__ import annotations

import pytest

from lgr2_ros.language import InstructionError, TranslationError, ValidationError, translate
from lgr2_ros.language.backends.rules import RulesBackend
from lgr2_ros.language.prompts import load_prompts

CELL_X = 0.5 / 11
CELL_Y = 0.54 / 11


def _cell(row: int, col: int) -> list[float]:
    return [1.05 + (col + 0.5) * CELL_X, 0.48 + (row + 0.5) * CELL_Y, 0.42]


PHRASINGS: list[tuple[str, str, list[float], list[list[float]]]] = [
    ("pick_place", "pick up the block and hold it at x 1.30, y 0.80, z 0.60", [1.3, 0.8, 0.6], []),
    ("pick_place", "Move the cube to (1.3, 0.8, 0.6)", [1.3, 0.8, 0.6], []),
    ("pick_place", "hold it at 1.3, 0.8, 0.6", [1.3, 0.8, 0.6], []),
    ("pick_place", "place the object at 130 cm, 80 cm, 60 cm", [1.3, 0.8, 0.6], []),
    ("pick_place", "put the ball at (130, 80, 60) cm", [1.3, 0.8, 0.6], []),
    ("pick_place", "x: 1300 mm, y: 800 mm, z: 600 mm", [1.3, 0.8, 0.6], []),
    ("pick_place", "x 1.30 m y 0.80 m z 60 cm", [1.3, 0.8, 0.6], []),
    ("pick_place", "x 130 y 80 z 60 centimetres for the brick", [1.3, 0.8, 0.6], []),
    ("pick_place", "lift the cuboid to a height of 0.55 m at x=1.25 y=0.70", [1.25, 0.7, 0.55], []),
    ("pick_place", "z 0.6 x 1.3 y 0.8 - hold the apple there", [1.3, 0.8, 0.6], []),
    ("pick_place", "Pick the block, raise it to z=0.5m, x=1.35m, y=0.75m", [1.35, 0.75, 0.5], []),
    ("pick_place", "put the block on the table at x 1.2 y 0.6", [1.2, 0.6, 0.42], []),
    ("pick_place", "hold the apple 10 cm above the table at x 1.3 y 0.75", [1.3, 0.75, 0.52], []),
    (
        "pick_place",
        "carry the block via x 1.2 y 0.6 z 0.5 then to x 1.4 y 0.9 z 0.6",
        [1.4, 0.9, 0.6],
        [[1.2, 0.6, 0.5]],
    ),
    ("maze", "go to the bottom right room", _cell(0, 10), []),
    ("maze", "navigate to the top-left room", _cell(10, 0), []),
    ("maze", "reach the north east corner", _cell(10, 10), []),
    ("maze", "move to the lower left room", _cell(0, 0), []),
    ("maze", "go to cell (2, 8)", _cell(2, 8), []),
    ("maze", "row 2 column 8", _cell(2, 8), []),
    ("maze", "go to column 8, row 2", _cell(2, 8), []),
    ("maze", "go to x 1.40 y 0.90", [1.4, 0.9, 0.42], []),
    ("maze", "go to (140, 90) cm", [1.4, 0.9, 0.42], []),
    ("maze", "pass through cell (5, 1) and then reach the top right room", _cell(10, 10), [_cell(5, 1)]),
    ("bin", "put the block in the bin", [1.3, 0.75, 0.425], []),
    ("bin", "drop the cube into the bin at x 1.20 y 0.70", [1.2, 0.7, 0.425], []),
    ("bin", "place the object in the basket at (1.25, 0.85)", [1.25, 0.85, 0.425], []),
    ("bin", "put the block in the container at 125 cm, 70 cm", [1.25, 0.7, 0.425], []),
    (
        "bin",
        "carry the cube over (1.3, 0.6, 0.6), then drop it into the bin at (1.4, 0.9)",
        [1.4, 0.9, 0.425],
        [[1.3, 0.6, 0.6]],
    ),
    ("kitchen", "open the microwave and turn the knob", [-0.75, -0.88, -0.01], [[-0.75, 0.0, 0.0]]),
    (
        "kitchen",
        "open the microwave to -0.75 and turn the gas knob to (-0.88, -0.01)",
        [-0.75, -0.88, -0.01],
        [[-0.75, 0.0, 0.0]],
    ),
    (
        "kitchen",
        "Open the microwave door to 0.75 rad, then turn the stove knob to -0.88, -0.01",
        [-0.75, -0.88, -0.01],
        [[-0.75, 0.0, 0.0]],
    ),
    ("kitchen", "turn on the burner then open the microwave", [-0.75, -0.88, -0.01], [[0.0, -0.88, -0.01]]),
    ("kitchen", "open the microwave door 45 degrees", [-0.785398163, 0.0, 0.0], []),
    ("kitchen", "close the microwave and turn off the knob", [0.0, 0.0, 0.0], []),
    ("kitchen", "turn the gas knob to -0.5", [0.0, -0.5, -0.01], []),
]


@pytest.mark.parametrize(("task", "instruction", "goal", "waypoints"), PHRASINGS)
def test_phrasings(task: str, instruction: str, goal: list[float], waypoints: list[list[float]]) -> None:
    p = translate(task, instruction)
    assert p.goal == pytest.approx(goal, abs=1e-6)
    assert len(p.waypoints) == len(waypoints)
    for got, want in zip(p.waypoints, waypoints, strict=True):
        assert got == pytest.approx(want, abs=1e-6)
    assert (p.task, p.backend, p.model, p.instruction) == (task, "rules", "rules-v1", instruction)


def test_same_instruction_same_parameters() -> None:
    for task, instruction, _, _ in PHRASINGS:
        assert translate(task, instruction).to_json() == translate(task, instruction).to_json()


def test_maze_rooms_and_cells_are_recorded() -> None:
    p = translate("maze", "go to the bottom right room")
    assert (p.room, p.goal_cell) == ("bottom_right", [0, 10])
    assert translate("maze", "go to cell (5, 5)").room is None  # depends on the walls: unknown here


def test_random_bin_takes_its_goal_from_the_environment() -> None:
    p = translate("bin", "put the block in the bin")
    assert (p.goal_source, p.bin_center) == ("env", None)
    assert "generate_Bin()" in p.program
    placed = translate("bin", "put the block in the bin at x 1.2 y 0.7")
    assert (placed.goal_source, placed.bin_center) == ("instruction", [1.2, 0.7])
    assert "place_Bin(1.2, 0.7)" in placed.program


BAD, UNREAD, ANY = ValidationError, InstructionError, TranslationError


@pytest.mark.parametrize(
    ("task", "instruction", "error", "reason"),
    [
        ("pick_place", "cube to x 1.3 y 0.8 z 0.8", BAD, "z 0.80 is above the highest reachable 0.66"),
        ("pick_place", "cube to x 1.3 y 0.8 z 0.3", BAD, "z 0.30 is below the table height 0.42"),
        ("pick_place", "cube to x 1.7 y 0.8 z 0.5", BAD, r"x 1.70 is outside the table \(x 1.05..1.55\)"),
        ("pick_place", "cube to x 1.3 y 0.2 z 0.5", BAD, "y 0.20 is outside the table"),
        ("pick_place", "hold the block at 0.42 cm, 0.8 m, 0.5 m", BAD, "x 0.0042 is outside the table"),
        ("pick_place", "move block to x 1.3 y 0.8", UNREAD, "has no height"),
        ("pick_place", "make me a sandwich", UNREAD, "found no target position"),
        ("pick_place", "   ", UNREAD, "the instruction is empty"),
        ("maze", "go to x 1.40 y 0.90 z 0.6", BAD, "z 0.60 is not the table height 0.42"),
        ("maze", "go to cell (12, 3)", BAD, r"cell \(row 12, column 3\) is outside the 11 x 11 maze grid"),
        ("maze", "go to x 2 y 0.9", BAD, r"\(2.00, 0.90\) is outside the maze"),
        ("maze", "go to cell (1.5, 2)", ANY, "must be an integer"),
        ("maze", "fly away", UNREAD, "found no maze target"),
        ("bin", "put the block in the bin at x 1.54 y 0.8", BAD, "puts the bin's walls off the table"),
        ("bin", "pick up the block", UNREAD, "does not mention the bin"),
        ("bin", "put the block in the bin at x 1.2 y 0.7 and in the bin at x 1.3 y 0.8", UNREAD, "twice"),
        ("kitchen", "open the microwave to +0.5", BAD, r"microwave 0.50 is outside the joint range \[-2.094"),
        ("kitchen", "open the microwave 200 degrees", BAD, "microwave -3.4907 is outside"),
        ("kitchen", "turn the knob to (-0.88, -0.5)", BAD, "knob_b .burner slide. -0.50 is outside"),
        ("kitchen", "make coffee", UNREAD, "neither the microwave nor the gas knob"),
    ],
)
def test_rejections_name_the_reason(task: str, instruction: str, error: type, reason: str) -> None:
    with pytest.raises(error, match=reason):
        translate(task, instruction)


def test_stage_two_reads_only_the_description() -> None:
    rules = RulesBackend()
    prompts = load_prompts("pick_place")
    description = rules.describe(prompts, "hold the cube at x 1.3 y 0.8 z 0.6")
    assert description == "Object: cube\nFinal: (x, y, z) = (1.3, 0.8, 0.6) m\n"
    program = rules.code(prompts, description)
    assert "set_Gripper_Pos(1.3, 0.8, 0.6)" in program
    edited = description.replace("0.6)", "0.5)")
    assert "set_Gripper_Pos(1.3, 0.8, 0.5)" in rules.code(prompts, edited)
    with pytest.raises(InstructionError, match="cannot read the line"):
        rules.code(prompts, "Teleport: everywhere")


def test_maze_route_and_subgoal_reach_from_words() -> None:
    p = translate("maze", "go to the bottom right room through the gates, subgoals within 20 cm")
    assert p.goal == pytest.approx(_cell(0, 10)) and p.waypoints == []
    assert (p.route_weight, p.subgoal_reach) == (1.0, 0.2)
    assert "Route: through the gates" in p.description and "set_Subgoal_Reach(0.2)" in p.program
    q = translate("maze", "go around the walls to cell (2, 8) with hops of at most 0.15 m")
    assert q.goal == pytest.approx(_cell(2, 8)) and (q.route_weight, q.subgoal_reach) == (1.0, 0.15)
    plain = translate("maze", "go to the bottom right room")
    assert (plain.route_weight, plain.subgoal_reach) == (0.0, None)
