"""``lgr2 translate``: an instruction (or a reward-coder program) -> RewardParams JSON on stdout.

    lgr2 translate --task pick_place "pick up the block and hold it at x 1.30, y 0.80, z 0.60"
    lgr2 translate --task kitchen --backend openai --model qwen2.5:0.5b "open the microwave"
    lgr2 translate --task bin --code answer.py          # a model answer obtained elsewhere
    echo 'set_Goal_Cell(0, 10)' | lgr2 translate --task maze --code -
    lgr2 translate --task maze --dump-layout 2000000 > layout.json   # the maze of that episode seed
    lgr2 translate --task maze --layout layout.json "go to the top right room through the gates"

Exit 0 with the JSON on stdout, and each of its ``warnings`` (a part of the instruction that
was read but not used, e.g. the z of the bin) as a line "lgr2 translate: warning: ..." on
stderr; a rejected instruction or program prints one line on stderr and exits 2. API keys are
read from the environment only (never the command line).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from lgr2_ros.language.backends import BACKENDS
from lgr2_ros.language.errors import TranslationError
from lgr2_ros.world.tasks import LANGUAGE_TASKS as TASKS

if TYPE_CHECKING:
    from lgr2_ros.world.maze_layout import MazeLayout


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("instruction", nargs="?", help="the instruction (with --code: kept as provenance)")
    parser.add_argument("--task", required=True, choices=TASKS, help="the task the instruction is for")
    parser.add_argument("--backend", default="rules", choices=BACKENDS, help="default: rules (offline)")
    parser.add_argument("--code", metavar="FILE", help="parse a reward-coder program from FILE ('-' = stdin)")
    parser.add_argument(
        "--layout",
        metavar="FILE",
        help="maze: a layout JSON to check the goal against ({width, height, wall_col, wall_row, gates}; "
        "--dump-layout writes one)",
    )
    parser.add_argument(
        "--dump-layout",
        metavar="SEED",
        type=int,
        help="maze: print the layout JSON of the maze that reset(seed=SEED) builds, and exit",
    )
    parser.add_argument("--model", help="openai: model name (else LGR2_OPENAI_MODEL)")
    parser.add_argument("--base-url", help="openai: endpoint base URL (else LGR2_OPENAI_BASE_URL)")
    parser.add_argument("--temperature", type=float, help="openai: sampling temperature (default 0)")
    parser.add_argument("--timeout", type=float, help="openai: seconds per request (default 60)")
    parser.add_argument("--model-path", help="llama_cpp: GGUF model file (else LGR2_GGUF_MODEL)")
    parser.add_argument("--cache-dir", help="model answer cache (default $LGR2_CACHE_DIR or ~/.cache/lgr2)")
    parser.add_argument("--no-cache", action="store_true", help="always ask the model, store nothing")
    parser.add_argument("--compact", action="store_true", help="print the JSON on one line")


def _layout(path: str | None) -> MazeLayout | None:
    if path is None:
        return None
    from lgr2_ros.world.maze_layout import MazeLayout

    try:
        return MazeLayout.from_dict(json.loads(Path(path).read_text()))
    except (OSError, ValueError) as e:
        raise TranslationError(f"cannot read maze layout {path}: {e}") from None


def _dump_layout(task: str, seed: int) -> str:
    """The layout of the maze an episode with this seed runs in (the environment draws it)."""
    if task != "maze":
        raise TranslationError(f"--dump-layout is for the maze; task {task!r} has no layout")
    import lgr2_ros.envs as lgr2_envs

    env = lgr2_envs.make("maze")
    try:
        env.reset(seed=seed)
        return json.dumps(env.unwrapped.layout.to_dict())
    finally:
        env.close()


def _backend_options(args: argparse.Namespace) -> dict[str, object]:
    if args.backend == "openai":
        keys = {
            "model": args.model,
            "base_url": args.base_url,
            "temperature": args.temperature,
            "timeout": args.timeout,
        }
    elif args.backend == "llama_cpp":
        keys = {"model_path": args.model_path}
    else:
        keys = {}
    return {k: v for k, v in keys.items() if v is not None}


def _translate(args: argparse.Namespace) -> tuple[str, list[str]]:
    from lgr2_ros.language.backends import make_backend
    from lgr2_ros.language.translator import translate, translate_program

    layout = _layout(args.layout)
    if args.code is not None:
        try:
            program = sys.stdin.read() if args.code == "-" else Path(args.code).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise TranslationError(f"cannot read program {args.code}: {e}") from None
        params = translate_program(args.task, program, instruction=args.instruction or "", layout=layout)
    else:
        if not args.instruction:
            raise TranslationError("give an instruction, or --code FILE")
        backend = make_backend(args.backend, **_backend_options(args))
        params = translate(
            args.task,
            args.instruction,
            backend,
            layout=layout,
            cache=args.cache_dir,
            use_cache=not args.no_cache,
        )
    return params.to_json(indent=None if args.compact else 2), list(params.warnings)


def run(args: argparse.Namespace) -> int:
    try:
        if args.dump_layout is not None:
            print(_dump_layout(args.task, args.dump_layout))
            return 0
        out, warnings = _translate(args)
    except TranslationError as e:
        print(f"lgr2 translate: {e}", file=sys.stderr)
        return 2
    for w in warnings:
        print(f"lgr2 translate: warning: {w}", file=sys.stderr)
    print(out)
    return 0
