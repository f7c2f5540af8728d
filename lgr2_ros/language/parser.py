"""The safe reward-coder parser: text -> list of whitelisted calls with numeric arguments.

The text is only ever handed to ``ast.parse`` (which builds a tree and runs nothing) after
cheap size and nesting checks, and the tree is then walked against the task's API. Accepted:
an optional ``import numpy as np``, top-level calls of the task's functions with int/float
literal arguments (optionally signed, optionally as keywords named as in the API), comments,
blank lines and one code fence around the whole program. Everything else raises
``ParseError`` naming the line and what was wrong.
"""

from __future__ import annotations

import ast
import math
import re
import warnings

from lgr2_ros.language.api import Call, Function, api, describe_api
from lgr2_ros.language.errors import ParseError

MAX_CHARS = 4000
MAX_LINES = 200
MAX_CALLS = 100
MAX_NESTING = 8

_FENCE = re.compile(r"^\s*```[A-Za-z0-9_+-]*\s*$")
_DANGEROUS = {
    "exec",
    "eval",
    "compile",
    "open",
    "__import__",
    "getattr",
    "setattr",
    "globals",
    "locals",
    "input",
}


def strip_fence(text: str) -> tuple[str, int]:
    """Remove one code fence around the program; returns (code, line offset of the code).

    Lines outside the fence must be blank: a fence is packaging, not a licence for prose.
    """
    lines = text.split("\n")
    fences = [i for i, line in enumerate(lines) if _FENCE.match(line)]
    if not fences:
        return text, 0
    if len(fences) != 2:
        raise ParseError(
            f"expected one code fence (an opening and a closing ```), found {len(fences)} fence lines",
            fences[-1] + 1,
        )
    start, end = fences
    for i, line in enumerate(lines):
        if (i < start or i > end) and line.strip():
            raise ParseError("text outside the code fence", i + 1)
    return "\n".join(lines[start + 1 : end]), start + 1


def _check_size(code: str, offset: int) -> None:
    if len(code) > MAX_CHARS:
        raise ParseError(f"program is {len(code)} characters, over the limit of {MAX_CHARS}")
    lines = code.split("\n")
    if len(lines) > MAX_LINES:
        raise ParseError(f"program has {len(lines)} lines, over the limit of {MAX_LINES}")
    if "\x00" in code:
        raise ParseError("program contains a NUL byte", offset + code[: code.index("\x00")].count("\n") + 1)
    # Bracket depth bounds the tree depth ast.parse would build (and recurse on) for us.
    depth = 0
    for n, line in enumerate(lines, start=offset + 1):
        for ch in line:
            if ch in "([{":
                depth += 1
                if depth > MAX_NESTING:
                    raise ParseError(f"brackets nested deeper than {MAX_NESTING}", n)
            elif ch in ")]}":
                depth -= 1


def _what(node: ast.AST) -> str:
    """A short human name for a node that is not allowed where it stands."""
    if isinstance(node, ast.Constant):
        return f"a {type(node.value).__name__} literal {node.value!r}"[:80]
    if isinstance(node, ast.Name):
        return f"a name {node.id!r}"
    if isinstance(node, ast.Attribute):
        return f"attribute access '{ast.unparse(node)}'"[:80]
    return {
        ast.For: "a 'for' loop",
        ast.While: "a 'while' loop",
        ast.If: "an 'if' statement",
        ast.With: "a 'with' block",
        ast.FunctionDef: "a function definition",
        ast.AsyncFunctionDef: "a function definition",
        ast.ClassDef: "a class definition",
        ast.Lambda: "a lambda",
        ast.ListComp: "a comprehension",
        ast.SetComp: "a comprehension",
        ast.DictComp: "a comprehension",
        ast.GeneratorExp: "a generator expression",
        ast.Assign: "an assignment",
        ast.AugAssign: "an assignment",
        ast.AnnAssign: "an assignment",
        ast.NamedExpr: "an assignment expression",
        ast.ImportFrom: "a 'from ... import'",
        ast.Try: "a 'try' block",
        ast.Delete: "a 'del' statement",
        ast.Return: "a 'return'",
        ast.Raise: "a 'raise'",
        ast.Global: "a 'global' statement",
        ast.BinOp: "an arithmetic expression",
        ast.Call: "a nested call",
        ast.Subscript: "a subscript",
        ast.List: "a list",
        ast.Tuple: "a tuple",
        ast.Dict: "a dict",
        ast.Set: "a set",
        ast.Starred: "a starred argument",
        ast.JoinedStr: "an f-string",
        ast.Compare: "a comparison",
        ast.BoolOp: "a boolean expression",
        ast.IfExp: "a conditional expression",
        ast.Await: "an await",
    }.get(type(node), f"a {type(node).__name__} node")


def _number(node: ast.expr, fn: Function, index: int, line: int) -> float:
    """The value of a numeric literal argument (int/float, optionally with unary + or -)."""
    param = fn.params[index]
    sign = 1.0
    inner = node
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        sign = -1.0 if isinstance(node.op, ast.USub) else 1.0
        inner = node.operand
    where = f"argument {index + 1} ({param.name}) of {fn.name}"
    if not (isinstance(inner, ast.Constant) and type(inner.value) in (int, float)):
        raise ParseError(f"{where} must be a number, got {_what(inner)}", line)
    if isinstance(inner.value, int) and abs(inner.value) > 10**9:
        raise ParseError(f"{where} is out of range", line)
    value = sign * float(inner.value)
    if not math.isfinite(value):
        raise ParseError(f"{where} is not a finite number", line)
    if param.integer and value != int(value):
        raise ParseError(f"{where} must be an integer, got {value:g}", line)
    return value


def _call(node: ast.Call, functions: dict[str, Function], task: str, line: int) -> Call:
    if isinstance(node.func, ast.Attribute):
        raise ParseError(
            f"{_what(node.func)} is not allowed; call only the {task} API: {describe_api(task)}", line
        )
    if not isinstance(node.func, ast.Name):
        raise ParseError(f"the called thing is {_what(node.func)}; only plain names may be called", line)
    name = node.func.id
    if name in _DANGEROUS or name.startswith("__"):
        raise ParseError(f"calling {name!r} is not allowed", line)
    fn = functions.get(name)
    if fn is None:
        raise ParseError(f"unknown function {name!r}; the {task} API is: {describe_api(task)}", line)
    names = [p.name for p in fn.params]
    slots: list[ast.expr | None] = [None] * len(names)
    if any(isinstance(a, ast.Starred) for a in node.args) or any(k.arg is None for k in node.keywords):
        raise ParseError(f"*args / **kwargs are not allowed in a call of {name}", line)
    if len(node.args) + len(node.keywords) != len(names) or len(node.args) > len(names):
        got = len(node.args) + len(node.keywords)
        raise ParseError(f"{fn.signature} takes {len(names)} argument(s), got {got}", line)
    for i, a in enumerate(node.args):
        slots[i] = a
    for k in node.keywords:
        if k.arg not in names:
            raise ParseError(f"{name} has no parameter {k.arg!r}; it is {fn.signature}", line)
        i = names.index(k.arg)
        if slots[i] is not None:
            raise ParseError(f"{name} got parameter {k.arg!r} twice", line)
        slots[i] = k.value
    args = tuple(_number(a, fn, i, line) for i, a in enumerate(slots) if a is not None)
    return Call(name, args, line)


def _statement(stmt: ast.stmt, functions: dict[str, Function], task: str, offset: int) -> Call | None:
    line = stmt.lineno + offset
    if isinstance(stmt, ast.Import):
        if [(a.name, a.asname) for a in stmt.names] == [("numpy", "np")]:
            return None
        mods = ", ".join(a.name for a in stmt.names)
        raise ParseError(
            f"import of {mods} is not allowed; the only import accepted is 'import numpy as np'", line
        )
    if isinstance(stmt, ast.Expr):
        if isinstance(stmt.value, ast.Call):
            return _call(stmt.value, functions, task, line)
        if isinstance(stmt.value, ast.Constant) and isinstance(stmt.value.value, str):
            raise ParseError("a bare string is not allowed (write comments with #)", line)
        raise ParseError(f"{_what(stmt.value)} is not a call; only calls of the {task} API are allowed", line)
    if isinstance(stmt, ast.Pass):
        raise ParseError("'pass' is not allowed; only calls of the task API", line)
    raise ParseError(
        f"{_what(stmt)} is not allowed; only calls of the {task} API: {describe_api(task)}", line
    )


def parse_program(text: str, task: str) -> list[Call]:
    """Parse a reward-coder program for ``task`` without executing any of it."""
    functions = api(task)
    if not isinstance(text, str):
        raise ParseError(f"program must be text, got {type(text).__name__}")
    code, offset = strip_fence(text)
    _check_size(code, offset)
    try:
        with warnings.catch_warnings():
            # A model's typo ("1.x") must not print interpreter warnings; it fails below or parses.
            warnings.simplefilter("ignore", SyntaxWarning)
            tree = ast.parse(code, mode="exec")
    except SyntaxError as e:
        raise ParseError(f"syntax error: {e.msg}", (e.lineno or 1) + offset) from None
    except (ValueError, RecursionError, MemoryError) as e:
        raise ParseError(f"cannot parse the program: {type(e).__name__}") from None
    calls = [c for s in tree.body if (c := _statement(s, functions, task, offset)) is not None]
    if len(calls) > MAX_CALLS:
        raise ParseError(
            f"program has {len(calls)} calls, over the limit of {MAX_CALLS}", calls[MAX_CALLS].line
        )
    if not calls:
        raise ParseError(f"the program calls nothing; the {task} API is: {describe_api(task)}")
    return calls
