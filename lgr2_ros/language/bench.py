"""translate: median latency of the rules backend per instruction, per task (JSON on stdout).

Each task cycles through a few typical instructions; every run is a full translation
(both stages, parse, interpret, validate), timed with perf_counter after one warm-up run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from lgr2_ros.language.translator import translate

INSTRUCTIONS: dict[str, tuple[str, ...]] = {
    "maze": ("go to the bottom right room", "reach cell (2, 8)", "move the gripper to x 1.40 y 0.90"),
    "pick_place": (
        "pick up the block and hold it at x 1.30, y 0.80, z 0.60",
        "move the cube to (130, 80, 55) cm",
        "lift the object to a height of 0.5 m at x=1.25 y=0.70",
    ),
    "bin": ("put the block in the bin", "drop the cube into the bin at x 1.20 y 0.70"),
    "kitchen": (
        "open the microwave and turn the knob",
        "open the microwave to -0.75 and turn the gas knob to (-0.88, -0.01)",
    ),
}
LIMIT_MS = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=100, help="translations per task (default 100)")


def measure(runs: int = 100) -> dict[str, object]:
    tasks: dict[str, dict[str, float]] = {}
    for task, texts in INSTRUCTIONS.items():
        translate(task, texts[0])
        times = []
        for i in range(runs):
            t0 = time.perf_counter()
            translate(task, texts[i % len(texts)])
            times.append((time.perf_counter() - t0) * 1e3)
        times.sort()
        tasks[task] = {
            "median_ms": round(statistics.median(times), 4),
            "p90_ms": round(times[int(0.9 * (len(times) - 1))], 4),
        }
    return {"backend": "rules", "runs": runs, "limit_ms": LIMIT_MS, "tasks": tasks}


def run(args: argparse.Namespace) -> int:
    print(json.dumps(measure(args.runs)))
    return 0
