"""The reward-coder parser: accepts exactly the whitelisted call programs and runs nothing."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lgr2_ros.language.api import APIS, Call
from lgr2_ros.language.errors import ParseError, TranslationError
from lgr2_ros.language.parser import MAX_CALLS, MAX_CHARS, parse_program
from lgr2_ros.language.translator import model_code, translate_program
from lgr2_ros.world.tasks import LANGUAGE_TASKS as TASKS


def test_accepts_the_paper_style_program_with_fence_comments_and_import() -> None:
    text = (
        "```python\n"
        "import numpy as np\n"
        "reset_environment()\n"
        "# This is a new task so reset environment else we do not need it.\n"
        "set_Gripper_Pos(1.25, 0.70, +0.55)  # trailing comment\n"
        "\n"
        "set_Gripper_Pos(x_pos=1.4, z_pos=0.6, y_pos=0.85)\n"
        "do_simulation()\n"
        "```\n"
    )
    assert parse_program(text, "pick_place") == [
        Call("reset_environment", (), 3),
        Call("set_Gripper_Pos", (1.25, 0.7, 0.55), 5),
        Call("set_Gripper_Pos", (1.4, 0.85, 0.6), 7),
        Call("do_simulation", (), 8),
    ]


def test_negative_and_integer_literals_become_floats() -> None:
    calls = parse_program("set_gas_Knob_Pos(-1, -0.01)\nset_microwave_Pos(-.75)", "kitchen")
    assert calls == [Call("set_gas_Knob_Pos", (-1.0, -0.01), 1), Call("set_microwave_Pos", (-0.75,), 2)]
    assert all(type(a) is float for c in calls for a in c.args)


@pytest.mark.parametrize(
    ("program", "line", "reason"),
    [
        ("reset_environment()\nimport os", 2, "import of os is not allowed"),
        ("import subprocess", 1, "import of subprocess"),
        ("import numpy", 1, "import of numpy is not allowed"),
        ("import numpy as np, os", 1, "import of numpy, os"),
        ("from os import system", 1, "'from ... import'"),
        ("os.system('ls')", 1, "attribute access 'os.system'"),
        ("np.save('x', 1)", 1, "attribute access 'np.save'"),
        ("set_gas.Knob_Pos(-0.75, -0.1)", 1, "attribute access 'set_gas.Knob_Pos'"),
        ("reset_environment().x", 1, "attribute access"),
        ("foo()", 1, "unknown function 'foo'; the pick_place API is: reset_environment()"),
        ("exec('1')", 1, "calling 'exec' is not allowed"),
        ("eval('1')", 1, "calling 'eval' is not allowed"),
        ("__import__('os')", 1, "calling '__import__' is not allowed"),
        (
            "set_Gripper_Pos(1.3, 0.8)",
            1,
            r"set_Gripper_Pos\(x_pos, y_pos, z_pos\) takes 3 argument\(s\), got 2",
        ),
        ("set_Gripper_Pos(1, 2, 3, 4)", 1, "takes 3 argument"),
        ("set_Gripper_Pos('1.3', 0.8, 0.6)", 1, r"argument 1 \(x_pos\) of set_Gripper_Pos must be a number"),
        ("set_Gripper_Pos(x, 0.8, 0.6)", 1, "must be a number, got a name 'x'"),
        ("set_Gripper_Pos(True, 0.8, 0.6)", 1, "got a bool literal"),
        ("set_Gripper_Pos(None, 0.8, 0.6)", 1, "got a NoneType literal"),
        ("set_Gripper_Pos(1j, 0.8, 0.6)", 1, "got a complex literal"),
        ("set_Gripper_Pos(1 + 1, 0.8, 0.6)", 1, "an arithmetic expression"),
        ("set_Gripper_Pos(--1, 0.8, 0.6)", 1, "must be a number"),
        ("set_Gripper_Pos(~1, 0.8, 0.6)", 1, "must be a number"),
        ("set_Gripper_Pos(1e999, 0.8, 0.6)", 1, "not a finite number"),
        ("set_Gripper_Pos(*[1, 2, 3])", 1, r"\*args"),
        ("set_Gripper_Pos(1, 2, w=3)", 1, "has no parameter 'w'"),
        ("set_Gripper_Pos(1, 2, x_pos=3)", 1, "got parameter 'x_pos' twice"),
        ("set_Gripper_Pos(abs(1), 2, 3)", 1, "a nested call"),
        ("x = 1", 1, "an assignment is not allowed"),
        ("for i in range(3):\n    reset_environment()", 1, "a 'for' loop is not allowed"),
        ("while True:\n    pass", 1, "a 'while' loop"),
        ("if 1:\n    reset_environment()", 1, "an 'if' statement"),
        ("def f():\n    pass", 1, "a function definition"),
        ("class A:\n    pass", 1, "a class definition"),
        ("lambda: 1", 1, "a lambda is not a call"),
        ("[reset_environment() for _ in range(9)]", 1, "a comprehension is not a call"),
        ("with open('f') as f:\n    pass", 1, "a 'with' block"),
        ("'a docstring'", 1, "a bare string"),
        ("reset_environment()()", 1, "the called thing is a nested call"),
        ("reset_environment(); x = 1", 1, "an assignment"),
        ("reset_environment(", 1, "syntax error"),
        ("", None, "the program calls nothing"),
        ("# only a comment\nimport numpy as np", None, "the program calls nothing"),
        ("Here is the code:\n```python\nreset_environment()\n```", 1, "text outside the code fence"),
        ("```\nreset_environment()\n```\n```\ndo_simulation()\n```", 6, "expected one code fence"),
        ("reset_environment()\n\x00", 2, "NUL byte"),
    ],
)
def test_rejects_with_line_and_reason(program: str, line: int | None, reason: str) -> None:
    with pytest.raises(ParseError, match=reason) as info:
        parse_program(program, "pick_place")
    assert info.value.line == line
    if line is not None:
        assert str(info.value).startswith(f"line {line}: ")


def test_line_numbers_count_the_fence_and_lines_before_it() -> None:
    with pytest.raises(ParseError) as info:
        parse_program("\n```python\nreset_environment()\nset_Goal_Cell(1.5, 2)\n```", "maze")
    assert info.value.line == 4
    assert "argument 1 (row) of set_Goal_Cell must be an integer, got 1.5" in str(info.value)


def test_functions_are_per_task() -> None:
    with pytest.raises(ParseError, match="unknown function 'set_microwave_Pos'"):
        parse_program("set_microwave_Pos(-0.75)", "maze")
    with pytest.raises(ParseError, match="unknown function 'generate_Bin'"):
        parse_program("generate_Bin()", "pick_place")


def test_size_limits() -> None:
    with pytest.raises(ParseError, match=f"over the limit of {MAX_CHARS}"):
        parse_program("#" * (MAX_CHARS + 1), "maze")
    with pytest.raises(ParseError, match=f"over the limit of {MAX_CALLS}") as info:
        parse_program("\n".join(["reset_environment()"] * (MAX_CALLS + 1)), "maze")
    assert info.value.line == MAX_CALLS + 1
    with pytest.raises(ParseError, match="over the limit of 200"):
        parse_program("\n" * 250 + "reset_environment()", "maze")


@pytest.mark.parametrize("depth", [9, 100, 1000])
def test_deeply_nested_expressions_are_refused_before_parsing(depth: int) -> None:
    program = "set_microwave_Pos(" + "(" * depth + "-0.5" + ")" * depth + ")"
    with pytest.raises(ParseError, match=r"line 1: brackets nested deeper than 8"):
        parse_program(program, "kitchen")


def _hostile(path: str) -> list[str]:
    """Programs that would create ``path`` if anything ran them."""
    p = repr(path)
    return [
        f"open({p}, 'w')",
        f"__import__('os').system('touch ' + {p})",
        f"import os\nos.system('touch ' + {p})",
        f"import subprocess\nsubprocess.run(['touch', {p}])",
        f"exec(\"open({p}, 'w')\")",
        f"eval(\"open({p}, 'w')\")",
        f"set_Gripper_Pos(open({p}, 'w'), 1, 1)",
        f"set_Gripper_Pos(1, 1, z_pos=open({p}, 'w'))",
        f"[open({p}, 'w') for _ in range(1)]",
        f"(lambda: open({p}, 'w'))()",
        f"@open({p}, 'w')\ndef f():\n    pass",
        f"class A(open({p}, 'w')):\n    pass",
        f"def f(a=open({p}, 'w')):\n    pass",
        f"f\"{{open({p}, 'w')}}\"",
        f"(x := open({p}, 'w'))",
        f"with open({p}, 'w'):\n    pass",
        f"assert open({p}, 'w')",
        f"if open({p}, 'w'):\n    pass",
        f"np.os.system('touch ' + {p})",
        f"getattr(np, 'os').system('touch ' + {p})",
        f"().__class__.__bases__[0].__subclasses__()[0]({p})",
        f"reset_environment.__globals__['__builtins__']['open']({p}, 'w')",
        f"globals()['__builtins__'].open({p}, 'w')",
        f"ｏｐｅｎ({p}, 'w')",
        f"reset_environment(); open({p}, 'w')",
        f"```python\nreset_environment()\nopen({p}, 'w')\n```",
        f"import numpy as np\nnp.save({p}, np.zeros(1))",
        f"import numpy as np\nnp.zeros(1).tofile({p})",
    ]


@pytest.mark.parametrize("index", range(len(_hostile("x"))))
@pytest.mark.parametrize("task", TASKS)
def test_hostile_programs_are_rejected_and_never_run(tmp_path, index: int, task: str) -> None:
    canary = tmp_path / "pwned"
    program = _hostile(str(canary))[index]
    with pytest.raises(ParseError):
        parse_program(program, task)
    with pytest.raises(TranslationError):
        translate_program(task, program)
    assert not canary.exists()
    assert list(tmp_path.iterdir()) == []


def test_the_papers_own_sample_code_is_rejected() -> None:
    sample = (
        "import numpy as np\n"
        "def reset_environment():\n"
        '    print("Environment reset.")\n'
        "reset_environment()\n"
        "set_Gripper_Pos(3.0, 2.0, 0.56)\n"
    )
    with pytest.raises(ParseError, match="line 2: a function definition is not allowed"):
        parse_program(sample, "pick_place")


def test_model_code_takes_the_single_fenced_block_only() -> None:
    answer = "Sure! Here is the program:\n```python\nreset_environment()\n```\nHope this helps."
    assert model_code(answer) == "```python\nreset_environment()\n```"
    two = "```\na()\n```\ntext\n```\nb()\n```"
    assert model_code(two) == two


_VOCAB = [
    "reset_environment",
    "set_Gripper_Pos",
    "set_Goal_Cell",
    "generate_Bin",
    "place_Bin",
    "set_microwave_Pos",
    "set_gas_Knob_Pos",
    "do_simulation",
    "import",
    "numpy",
    "as",
    "np",
    "os",
    "(",
    ")",
    ",",
    "-",
    "+",
    ".",
    "=",
    "1",
    "0.5",
    "-0.88",
    "1e3",
    "'s'",
    "\n",
    " ",
    "#",
    "```",
    "```python",
    "[",
    "]",
    ":",
    "lambda",
    "for",
    "in",
    "x_pos",
    "__import__",
    "exec",
    "*",
    "**",
    "{",
    "}",
    "\\",
    "\t",
    "if",
    "else",
    "yield",
    "await",
    "async",
    "del",
    "global",
    "@",
    ";",
    "\x00",
    "\r",
]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(task=st.sampled_from(TASKS), text=st.text(max_size=300))
def test_random_text_raises_only_parse_errors(task: str, text: str) -> None:
    try:
        calls = parse_program(text, task)
    except ParseError:
        return
    assert all(c.name in APIS[task] for c in calls)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(task=st.sampled_from(TASKS), tokens=st.lists(st.sampled_from(_VOCAB), max_size=60))
def test_random_token_soup_raises_only_parse_errors(task: str, tokens: list[str]) -> None:
    try:
        calls = parse_program("".join(tokens), task)
    except ParseError:
        return
    assert all(c.name in APIS[task] and all(isinstance(a, float) for a in c.args) for c in calls)


_FINITE = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@st.composite
def _programs(draw: st.DrawFn) -> tuple[str, list[tuple[str, tuple[float, ...]]]]:
    task = draw(st.sampled_from(TASKS))
    fns = list(APIS[task].values())
    calls = []
    for fn in draw(st.lists(st.sampled_from(fns), min_size=1, max_size=12)):
        args = tuple(float(draw(st.integers(-20, 20))) if p.integer else draw(_FINITE) for p in fn.params)
        calls.append((fn.name, args))
    return task, calls


@settings(max_examples=200, deadline=None)
@given(prog=_programs())
def test_random_valid_programs_round_trip_and_translate_or_fail_cleanly(
    prog: tuple[str, list[tuple[str, tuple[float, ...]]]],
) -> None:
    task, calls = prog
    text = "\n".join(f"{name}({', '.join(repr(a) for a in args)})" for name, args in calls)
    parsed = parse_program(text, task)
    assert [(c.name, c.args) for c in parsed] == calls
    try:
        params = translate_program(task, text)
    except TranslationError:
        return
    assert len(params.goal) == 3
