"""The `lgr2` command as a user runs it: demo writes PNGs and success lines, bench prints JSON."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2

LGR2 = [sys.executable, "-m", "lgr2_ros.cli"]


def test_help_lists_the_commands() -> None:
    out = subprocess.run([*LGR2, "--help"], capture_output=True, text=True, check=True).stdout
    for name in ("demo", "bench", "translate", "train", "evaluate", "plot"):
        assert name in out


def test_unknown_command_exits_2() -> None:
    r = subprocess.run([*LGR2, "frobnicate"], capture_output=True, text=True)
    assert r.returncode == 2 and "unknown command 'frobnicate'" in r.stderr


def test_demo_writes_one_png_per_task_and_prints_success(tmp_path) -> None:
    r = subprocess.run(
        [
            *LGR2,
            "demo",
            "--tasks",
            "pick_place",
            "maze",
            "--episodes",
            "2",
            "--size",
            "96",
            "72",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    lines = [json.loads(x) for x in r.stdout.splitlines() if x.startswith("{")]
    assert [x["task"] for x in lines] == ["pick_place", "maze"]
    for x in lines:
        assert x["expert_success_rate"] == 1.0
        img = cv2.imread(x["png"])
        assert img is not None and img.shape[0] == 72 and img.shape[1] == 4 * 96 and img.std() > 10


def test_bench_env_prints_one_json_object_with_the_reference() -> None:
    r = subprocess.run(
        [*LGR2, "bench", "env", "--tasks", "maze", "pick_place", "--steps", "100", "--rounds", "1"],
        capture_output=True,
        text=True,
        check=True,
    )
    out = json.loads(r.stdout)
    assert set(out["tasks"]) == {"maze", "pick_place"}
    assert out["tasks"]["maze"]["steps_per_s"] > 0
    assert out["reference"]["FetchPickAndPlace-v4"]["steps_per_s"] > 0
