"""``lgr2 bench NAME [ARGS]``: speed benchmarks, each printing one JSON object on stdout.

Only the chosen benchmark's module is imported (the env bench does not load torch).
"""

from __future__ import annotations

import argparse
import importlib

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


def run(args: argparse.Namespace) -> int:
    module = importlib.import_module(BENCHES[args.name])
    parser = argparse.ArgumentParser(prog=f"lgr2 bench {args.name}", description=module.__doc__)
    module.add_arguments(parser)
    return int(module.run(parser.parse_args(args.args)) or 0)
