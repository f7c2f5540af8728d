"""The ``lgr2`` command: one entry point, one module per subcommand.

Each subcommand module defines ``add_arguments(parser)`` and ``run(args) -> int``. Only
the chosen module is imported, so ``lgr2 translate`` does not pay for importing torch
or MuJoCo.
"""

from __future__ import annotations

import argparse
import importlib
import sys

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
}


def _usage() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = ["usage: lgr2 COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {n.ljust(width)}  {h}" for n, (_, h) in COMMANDS.items()]
    lines += ["", "'lgr2 COMMAND --help' describes a command."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"lgr2: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module_name, help_text = COMMANDS[name]
    module = importlib.import_module(module_name)
    parser = argparse.ArgumentParser(prog=f"lgr2 {name}", description=help_text)
    module.add_arguments(parser)
    args = parser.parse_args(rest)
    return int(module.run(args) or 0)
