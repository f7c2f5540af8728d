"""A user's mistake on any ``lgr2`` command: one line on stderr, a non-zero exit, no traceback;
every option of every command documented, with its default."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lgr2_ros.cli import COMMANDS, EXIT_BROKEN_PIPE, build_parser, main
from lgr2_ros.cli.bench import BENCHES, bench_parser
from lgr2_ros.rl.core.records import dumps

ROOT = Path(__file__).resolve().parent.parent
TRAIN = ["train", "--task", "reach", "--algo", "sac"]
LGR2 = [sys.executable, "-m", "lgr2_ros.cli"]
REACH = str(ROOT / "policies" / "reach" / "sac")
QUIET = ["--no-progress", "--no-tensorboard"]


def refusal(argv: list[str], capsys) -> tuple[int, str]:
    """Exit status and stderr of ``lgr2 ARGV`` run in-process (any exception but SystemExit fails)."""
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip() and "AdroitHand" not in ln]
    assert len(lines) == 1, err
    return code, lines[0]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    """A finished tiny training run (checkpoint, config.yaml, policy/)."""
    out = tmp_path_factory.mktemp("run")
    tiny = ["--set", "hidden=16", "--set", "layers=1", "--set", "warmup_steps=50", "--set", "eval_episodes=1"]
    argv = ["train", "--task", "reach", "--algo", "sac", "--steps", "100", "--out", str(out)]
    assert main([*argv, *tiny, *QUIET]) == 0
    return out


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (
            [*TRAIN, "--set", "demo_episode=1"],
            "lgr2 train: unknown config key 'demo_episode'; did you mean demo_episodes?",
        ),
        ([*TRAIN, "--set", "hidden=abc"], "'hidden' must be an integer"),
        ([*TRAIN, "--set", "eval_every_steps=0"], "must be at least 1"),
        (
            [*TRAIN, "--steps", "0"],
            "argument --steps: must be at least 1",
        ),
        (
            [*TRAIN, "--seed", "-1"],
            "argument --seed: must be at least 0",
        ),
        (["train", "--task", "reach", "--algo", "nope"], "unknown --algo 'nope'"),
        (["train", "--task", "reach"], "the following arguments are required: --algo"),
        (
            ["evaluate", "--policy", REACH, "--episodes", "0"],
            "argument --episodes: must be at least 1, got 0",
        ),
        (["evaluate", "--policy", REACH, "--episodes", "x"], "expected an integer, got 'x'"),
        (["evaluate", "--policy", REACH, "--reward-params", "/nowhere.json"], "cannot read reward params"),
        (["evaluate", "--policy", "/no/such/policy"], "/no/such/policy does not exist (no metadata.json"),
        (["demo", "--episodes", "0"], "argument --episodes: must be at least 1"),
        (["demo", "--size", "0", "0"], "argument --size: must be at least"),
        (["bench", "env", "--rounds", "0"], "lgr2 bench env: argument --rounds: must be at least 1"),
        (["bench", "sac", "--updates", "0"], "lgr2 bench sac: argument --updates: must be at least 1"),
        (["bench", "ros", "--seconds", "0"], "lgr2 bench ros: argument --seconds: must be at least 1"),
        (["bench", "nope"], "invalid choice: 'nope'"),
        (["bringup", "--task", "maze", "--evaluate", "-1"], "argument --evaluate: must be at least 0"),
        (["bringup", "--task", "maze", "--bag", "/tmp/b"], "--bag records the evaluate node's episodes"),
        (["bringup", "--task", "maze", "--policy", "/no/such/policy"], "/no/such/policy does not exist"),
        (
            ["bringup", "--task", "pick_place", "--policy", str(ROOT / "policies" / "maze" / "lgr2")],
            "policy was trained for task 'maze', not 'pick_place'",
        ),
        (["bag-report", "/no/such/bag"], "/no/such/bag"),
    ],
)
def test_a_mistake_is_one_line_and_a_usage_error(argv: list[str], expected: str, capsys) -> None:
    code, line = refusal(argv, capsys)
    assert code == 2, line
    assert line.startswith(f"lgr2 {argv[0]}") and expected in line, line


def test_a_run_folder_given_as_a_policy_names_its_policy(run_folder: Path, capsys) -> None:
    code, line = refusal(["evaluate", "--policy", str(run_folder)], capsys)
    assert code == 2
    assert line == f"lgr2 evaluate: {run_folder} is a training run; its policy is {run_folder / 'policy'}"
    code, line = refusal(["bringup", "--task", "maze", "--policy", str(run_folder)], capsys)
    assert code == 2 and "is a training run; its policy is" in line


def test_a_corrupt_checkpoint_or_config_is_named(run_folder: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    shutil.copytree(run_folder, out)
    argv = ["train", "--task", "reach", "--algo", "sac", "--steps", "200", "--out", str(out), *QUIET]
    checkpoint = out / "checkpoint.pt"
    for junk in (b"garbage\n", checkpoint.read_bytes()[:1000]):
        checkpoint.write_bytes(junk)
        code, line = refusal(argv, capsys)
        assert code == 2 and f"{checkpoint} is corrupt or not a checkpoint" in line, line
        assert "delete it to start the run again" in line
    (out / "config.yaml").write_text("hidden: [\n")
    code, line = refusal([*argv, "--config", str(out / "config.yaml")], capsys)
    assert code == 2 and f"{out / 'config.yaml'}: not a YAML file" in line, line
    (out / "config.yaml").write_text("hiden: 3\n")
    code, line = refusal([*argv, "--config", str(out / "config.yaml")], capsys)
    assert line.endswith("unknown config key 'hiden'; did you mean hidden?"), line


@pytest.mark.parametrize(
    "argv",
    [["evaluate", "--policy", REACH, "--episodes", "1"], ["train", "--help"], ["--help"]],
    ids=["evaluate", "train-help", "help"],
)
def test_a_closed_stdout_ends_the_command_quietly(argv: list[str]) -> None:
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first byte: like `| head -c 0`
    try:
        r = subprocess.run([*LGR2, *argv], stdout=write, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    finally:
        os.close(write)
    # argparse drops a help text it cannot write (exit 0); any other output exits 141
    assert r.returncode in ((0, EXIT_BROKEN_PIPE) if "--help" in argv else (EXIT_BROKEN_PIPE,)), r.stderr
    assert "Traceback" not in r.stderr and "BrokenPipe" not in r.stderr, r.stderr


def test_json_output_never_holds_nan() -> None:
    text = dumps({"rate": float("nan"), "inf": [np.float64("inf"), 1.5], "n": np.int64(3)})
    assert json.loads(text) == {"rate": None, "inf": [None, 1.5], "n": 3}
    assert "NaN" not in text and "Infinity" not in text


# -- help -----------------------------------------------------------------------------------------
def _parsers() -> list[tuple[str, argparse.ArgumentParser]]:
    out = [(name, build_parser(name)) for name in COMMANDS]
    out += [(f"bench {name}", bench_parser(name)) for name in BENCHES]
    return out


def test_every_option_of_every_command_has_help_and_shows_its_default() -> None:
    undocumented, no_default = {}, {}
    for name, parser in _parsers():
        formatter = parser._get_formatter()
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            flag = action.option_strings[0] if action.option_strings else action.dest
            if not (action.help or "").strip():
                undocumented.setdefault(name, set()).add(flag)
                continue
            default = action.default
            if default in (None, False, "", [], ()) or not action.option_strings:
                continue
            if "default" not in formatter._expand_help(action):
                no_default.setdefault(name, set()).add(flag)
    assert {n: f for n, f in undocumented.items() if f} == {}
    assert no_default == {}


def test_bringup_help_says_the_default_policy_is_the_scripted_expert() -> None:
    text = " ".join(build_parser("bringup").format_help().split())
    assert "'expert': the scripted expert (the default)" in text
    assert "--steps STEPS total environment steps, rounded up to whole episodes" in " ".join(
        build_parser("train").format_help().split()
    )
