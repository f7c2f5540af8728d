"""Roles of points: the words around a point, not its place in the sentence, make it the goal.

"A via B", "via B, A", "A, passing through B first": A is the goal, B the waypoint. Where the
words cannot tell the goal apart the rules backend refuses with the reason instead of guessing.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lgr2_ros.language import InstructionError, translate
from lgr2_ros.language.prompts import load_prompts

CELL_X = 0.5 / 11
CELL_Y = 0.54 / 11
A = [1.4, 0.9, 0.6]
B = [1.2, 0.6, 0.5]
XA = "x 1.4 y 0.9 z 0.6"
XB = "x 1.2 y 0.6 z 0.5"


def _cell(row: int, col: int) -> list[float]:
    return [1.05 + (col + 0.5) * CELL_X, 0.48 + (row + 0.5) * CELL_Y, 0.42]


def _check(task: str, instruction: str, goal: list[float], waypoints: list[list[float]]) -> None:
    p = translate(task, instruction)
    assert p.goal == pytest.approx(goal, abs=1e-6), instruction
    assert len(p.waypoints) == len(waypoints), instruction
    for got, want in zip(p.waypoints, waypoints, strict=True):
        assert got == pytest.approx(want, abs=1e-6), instruction


@pytest.mark.parametrize(
    ("task", "instruction", "goal", "waypoints"),
    [
        ("pick_place", f"hold the block at {XA} via {XB}", A, [B]),
        ("pick_place", f"hold the block at {XA} passing through {XB} first", A, [B]),
        ("pick_place", f"via {XB}, hold it at {XA}", A, [B]),
        ("pick_place", f"hold the block at {XA} by way of {XB}", A, [B]),
        ("pick_place", f"hold the block at {XA}, stopping at {XB} first", A, [B]),
        ("pick_place", f"stop at {XB} on the way to {XA}", A, [B]),
        ("pick_place", f"on the way to {XA}, stop at {XB}", A, [B]),
        ("pick_place", f"hold the block at {XA}, touching {XB} on the way", A, [B]),
        ("pick_place", f"move the block to {XA} after {XB}", A, [B]),
        ("pick_place", f"after passing through {XB}, hold the block at {XA}", A, [B]),
        ("pick_place", f"hold it at {XB} first, then at {XA}", A, [B]),
        ("pick_place", f"first go to {XB}, then hold it at {XA}", A, [B]),
        ("pick_place", f"hold it at {XA} with a stop at {XB}", A, [B]),
        ("pick_place", f"finally hold it at {XA}, and at {XB} before that", A, [B]),
        ("pick_place", f"the goal is {XA}, visiting {XB}", A, [B]),
        ("pick_place", f"carry the block via {XB} then to {XA}", A, [B]),  # order and role agree
        ("pick_place", f"hold it at {XB} then at {XA}", A, [B]),  # "then" orders unmarked points
        (
            "pick_place",
            f"move the block to {XA} via {XB} and (1.3, 0.7, 0.5)",
            A,
            [B, [1.3, 0.7, 0.5]],
        ),
        ("maze", "go to the top left room via cell (5, 5)", _cell(10, 0), [_cell(5, 5)]),
        ("maze", "via cell (5, 5), go to the top left room", _cell(10, 0), [_cell(5, 5)]),
        ("maze", "go to the top left room passing through cell (5, 5) first", _cell(10, 0), [_cell(5, 5)]),
        ("maze", "reach row 2 column 8 by way of the bottom right room", _cell(2, 8), [_cell(0, 10)]),
        ("maze", "go to the top right room, then to cell (2, 2)", _cell(2, 2), [_cell(10, 10)]),
        (
            "bin",
            "put the block in the bin at x 1.2 y 0.7 via (1.3, 0.6, 0.6)",
            [1.2, 0.7, 0.425],
            [[1.3, 0.6, 0.6]],
        ),
        (
            "bin",
            "via (1.3, 0.6, 0.6) put the block into the bin at x 1.2 y 0.7",
            [1.2, 0.7, 0.425],
            [[1.3, 0.6, 0.6]],
        ),
        # "via" marks a waypoint even right after the bin word: the bin is then placed at random.
        ("bin", "put the block in the bin via (1.3, 0.6, 0.6)", [1.3, 0.75, 0.425], [[1.3, 0.6, 0.6]]),
    ],
)
def test_the_role_words_pick_the_goal_whatever_the_order(
    task: str, instruction: str, goal: list[float], waypoints: list[list[float]]
) -> None:
    _check(task, instruction, goal, waypoints)


def test_the_examples_record_the_goal_cell_and_room_of_the_goal() -> None:
    p = translate("maze", "go to the top left room via cell (5, 5)")
    assert (p.goal_cell, p.room) == ([10, 0], "top_left")
    assert p.description.index("Waypoint: cell (row 5, column 5)") < p.description.index("Final:")


@pytest.mark.parametrize(
    ("task", "instruction", "reason"),
    [
        (
            "pick_place",
            f"hold the block at {XA} and {XB}",
            "cannot tell which of positions 1 and 2 is the goal",
        ),
        ("pick_place", f"{XA} {XB}", "cannot tell which of positions 1 and 2 is the goal"),
        ("pick_place", f"hold it at {XA} or {XB}", "cannot tell which"),
        (
            "pick_place",
            f"via {XA} and {XB}",
            "every position is marked as a waypoint .'via'. and none as the goal",
        ),
        ("pick_place", f"via {XA} and through {XB}", "every position is marked as a waypoint"),
        ("pick_place", f"pass through {XB}", "the position is marked as a waypoint"),
        (
            "pick_place",
            f"the goal is {XA} and the destination is {XB}",
            "positions 1 and 2 are each marked as the goal",
        ),
        ("pick_place", f"finally go to {XA} first", "marked both as a waypoint .'first'. and as the goal"),
        ("pick_place", f"move the block from {XB} to {XA}", "position 1 is a start position .'from'."),
        ("pick_place", f"pick up the block at {XB} and hold it at {XA}", "position 1 is a start position"),
        ("pick_place", f"hold it at {XA} but not via {XB}", "position 2 is one to avoid .'not'."),
        ("pick_place", f"hold it at {XA} avoiding {XB}", "position 2 is one to avoid"),
        ("maze", "go to cell (2, 8) and cell (5, 5)", "cannot tell which of positions 1 and 2 is the goal"),
        (
            "maze",
            "go from the bottom left room to the top right room",
            "the gripper starts where the environment",
        ),
        ("maze", "via cell (5, 5)", "marked as a waypoint"),
        ("bin", f"put the block in the bin, finally at {XB}", "in the bin task the block ends in the bin"),
        ("bin", "carry the cube over (1.3, 0.6, 0.6) into the bin", "places the bin or is a waypoint"),
    ],
)
def test_roles_that_cannot_be_told_apart_are_refused(task: str, instruction: str, reason: str) -> None:
    with pytest.raises(InstructionError, match=reason):
        translate(task, instruction)


def test_through_the_gates_is_a_route_word_not_a_point() -> None:
    p = translate("maze", "go through the gates to cell (2, 8)")
    assert (p.goal_cell, p.waypoints, p.route_weight) == ([2, 8], [], 1.0)
    q = translate("maze", "go through the gates to cell (2, 8) via cell (5, 5)")
    assert q.goal_cell == [2, 8] and q.waypoints == [pytest.approx(_cell(5, 5))] and q.route_weight == 1.0
    r = translate("maze", "go to the bottom right room through the gates via cell (5, 1)")
    assert r.goal_cell == [0, 10] and r.waypoints == [pytest.approx(_cell(5, 1))] and r.route_weight == 1.0
    s = translate("maze", "go via the gates to the top right room")
    assert (s.goal_cell, s.waypoints, s.route_weight) == ([10, 10], [], 1.0)


# --- phrasings drawn at random: a goal clause and a waypoint clause, in either order.

_COORDS = st.tuples(
    st.integers(106, 154).map(lambda v: v / 100),
    st.integers(41, 109).map(lambda v: v / 100),
    st.integers(43, 65).map(lambda v: v / 100),
)
_FORMATS = (
    "x {x} y {y} z {z}",
    "x={x}, y={y}, z={z}",
    "({x}, {y}, {z})",
    "{x}, {y}, {z}",
    "z {z} x {x} y {y}",
    "({xc}, {yc}, {zc}) cm",
)
_GOALS = ("hold the block at {}", "move the cube to {}", "put it at {}", "carry the ball to {}", "go to {}")
_WAY_BEFORE = ("via {}", "through {}", "passing through {}", "by way of {}", "stopping at {}", "after {}")
_WAY_AFTER = ("passing through {} first", "stopping at {} on the way", "touching {} along the way")


def _fmt(p: tuple[float, float, float], form: str) -> str:
    x, y, z = p
    return form.format(x=x, y=y, z=z, xc=round(x * 100), yc=round(y * 100), zc=round(z * 100))


@st.composite
def _two_points(draw: st.DrawFn) -> tuple[str, list[float], list[float]]:
    goal, way = draw(_COORDS), draw(_COORDS)
    g = draw(st.sampled_from(_GOALS)).format(_fmt(goal, draw(st.sampled_from(_FORMATS))))
    w_point = _fmt(way, draw(st.sampled_from(_FORMATS)))
    if draw(st.booleans()):
        w = draw(st.sampled_from(_WAY_BEFORE)).format(w_point)
        text = f"{w}, {g}" if draw(st.booleans()) else f"{g} {w}"
    else:
        text = f"{g}, {draw(st.sampled_from(_WAY_AFTER)).format(w_point)}"
    return text, list(goal), list(way)


@settings(max_examples=300, deadline=None)
@given(case=_two_points())
def test_random_phrasings_the_waypoint_word_decides(case: tuple[str, list[float], list[float]]) -> None:
    text, goal, way = case
    _check("pick_place", text, goal, [way])


@settings(max_examples=150, deadline=None)
@given(
    a=_COORDS,
    b=_COORDS,
    join=st.sampled_from((" and ", " ", ", ", " or ", " and also ")),
    form=st.sampled_from(_FORMATS),
)
def test_random_points_without_role_words_are_refused(
    a: tuple[float, float, float], b: tuple[float, float, float], join: str, form: str
) -> None:
    with pytest.raises(InstructionError, match="cannot tell which of positions 1 and 2 is the goal"):
        translate("pick_place", f"hold the block at {_fmt(a, form)}{join}{_fmt(b, form)}")


_ROOMS = {
    "bottom left": (0, 0),
    "bottom right": (0, 10),
    "top left": (10, 0),
    "top right": (10, 10),
}


@settings(max_examples=200, deadline=None)
@given(
    room=st.sampled_from(sorted(_ROOMS)),
    cell=st.tuples(st.integers(0, 10), st.integers(0, 10)),
    marker=st.sampled_from(_WAY_BEFORE),
    before=st.booleans(),
    route=st.sampled_from(("", " through the gates", " around the walls")),
)
def test_random_maze_phrasings_the_waypoint_word_decides(
    room: str, cell: tuple[int, int], marker: str, before: bool, route: str
) -> None:
    goal = f"go to the {room} room{route}"
    way = marker.format(f"cell ({cell[0]}, {cell[1]})")
    p = translate("maze", f"{way}, {goal}" if before else f"{goal} {way}")
    assert p.goal_cell == list(_ROOMS[room]) and p.room == room.replace(" ", "_")
    assert p.waypoints == [pytest.approx(_cell(*cell))]
    assert p.route_weight == (1.0 if route else 0.0)


@pytest.mark.parametrize("task", ["maze", "pick_place", "bin"])
def test_the_prompts_state_the_same_rules(task: str) -> None:
    text = load_prompts(task).motion_descriptor
    for words in ('"via"', '"passing through"', '"by way of"', 'first"', "Refuse:", "Note:"):
        assert words in text, (task, words)
    if task != "bin":
        assert "wherever it stands" in text and "Refuse rather than guess" in text
    if task == "maze":
        assert '"Through the gates"' in text and "never positions" in text
    assert "change nothing in the program" in load_prompts(task).reward_coder
