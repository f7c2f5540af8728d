"""A chat answer's prose around its one code fence is ignored; code outside the fence is refused."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lgr2_ros.cli import main
from lgr2_ros.language import ParseError, translate_program
from lgr2_ros.language.parser import parse_program
from lgr2_ros.language.translator import model_code

BLOCK = "```python\nreset_environment()\nset_Gripper_Pos(1.3, 0.8, 0.6)\ndo_simulation()\n```"
CHAT = f"Sure! Here is the program:\n{BLOCK}\nThis sets the goal."


def test_prose_around_the_only_fence_is_ignored() -> None:
    p = translate_program("pick_place", CHAT)
    assert p.goal == [1.3, 0.8, 0.6] and p.program == BLOCK
    # The same prose on the fence's own lines, and a mention of a call the block makes.
    same_line = "Here you go: " + BLOCK + " Enjoy!\nset_Gripper_Pos(1.3,0.8,0.6) is the goal."
    assert translate_program("pick_place", same_line).goal == [1.3, 0.8, 0.6]
    with pytest.raises(ParseError, match="line 7: code outside the code fence"):
        translate_program("pick_place", "Here:\n" + BLOCK + "\nset_Gripper_Pos(1.2, 0.6, 0.5) is the goal.")
    assert translate_program("pick_place", BLOCK).program == BLOCK  # a bare fence stays as it is
    with pytest.raises(ParseError, match="text outside the code fence"):
        parse_program(CHAT, "pick_place")  # the parser itself still takes only code


@pytest.mark.parametrize(
    ("answer", "line", "reason"),
    [
        (f"set_Gripper_Pos(1.2, 0.6, 0.5)\n{BLOCK}", 1, "code outside the code fence"),
        (f"Here:\n{BLOCK}\nset_Gripper_Pos(1.2, 0.6, 0.5)", 7, "code outside the code fence"),
        (f"Here:\n{BLOCK}\nimport os", 7, r"code outside the code fence \('import os'\)"),
        (f"Here:\n{BLOCK}\n    x = 1", 7, "code outside the code fence"),
        (f"{BLOCK}\nprint('done')", 6, "code outside the code fence"),
        (f"Also call set_Gripper_Pos(1.2, 0.6, 0.5) first.\n{BLOCK}", 1, "names the call 'set_Gripper_Pos"),
        (f"Here:\n{BLOCK}\nand\n{BLOCK}", 12, "expected one code fence"),
        ("Here:\n```python\nset_Gripper_Pos(1.3, 0.8, 0.6)\n", 2, "expected one code fence"),
    ],
)
def test_code_outside_the_fence_or_two_fences_are_refused(answer: str, line: int, reason: str) -> None:
    with pytest.raises(ParseError, match=reason) as info:
        translate_program("pick_place", answer)
    assert info.value.line == line


def test_the_command_accepts_a_chat_answer_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    answer = tmp_path / "answer.txt"
    answer.write_text(CHAT)
    rc = main(["translate", "--task", "pick_place", "--code", str(answer)])
    out, err = capsys.readouterr()
    assert (rc, err) == (0, "") and json.loads(out)["goal"] == [1.3, 0.8, 0.6]
    answer.write_text(f"{CHAT}\nset_Gripper_Pos(1.2, 0.6, 0.5)")
    rc = main(["translate", "--task", "pick_place", "--code", str(answer)])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and "line 8: code outside the code fence" in err


def test_stdin_answer_with_prose(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "stdin", io.StringIO("Of course.\n```\nset_Goal_Cell(0, 10)\n```\nDone."))
    assert main(["translate", "--task", "maze", "--code", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["goal_cell"] == [0, 10]


_VOCABULARY = (
    "Sure Here is the program This sets goal block and then it moves to a position of I hope helps "
    "not yet Done Note that you can change numbers OK"
)
_WORDS = st.sampled_from(_VOCABULARY.split(" "))
_PROSE = st.lists(
    st.builds(
        lambda ws, end: " ".join(ws) + end,
        st.lists(_WORDS, min_size=1, max_size=10),
        st.sampled_from(("", ".", "!", ":", "?")),
    ),
    max_size=3,
)


@settings(max_examples=200, deadline=None)
@given(before=_PROSE, after=_PROSE)
def test_random_prose_around_the_fence_changes_nothing(before: list[str], after: list[str]) -> None:
    answer = "\n".join([*before, BLOCK, *after])
    assert model_code(answer, "pick_place") == (BLOCK if answer.strip() != BLOCK else answer)
    assert translate_program("pick_place", answer).goal == [1.3, 0.8, 0.6]


_CODE = st.sampled_from(
    (
        "set_Gripper_Pos(1.2, 0.6, 0.5)",
        "generate_Object_Pos()",
        "import os",
        "from os import system",
        "x = 1",
        "open('f', 'w')",
        "def f():",
        "for i in range(3):",
        "pass",
    )
)


@settings(max_examples=150, deadline=None)
@given(before=_PROSE, after=_PROSE, code=_CODE, where=st.booleans())
def test_random_code_outside_the_fence_is_refused(
    before: list[str], after: list[str], code: str, where: bool
) -> None:
    lines = [*before, code, BLOCK, *after] if where else [*before, BLOCK, *after, code]
    with pytest.raises(ParseError, match="outside the code fence") as info:
        translate_program("pick_place", "\n".join(lines))
    assert info.value.line == (len(before) + 1 if where else len(before) + 5 + len(after) + 1)
