"""``lgr2 bench NAME``: speed benchmarks, each printing one JSON object on stdout."""

from __future__ import annotations

import argparse
import importlib

# name -> module defining add_arguments(parser) and run(args) -> int
BENCHES: dict[str, str] = {
    "env": "lgr2_ros.envs.bench",
    "sac": "lgr2_ros.rl.bench",
    "translate": "lgr2_ros.language.bench",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bench", required=True, metavar="NAME")
    for name, module_name in BENCHES.items():
        module = importlib.import_module(module_name)
        module.add_arguments(sub.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0]))


def run(args: argparse.Namespace) -> int:
    return int(importlib.import_module(BENCHES[args.bench]).run(args) or 0)
