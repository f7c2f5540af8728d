"""The ``lgr2`` command: one entry point, one module per subcommand.

Each subcommand module defines ``add_arguments(parser)`` and ``run(args) -> int``. Only
the chosen module is imported, so ``lgr2 translate`` does not pay for importing torch
or MuJoCo.

A user's mistake ends in one line on stderr and a non-zero exit, never a traceback: a bad
option is a usage error (exit 2, from the parser); a subcommand refuses a bad value or file
with ``SystemExit("lgr2 NAME: why")``, which ``main`` prints and turns into exit 2; a path
that cannot be read is named with the reason. A reader that closes stdout early (``| head``)
ends the command quietly, Ctrl-C with exit 130. Every ``--help`` shows the defaults.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Any

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("lgr2_ros.cli.demo", "run every task with its scripted expert; one PNG per task"),
    "bench": ("lgr2_ros.cli.bench", "speed benchmarks (env, sac, ...); prints one JSON object"),
    "translate": ("lgr2_ros.cli.translate", "instruction or reward-coder program -> RewardParams JSON"),
    "train": ("lgr2_ros.cli.train", "train a policy (SAC+HER, L2R, LGR2 and baselines)"),
    "evaluate": ("lgr2_ros.cli.evaluate", "evaluate an exported policy; prints a JSON line"),
    "plot": ("lgr2_ros.cli.plot", "success-rate curves of training runs to PNG"),
    "bringup": ("lgr2_ros.cli.bringup", "start the ROS graph as processes; --evaluate N runs episodes"),
    "bag-report": ("lgr2_ros.bagio.report", "summary + top-view PNG recomputed from an evaluation bag"),
    "sweep": ("lgr2_ros.cli.sweep", "tasks x algorithms x seeds as Ray tasks, resumable; one JSON summary"),
    "report": ("lgr2_ros.cli.report", "one self-contained HTML page: IQM [95% CI], profiles, videos"),
}

# exit status of a command whose reader closed stdout early (128 + SIGPIPE, as a shell reports it)
EXIT_BROKEN_PIPE = 141


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's default after its help, unless the help already says it (or there is
    none: an unset option, an on/off flag)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text.lower()
            or default in (None, "", [], ())
            or default is argparse.SUPPRESS
            or isinstance(default, bool)
            or not (action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE))
        ):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, list | tuple) else str(default)
        return f"{text} (default: {shown.replace('%', '%%')})"


class Parser(argparse.ArgumentParser):
    """An argument parser that reports a usage error in one line (exit 2)."""

    def __init__(self, *args: Any, **kw: Any) -> None:
        kw.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kw)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def build_parser(name: str, module: Any | None = None) -> argparse.ArgumentParser:
    """The parser of ``lgr2 NAME`` (imports the subcommand's module unless given)."""
    module_name, help_text = COMMANDS[name]
    module = module or importlib.import_module(module_name)
    parser = Parser(prog=f"lgr2 {name}", description=help_text)
    module.add_arguments(parser)
    return parser


def _usage() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = ["usage: lgr2 COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {n.ljust(width)}  {h}" for n, (_, h) in COMMANDS.items()]
    lines += ["", "'lgr2 COMMAND --help' describes a command."]
    return "\n".join(lines)


def _run(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"lgr2: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    args = build_parser(name, module).parse_args(rest)
    return int(module.run(args) or 0)


def _os_message(e: OSError) -> str:
    if e.filename is not None and e.strerror:
        return f"{e.filename}: {e.strerror}"
    return str(e)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    prog = f"lgr2 {argv[0]}" if argv and argv[0] in COMMANDS else "lgr2"
    try:
        code = _run(argv)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except SystemExit as e:
        if isinstance(e.code, str):  # a refusal with its reason: say it, exit as a usage error
            print(e.code, file=sys.stderr)
            e.code = 2
        raise
    except OSError as e:  # a path that cannot be read or written: the path and why
        print(f"{prog}: {_os_message(e)}", file=sys.stderr)
        return 2 if isinstance(e, FileNotFoundError | IsADirectoryError | NotADirectoryError) else 1


def _quiet_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no real file descriptor (captured output)
        pass
