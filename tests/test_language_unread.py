"""Nothing of an instruction is dropped without a word: refused with the words, or a warning.

A position phrase that cannot be read is refused naming its words; a coordinate the task does
not use (the z of the bin, a z with a maze cell) becomes a warning of the RewardParams (and a
line on stderr of ``lgr2 translate``); decimal commas are read where unambiguous, else refused.
"""

from __future__ import annotations

import json
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lgr2_ros.cli import main
from lgr2_ros.language import InstructionError, RewardParams, TranslationError, ValidationError, translate
from lgr2_ros.language.params import SCHEMA_VERSION
from lgr2_ros.language.prompts import Prompts, load_prompts
from lgr2_ros.language.translator import translate_program

BIN_Z = "z 0.5 of the bin position is ignored: the bin stands on the table"


@pytest.mark.parametrize(
    ("task", "instruction", "words"),
    [
        ("bin", "put the block in the container located 20 cm left of center", "'20 cm left of center'"),
        ("bin", "put the block in the bin on the left", "'on the left'"),
        ("bin", "put the block in the bin located near the edge", "'near the edge'"),
        ("bin", "put the block in the bin at the centre of the table", "'at the centre of the table'"),
        ("bin", "put the block in the basket placed over there", "'placed over there'"),
        ("pick_place", "hold the block at x 1.3 y 0.8 z 0.6 for 4 seconds", "'4 seconds'"),
        ("pick_place", "hold the block 10 cm left of x 1.3 y 0.8 z 0.6", "'10 cm left of'"),
        ("pick_place", "hold the block above the bowl at x 1.3 y 0.8 z 0.6", "'above the bowl at'"),
        ("pick_place", "hold it at x 1.3 y 0.8 z 0.6 within 2 cm", "'2 cm'"),
        ("pick_place", "hold the block 4 inches above the table at x 1.3 y 0.8", "'4 inches above the table"),
        ("maze", "go to cell 28", "'28'"),
        ("maze", "go to the bottom right room, next to the gate", "'next to the gate'"),
        ("maze", "go to the top right room, subgoals of about 20 cm", "'20 cm'"),
    ],
)
def test_an_unreadable_position_phrase_is_refused_naming_its_words(
    task: str, instruction: str, words: str
) -> None:
    with pytest.raises(InstructionError, match=re.escape(words)) as info:
        translate(task, instruction)
    assert "could not be read as" in str(info.value)


@pytest.mark.parametrize(
    ("task", "instruction", "reason"),
    [
        (
            "pick_place",
            "hold the block at x 1.3 ft y 0.8 z 0.6",
            "'ft' after 'x 1.3' is not a unit this reader knows",
        ),
        ("pick_place", "hold the block at (1.3, 0.8, 0.6) inches", "'inches' after '(1.3, 0.8, 0.6)'"),
        ("bin", "put the block in the bin at x 120 % y 70", "'%' after"),
        ("maze", "go to the left room", "'left room' is not a room of the maze"),
        ("maze", "go to the top right room via the left room", "'left room' is not a room"),
        ("pick_place", "hold the block at cell (2, 8) z 0.5", "rooms and cells belong to the maze"),
        ("bin", "put the block in the bin in the top left room", "rooms and cells belong to the maze"),
    ],
)
def test_other_units_and_words_of_another_task_are_refused(task: str, instruction: str, reason: str) -> None:
    with pytest.raises(InstructionError, match=re.escape(reason)):
        translate(task, instruction)


def test_the_z_of_the_bin_is_a_warning_not_dropped() -> None:
    for text in (
        "put the block in the bin at x 1.2 y 0.7 z 0.5",
        "put the block in the bin at (1.2, 0.7, 0.5)",
    ):
        p = translate("bin", text)
        assert p.bin_center == [1.2, 0.7] and p.goal == [1.2, 0.7, 0.425]
        assert len(p.warnings) == 1 and p.warnings[0].startswith(BIN_Z)
        assert f"Note: {p.warnings[0]}" in p.description
    assert translate("bin", "put the block in the bin at x 1.2 y 0.7").warnings == []


def test_a_z_with_a_maze_cell_or_room_is_a_warning() -> None:
    p = translate("maze", "go to cell (2, 8) at z 0.5")
    assert p.goal_cell == [2, 8] and p.goal[2] == 0.42
    assert p.warnings == [
        "z 0.5 of cell (2, 8) is ignored: a maze cell is at table height (0.42), where the gripper stays"
    ]
    q = translate("maze", "go to the top left room at height 60 cm")
    assert q.goal_cell == [10, 0] and q.warnings[0].startswith("z 0.6 of the top left room is ignored")
    assert translate("maze", "go to the top left room at height 0.42").warnings == []  # it is the table
    with pytest.raises(ValidationError, match=r"z 0\.60 is not the table height"):  # a coordinate is used
        translate("maze", "go to x 1.40 y 0.90 z 0.6")


@pytest.mark.parametrize(
    ("task", "instruction", "goal"),
    [
        ("pick_place", "hold the block at x 1,3 y 0,8 z 0,6", [1.3, 0.8, 0.6]),
        ("pick_place", "hold the block at x=1,3, y=0,8, z=0,6", [1.3, 0.8, 0.6]),
        ("pick_place", "hold the block at (1,3; 0,8; 0,6)", [1.3, 0.8, 0.6]),
        ("pick_place", "hold the block at 1,3; 0,8; 0,6", [1.3, 0.8, 0.6]),
        ("bin", "put the block in the bin at x 1,2 y 0,7", [1.2, 0.7, 0.425]),
        ("maze", "go to x 1,4 y 0,9", [1.4, 0.9, 0.42]),
        ("pick_place", "place the block at (130,80,60) cm", [1.3, 0.8, 0.6]),  # no decimal: a tuple
    ],
)
def test_decimal_commas_are_read_where_unambiguous(task: str, instruction: str, goal: list[float]) -> None:
    assert translate(task, instruction).goal == pytest.approx(goal)


@pytest.mark.parametrize(
    ("task", "instruction", "reason"),
    [
        ("pick_place", "hold the block at x 1,300 mm y 800 mm z 600 mm", "'x 1,300' is ambiguous"),
        ("pick_place", "hold the block at (1,3, 0,8, 0,6)", "mixes commas inside numbers"),
        ("pick_place", "hold the block at 1,3, 0,8, 0,6", "mixes commas inside numbers"),
        ("pick_place", "hold the block at (1,3)", r"'\(1,3\)' is ambiguous: a decimal comma or two numbers"),
        ("maze", "go to (5,5)", r"write 5.5, or '5, 5'"),
        ("kitchen", "open the microwave to 0,75", "'0,75' is ambiguous"),
    ],
)
def test_ambiguous_commas_are_refused_never_outside_the_table(
    task: str, instruction: str, reason: str
) -> None:
    with pytest.raises(InstructionError, match=reason) as info:
        translate(task, instruction)
    assert "outside the table" not in str(info.value)


@pytest.mark.parametrize(
    ("instruction", "reason"),
    [
        ("open the microwave to -0.75 and -1.0", "the microwave takes one number; cannot use '-1.0'"),
        ("turn the knob to -0.5, -0.01, -0.3", "the gas knob takes at most two numbers"),
        ("open the microwave for 3 seconds", "'3 seconds' is not an angle"),
        ("in 5 minutes open the microwave", "comes before any device"),
        ("open the microwave after turning on the knob", "the order word 'after' is not understood"),
        ("before turning the knob, open the microwave", "the order word 'before'"),
        ("open the microwave, but turn on the knob first", "the order word 'first'"),
    ],
)
def test_kitchen_numbers_and_order_words_it_cannot_use_are_refused(instruction: str, reason: str) -> None:
    with pytest.raises(InstructionError, match=reason):
        translate("kitchen", instruction)
    # "first" closing the first step keeps the written order.
    assert translate("kitchen", "open the microwave first, then turn the knob").waypoints == [
        [-0.75, 0.0, 0.0]
    ]


_EXTRAS = (
    "{n} cm left of center",
    "for {n} seconds",
    "{n} inches higher",
    "within {n} cm",
    "{n} times",
    "about {n} m from the edge",
)
_VALID = {
    "pick_place": "hold the block at x 1.3 y 0.8 z 0.6",
    "bin": "put the block in the bin at x 1.2 y 0.7",
    "maze": "go to the bottom right room",
}


@settings(max_examples=200, deadline=None)
@given(
    task=st.sampled_from(sorted(_VALID)),
    extra=st.sampled_from(_EXTRAS),
    n=st.one_of(st.integers(1, 999).map(str), st.decimals(0, 99, places=2).map(str)),
    join=st.sampled_from((" ", ", ", " and ", ", then ")),
)
def test_a_number_no_point_uses_is_never_dropped(task: str, extra: str, n: str, join: str) -> None:
    text = _VALID[task] + join + extra.format(n=n)
    with pytest.raises(InstructionError) as info:
        translate(task, text)
    assert n in str(info.value)


def test_warnings_round_trip_and_old_records_load() -> None:
    p = translate("bin", "put the block in the bin at x 1.2 y 0.7 z 0.5")
    d = json.loads(p.to_json())
    assert d["warnings"] == p.warnings and d["version"] == SCHEMA_VERSION == 1
    assert RewardParams.from_json(p.to_json()) == p and RewardParams.from_dict(p.to_dict()) == p
    old = p.to_dict()
    del old["warnings"]  # a record written before the field existed
    assert RewardParams.from_dict(old).warnings == []
    plain = translate("pick_place", "hold the block at x 1.3 y 0.8 z 0.6")
    assert plain.to_dict()["warnings"] == []
    for bad in ("z ignored", [1], ["two\nlines"], ["w"] * 40):
        with pytest.raises(ValidationError, match="warnings must be a list"):
            RewardParams.from_dict({**p.to_dict(), "warnings": bad})


def test_translate_prints_each_warning_on_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["translate", "--task", "bin", "put the block in the bin at x 1.2 y 0.7 z 0.5"])
    out, err = capsys.readouterr()
    assert rc == 0 and json.loads(out)["bin_center"] == [1.2, 0.7]
    assert err.count("\n") == 1 and err.startswith(f"lgr2 translate: warning: {BIN_Z}")
    rc = main(["translate", "--task", "bin", "put the block in the container located 20 cm left of center"])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and "'20 cm left of center' could not be read as a position" in err


class _Scripted:
    """A model backend that answers with fixed text (stage 1 description, stage 2 program)."""

    name = "scripted"
    model = "scripted-v1"

    def __init__(self, description: str, program: str = "") -> None:
        self.description, self.program = description, program

    def describe(self, prompts: Prompts, instruction: str) -> str:
        return self.description

    def code(self, prompts: Prompts, description: str) -> str:
        return self.program


def test_model_notes_become_warnings_and_refusals_stop_the_translation() -> None:
    noted = _Scripted(
        "Object: block\nBin: (x, y) = (1.2, 0.7) m\n"
        "Note: z 0.5 of the bin is not used: it stands on the table\n",
        "Sure!\n```python\nplace_Bin(1.2, 0.7)\n```\nThis places the bin.",
    )
    p = translate("bin", "the bin at x 1.2 y 0.7 z 0.5", noted, use_cache=False)
    assert p.warnings == ["z 0.5 of the bin is not used: it stands on the table"] and p.bin_center == [
        1.2,
        0.7,
    ]
    refused = _Scripted("Refuse: '20 cm left of center' cannot be read as a position\n")
    with pytest.raises(InstructionError, match="refused: '20 cm left of center' cannot be read"):
        translate("bin", "the container located 20 cm left of center", refused, use_cache=False)
    assert translate_program("bin", "place_Bin(1.2, 0.7)", description="Note: a\nNote: b\n").warnings == [
        "a",
        "b",
    ]


def test_the_rules_code_stage_reads_notes_and_refusals() -> None:
    from lgr2_ros.language.backends.rules import RulesBackend

    prompts = load_prompts("bin")
    program = RulesBackend().code(prompts, "Object: block\nBin: (x, y) = (1.2, 0.7) m\nNote: anything\n")
    assert "place_Bin(1.2, 0.7)" in program and "anything" not in program
    with pytest.raises(TranslationError, match="refused: no"):
        RulesBackend().code(prompts, "Refuse: no\n")
