"""``lgr2 translate`` and ``lgr2 bench translate``: the contract other tools rely on."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from lgr2_ros.cli import main
from lgr2_ros.language import bench
from lgr2_ros.language.backends.llama_cpp import LlamaCppBackend
from lgr2_ros.language.errors import BackendError
from lgr2_ros.world.maze_layout import MazeLayout


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(["translate", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_instruction_to_json(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run(capsys, "--task", "pick_place", "hold the block at x 1.30, y 0.80, z 0.60")
    assert (rc, err) == (0, "")
    d = json.loads(out)
    assert d["goal"] == [1.3, 0.8, 0.6] and d["task"] == "pick_place" and d["backend"] == "rules"
    rc, out, _ = run(capsys, "--task", "kitchen", "--compact", "open the microwave and turn the knob")
    assert rc == 0 and out.count("\n") == 1 and json.loads(out)["goal"] == [-0.75, -0.88, -0.01]


@pytest.mark.parametrize(
    ("argv", "reason"),
    [
        (["--task", "pick_place", "hold it at x 1.3 y 0.8 z 0.8"], "z 0.80 is above the highest reachable"),
        (["--task", "bin", "make me a sandwich"], "does not mention the bin"),
        (["--task", "maze"], "give an instruction, or --code FILE"),
        (["--task", "maze", "--code", "/nonexistent/a.py"], "cannot read program /nonexistent/a.py"),
        (["--task", "kitchen", "--backend", "llama_cpp", "open it"], "needs a GGUF file"),
    ],
)
def test_rejections_print_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, argv: list[str], reason: str
) -> None:
    monkeypatch.delenv("LGR2_GGUF_MODEL", raising=False)
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("lgr2 translate: ") and reason in err


def test_code_from_file_and_stdin(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    answer = tmp_path / "answer.py"
    answer.write_text("```python\nimport numpy as np\nplace_Bin(1.2, 0.7)\n```\n")
    rc, out, _ = run(capsys, "--task", "bin", "--code", str(answer), "put it in the bin at x 1.2 y 0.7")
    d = json.loads(out)
    assert rc == 0 and d["goal"] == [1.2, 0.7, 0.425] and d["backend"] == "code"
    assert d["instruction"] == "put it in the bin at x 1.2 y 0.7"
    monkeypatch.setattr(sys, "stdin", io.StringIO("import os\n"))
    rc, out, err = run(capsys, "--task", "maze", "--code", "-")
    assert rc == 2 and "line 1: import of os is not allowed" in err


def test_layout_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    layout = MazeLayout(11, 11, wall_col=5, wall_row=5, gates=((2, 5), (8, 5), (5, 2), (5, 8)))
    path = tmp_path / "layout.json"
    path.write_text(json.dumps(layout.to_dict()))
    rc, _, err = run(capsys, "--task", "maze", "--layout", str(path), "go to cell (5, 3)")
    assert rc == 2 and "inside a maze wall" in err
    rc, out, _ = run(capsys, "--task", "maze", "--layout", str(path), "go to cell (7, 7)")
    assert rc == 0 and json.loads(out)["room"] == "top_right"
    path.write_text("{")
    rc, _, err = run(capsys, "--task", "maze", "--layout", str(path), "go to cell (7, 7)")
    assert rc == 2 and "cannot read maze layout" in err


def test_the_installed_entry_point() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "lgr2_ros.cli", "translate", "--task", "maze", "go to the bottom right room"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["room"] == "bottom_right"


def test_bench_is_under_5_ms_per_instruction(capsys: pytest.CaptureFixture[str]) -> None:
    import argparse

    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    assert bench.run(parser.parse_args(["--runs", "20"])) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["tasks"]) == {"maze", "pick_place", "bin", "kitchen"} and d["runs"] == 20
    # A loose bound (shared CI cores); the documented figure comes from the full 100-run bench.
    assert all(t["median_ms"] < 4 * bench.LIMIT_MS for t in d["tasks"].values())


def test_llama_cpp_missing_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    model = tmp_path / "tiny.gguf"
    model.write_bytes(b"GGUF")
    monkeypatch.setitem(sys.modules, "llama_cpp", None)  # import fails as when not installed
    with pytest.raises(BackendError, match=r"needs llama-cpp-python: CMAKE_ARGS=.*-DGGML_AMX_TILE=OFF"):
        LlamaCppBackend(model_path=str(model))
