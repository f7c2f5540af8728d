"""The two-stage L2R pipeline: instruction -> motion description -> program -> RewardParams.

    prompts = load_prompts(task)                    # versioned, hashed templates
    description = backend.describe(prompts, text)   # stage 1 (motion descriptor)
    program = backend.code(prompts, description)    # stage 2 (reward coder)
    calls = parse_program(program, task)            # ast only, never executed
    params = RewardParams(**interpret(...)).validated(layout)

Every backend, the offline ``rules`` one included, goes through the same parse and
validation; model answers are cached on disk so evaluations replay exactly.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

from lgr2_ros.language.api import interpret
from lgr2_ros.language.backends import Backend, make_backend
from lgr2_ros.language.cache import AnswerCache
from lgr2_ros.language.params import RewardParams
from lgr2_ros.language.parser import parse_program
from lgr2_ros.language.prompts import load_prompts
from lgr2_ros.world.tasks import language_spec as spec

if TYPE_CHECKING:
    from lgr2_ros.world.maze_layout import MazeLayout

_ONE_BLOCK = re.compile(r"```[A-Za-z0-9_+-]*[ \t]*\n.*?\n[ \t]*```", re.DOTALL)


def model_code(answer: str) -> str:
    """The program inside a chatty model answer: its one fenced block, else the whole answer.

    Models often wrap the block in a sentence; the prose around a single block is dropped
    (it is never parsed, let alone run). Anything else is parsed as is and must be code.
    """
    blocks = _ONE_BLOCK.findall(answer)
    return blocks[0] if len(blocks) == 1 else answer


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
    """RewardParams from a reward-coder program (a model answer obtained elsewhere, a file)."""
    task_spec = spec(task)
    prompts = load_prompts(task)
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
    else:
        description = be.describe(prompts, instruction)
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
    program = answer if be.name == "rules" else model_code(answer)
    return translate_program(
        task,
        program,
        instruction=instruction,
        description=description,
        backend=be.name,
        model=be.model,
        layout=layout,
    )
