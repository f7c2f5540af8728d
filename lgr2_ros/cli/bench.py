"""``lgr2 bench NAME [ARGS]``: speed benchmarks, each printing one JSON object on stdout.

Only the chosen benchmark's module is imported (the env bench does not load torch).
"""

from __future__ import annotations

import argparse
import importlib

from lgr2_ros.cli import Parser

# name -> module defining add_arguments(parser) and run(args) -> int
BENCHES: dict[str, str] = {
    "env": "lgr2_ros.envs.bench",
    "sac": "lgr2_ros.rl.training.bench",
    "translate": "lgr2_ros.language.bench",
    "ros": "lgr2_ros.nodes.bench",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", choices=list(BENCHES), help="which benchmark")
    parser.add_argument("args", nargs=argparse.REMAINDER, help="the benchmark's own options (NAME --help)")


def bench_parser(name: str, module=None) -> argparse.ArgumentParser:
    """The parser of ``lgr2 bench NAME`` (imports the benchmark's module unless given)."""
    module = module or importlib.import_module(BENCHES[name])
    parser = Parser(prog=f"lgr2 bench {name}", description=module.__doc__)
    module.add_arguments(parser)
    return parser


def run(args: argparse.Namespace) -> int:
    module = importlib.import_module(BENCHES[args.name])
    return int(module.run(bench_parser(args.name, module).parse_args(args.args)) or 0)
