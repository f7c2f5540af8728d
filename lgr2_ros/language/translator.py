"""The two-stage L2R pipeline: instruction -> motion description -> program -> RewardParams.

    prompts = load_prompts(task)                    # versioned, hashed templates
    description = backend.describe(prompts, text)   # stage 1 (motion descriptor)
    program = backend.code(prompts, description)    # stage 2 (reward coder)
    calls = parse_program(program, task)            # ast only, never executed
    params = RewardParams(**interpret(...)).validated(layout)

Every backend, the offline ``rules`` one included, goes through the same parse and
validation; model answers are cached on disk so evaluations replay exactly. A description
line "Refuse: <why>" stops the translation with that reason (InstructionError); "Note: <what>"
lines (parts of the instruction that were read but not used) become ``RewardParams.warnings``.
A chat answer's prose around its one fenced block is dropped; code outside it is refused.
"""

from __future__ import annotations

import ast
import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from lgr2_ros.language.api import api, interpret
from lgr2_ros.language.backends import Backend, make_backend
from lgr2_ros.language.cache import AnswerCache
from lgr2_ros.language.errors import InstructionError, ParseError
from lgr2_ros.language.params import RewardParams
from lgr2_ros.language.parser import parse_program
from lgr2_ros.language.prompts import load_prompts
from lgr2_ros.world.tasks import language_spec as spec

if TYPE_CHECKING:
    from lgr2_ros.world.maze_layout import MazeLayout

_ONE_BLOCK = re.compile(r"```[A-Za-z0-9_+-]*[ \t]*\n.*?\n[ \t]*```", re.DOTALL)
_REFUSE = re.compile(r"^[ \t]*Refuse:[ \t]*(?P<text>\S.*?)[ \t]*$", re.MULTILINE)
_NOTE = re.compile(r"^[ \t]*Note:[ \t]*(?P<text>\S.*?)[ \t]*$", re.MULTILINE)
# Lines outside the fence that start like code: a call or subscript (no space before the
# bracket), an assignment, a definition, an import, a block statement.
_CODE_LINE = re.compile(
    r"^(?:[A-Za-z_][\w.]*(?:\(|\[)|[A-Za-z_][\w.]*\s*[-+*/]?=(?!=)"
    r"|(?:def|class)\s+\w+\s*[(:]|(?:for|while|if|elif|with)\b.*:$|(?:else|try|finally)\s*:"
    r"|import\s+[\w.]+(?:\s+as\s+\w+)?(?:\s*,\s*[\w.]+)*$|from\s+[\w.]+\s+import\b)"
)
_NAMED_CALL = re.compile(r"(?P<name>[A-Za-z_]\w*)\s*\([^()\n]*\)")
_STATEMENT = (ast.Call, ast.Lambda, ast.NamedExpr, ast.Await, ast.Yield, ast.YieldFrom)


def _looks_like_code(line: str, block: str = "") -> bool:
    """Whether a line outside the fence is code (refused) rather than prose (ignored).

    Only ``ast.parse`` looks at it (nothing runs): a line that parses as a statement other than
    a bare expression, or as an expression holding a call, is code; so is a line that starts
    like code, unless it starts with a call the block makes, named in a sentence (``block``:
    the fenced program without whitespace). A sentence that happens to parse ("Done", "not
    yet") is prose.
    """
    s = line.strip()
    if not s or s.startswith("#"):
        return False
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SyntaxWarning)
            tree = ast.parse(s)
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        if not _CODE_LINE.match(s):
            return False
        lead = _NAMED_CALL.match(s)
        return lead is None or re.sub(r"\s+", "", lead.group(0)) not in block
    if not all(isinstance(st, ast.Expr) for st in tree.body):
        return True
    return any(isinstance(node, _STATEMENT) for node in ast.walk(tree))


def model_code(answer: str, task: str | None = None) -> str:
    """The program inside a chatty model answer: its one fenced block, else the whole answer.

    Models often wrap the block in sentences ("Sure! Here is the program:" ... "This sets the
    goal."); the prose around a single block is dropped (it is never parsed, let alone run).
    A line outside the block that looks like code is refused with its line number: the whole
    program must be in the one block. With ``task``, prose may name calls of its API only as
    the block writes them ("set_Gripper_Pos(1.3, 0.8, 0.6) sets the goal"); any other call
    named outside the block is refused. With no fence, or more than one, the answer is returned
    as is and the parser accepts it only if all of it is code in at most one fence.
    """
    if answer.count("```") != 2:
        return answer
    m = _ONE_BLOCK.search(answer)
    if m is None:
        return answer
    before, after = answer[: m.start()], answer[m.end() :]
    if not before.strip() and not after.strip():
        return answer  # the fence alone: the parser reads it, line numbers unchanged
    names = set(api(task)) if task is not None else set()
    block = re.sub(r"\s+", "", m.group(0))
    last = answer.count("\n", 0, m.end()) + 1  # the line of the closing fence
    outside = [*enumerate(before.split("\n"), start=1), *enumerate(after.split("\n"), start=last)]
    for n, line in outside:
        if _looks_like_code(line, block):
            raise ParseError(
                f"code outside the code fence ({line.strip()[:60]!r}); put the whole program in one "
                "```python block",
                n,
            )
        for call in _NAMED_CALL.finditer(line):
            if call["name"] in names and re.sub(r"\s+", "", call.group(0)) not in block:
                raise ParseError(
                    f"the text outside the code fence names the call {call.group(0)!r}, which the "
                    "program in the fence does not make; put the whole program in one ```python block",
                    n,
                )
    return m.group(0)


def check_refusal(description: str) -> None:
    """Raise InstructionError when a motion description refuses the instruction ("Refuse: why")."""
    m = _REFUSE.search(description)
    if m is not None:
        raise InstructionError(f"the instruction was refused: {m['text']}")


def description_notes(description: str) -> list[str]:
    """The "Note:" lines of a motion description: parts of the instruction it did not use."""
    return [m["text"] for m in _NOTE.finditer(description)]


def translate_program(
    task: str,
    program: str,
    *,
    instruction: str = "",
    description: str = "",
    backend: str = "code",
    model: str = "",
    layout: MazeLayout | None = None,
) -> RewardParams:
    """RewardParams from a reward-coder program (a model answer obtained elsewhere, a file).

    Prose around a single fenced block is dropped (``model_code``); the "Note:" lines of the
    description become the ``warnings`` of the result.
    """
    task_spec = spec(task)
    prompts = load_prompts(task)
    program = model_code(program, task) if isinstance(program, str) else program
    calls = parse_program(program, task)
    fields = interpret(task, calls, (layout.width, layout.height) if layout is not None else None)
    params = RewardParams(
        task=task,
        tolerance=task_spec.tolerance,
        instruction=instruction,
        description=description,
        program=program,
        backend=backend,
        model=model,
        prompt_version=prompts.version,
        prompt_hash=prompts.sha256,
        warnings=description_notes(description),
        **fields,
    )
    return params.validated(layout)


def translate(
    task: str,
    instruction: str,
    backend: str | Backend = "rules",
    *,
    layout: MazeLayout | None = None,
    cache: AnswerCache | Path | str | None = None,
    use_cache: bool = True,
) -> RewardParams:
    """Translate an instruction with a backend (a name or an instance).

    Answers of model backends are read from / written to ``cache`` (default directory:
    $LGR2_CACHE_DIR or ~/.cache/lgr2/translations) unless ``use_cache`` is False; the
    deterministic ``rules`` backend is never cached.
    """
    spec(task)
    be = make_backend(backend) if isinstance(backend, str) else backend
    prompts = load_prompts(task)
    store = None
    if use_cache and be.name != "rules":
        store = cache if isinstance(cache, AnswerCache) else AnswerCache(cache)
    key = AnswerCache.key(be.name, be.model, prompts.sha256, task, instruction) if store else ""
    hit = store.get(key) if store else None
    if hit is not None:
        description, answer = hit
        check_refusal(description)
    else:
        description = be.describe(prompts, instruction)
        check_refusal(description)
        answer = be.code(prompts, description)
        if store:
            meta = {
                "backend": be.name,
                "model": be.model,
                "prompt_hash": prompts.sha256,
                "task": task,
                "instruction": instruction,
            }
            store.put(key, description, answer, meta)
    return translate_program(
        task,
        answer,
        instruction=instruction,
        description=description,
        backend=be.name,
        model=be.model,
        layout=layout,
    )
