"""``lgr2 sweep``: runs as Ray tasks, resume after a killed worker, a second node, skip when done.

Ray is a requirement (requirements.txt): without it this module fails to import, it is not
skipped. Every Ray instance here is this module's own, with its own token and temporary folder:
the local clusters are shut down by whoever started them (``ray.shutdown`` in the driver), the
two ``ray start --block`` nodes by SIGTERM to their own pids (``ray stop`` would stop every Ray
process of the machine, other users' too); after each, ``ps`` must show none of their processes.
"""

from __future__ import annotations

import csv
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import ray

from lgr2_ros.cli import main as lgr2_main
from lgr2_ros.rl.training.sweep import (
    KILL_MARKER,
    MANIFEST,
    evaluated_steps,
    grid,
    load_grid,
    method_dir,
    run_sweep,
)

ROOT = Path(__file__).resolve().parent.parent
RAY = Path(sys.executable).with_name("ray")
TINY = {
    "hidden": 16,
    "layers": 2,
    "batch_size": 32,
    "buffer_size": 10_000,
    "warmup_steps": 100,
    "eval_every_steps": 100,
    "eval_episodes": 2,
    "checkpoint_every_steps": 100,
    "episodes_per_cycle": 1,
}
SET = [a for k, v in TINY.items() for a in ("--set", f"{k}={v}")]
STEPS = 300
# the columns that must match a run never interrupted (steps_per_s is wall-clock)
SAME = ("step", "episodes", "updates", "eval/success_rate", "eval/final_distance")


@pytest.fixture(scope="module", autouse=True)
def ray_env(tmp_path_factory):
    """This module's Ray token (never ~/.ray) and no usage reporting. Subprocesses get
    RAY_AUTH_MODE=token (``sub_env``); in this process Ray itself turns token mode on at
    ``ray.init`` (set before, the variable would disagree with the config Ray read at import)."""
    token = tmp_path_factory.mktemp("ray_token") / "token"
    token.write_text(secrets.token_hex(32))
    env = {"RAY_AUTH_TOKEN_PATH": str(token), "RAY_USAGE_STATS_ENABLED": "0"}
    before = {k: os.environ.get(k) for k in [*env, "RAY_AUTH_MODE"]}
    os.environ.update(env)
    yield
    assert not ray.is_initialized()
    for k, v in before.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def sub_env() -> dict[str, str]:
    return {**os.environ, "RAY_AUTH_MODE": "token"}


def sweep_cli(*args: str, timeout: float = 120) -> tuple[subprocess.CompletedProcess, dict, float]:
    t = time.perf_counter()
    p = subprocess.run(
        [sys.executable, "-m", "lgr2_ros.cli", "sweep", *args, "--no-progress"],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env=sub_env(),
    )
    seconds = time.perf_counter() - t
    lines = p.stdout.strip().splitlines()
    assert lines, f"no summary; rc {p.returncode}\n{p.stderr}"
    return p, json.loads(lines[-1]), seconds


def ray_processes(address: str) -> list[str]:
    """Processes of the Ray instance at ``address`` (its GCS port is on every one's command line)."""
    port = address.rsplit(":", 1)[1]
    ps = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True, check=True).stdout
    mine = re.compile(rf"[:=]{port}\b")
    return [ln for ln in ps.splitlines()[1:] if mine.search(ln) and "ps -eo" not in ln]


def assert_gone(address: str, within: float = 20) -> None:
    deadline = time.monotonic() + within
    while (left := ray_processes(address)) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert left == [], left


def rows(run: Path) -> list[dict]:
    with (run / "metrics.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def assert_complete(run: Path, steps: int = STEPS) -> None:
    """Trained to the end, exported, and one metrics row per evaluation with no step twice."""
    table = rows(run)
    seen = [int(r["step"]) for r in table]
    assert seen == sorted(set(seen)), seen
    assert seen[-1] >= steps
    meta = json.loads((run / "policy" / "metadata.json").read_text())
    assert meta["training_steps"] == seen[-1]


@pytest.fixture(scope="module")
def first_sweep(tmp_path_factory):
    """2 algorithms x 2 seeds on easy_maze, through the CLI, on a local cluster of 2 CPUs it starts."""
    out = tmp_path_factory.mktemp("sweep")
    args = ["--tasks", "easy_maze", "--algos", "sac", "lgr2", "--seeds", "0", "1", "--steps", str(STEPS)]
    args += [*SET, "--num-cpus", "2", "--out", str(out)]
    p, summary, seconds = sweep_cli(*args)
    assert p.returncode == 0, p.stderr
    manifest = json.loads((out / MANIFEST).read_text())
    assert_gone(manifest["ray"]["address"])
    return out, args, summary, seconds


def test_a_tiny_sweep_finishes_every_run(first_sweep) -> None:
    out, _, summary, _ = first_sweep
    assert {k: summary[k] for k in ("runs", "finished", "skipped", "failed", "nodes")} == {
        "runs": 4,
        "finished": 4,
        "skipped": 0,
        "failed": 0,
        "nodes": 1,
    }
    assert 0 < summary["ray_init_s"] <= summary["first_run_started_s"] < summary["seconds"]
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["ray"]["cpus"] == 2
    assert sorted(manifest["runs"]) == [f"easy_maze/{a}/seed{s}" for a in ("lgr2", "sac") for s in (0, 1)]
    for name, entry in manifest["runs"].items():
        assert entry["status"] == "finished" and entry["error"] is None
        assert entry["resumed_from"] == 0 and entry["seconds"] > 0
        assert entry["config"]["hidden"] == 16 and entry["config"]["total_steps"] == STEPS
        assert_complete(out / name)


def test_the_same_command_again_skips_everything(first_sweep) -> None:
    out, args, _, first_seconds = first_sweep
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != MANIFEST}
    p, summary, seconds = sweep_cli(*args)
    assert p.returncode == 0, p.stderr
    assert "skipping 4 finished run(s)" in p.stderr and "Ray not started" in p.stderr
    assert (summary["skipped"], summary["finished"], summary["failed"], summary["nodes"]) == (4, 0, 0, None)
    assert summary["seconds"] < 5 and seconds < first_seconds
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != MANIFEST} == before
    statuses = {e["status"] for e in json.loads((out / MANIFEST).read_text())["runs"].values()}
    assert statuses == {"skipped"}


def test_a_killed_worker_resumes_from_its_checkpoint(first_sweep, tmp_path: Path) -> None:
    reference = first_sweep[0]
    sac = grid(["easy_maze"], ["sac"], [0, 1], STEPS, overrides=TINY)
    lgr2 = grid(["easy_maze"], ["lgr2"], [0], STEPS, overrides=TINY)
    killed = {"easy_maze/sac/seed0", "easy_maze/lgr2/seed0"}
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    address = ray.get_runtime_context().gcs_address
    try:
        # no retries: the killed run fails with Ray's word for it, the other one finishes
        s = run_sweep(sac, tmp_path, max_retries=0, progress=False, kill_once=killed)
        assert (s["finished"], s["failed"]) == (1, 1)
        runs = json.loads((tmp_path / MANIFEST).read_text())["runs"]
        assert runs["easy_maze/sac/seed1"]["status"] == "finished"
        dead = runs["easy_maze/sac/seed0"]
        assert dead["status"] == "failed" and "died" in dead["error"].lower(), dead["error"]
        assert (tmp_path / "easy_maze/sac/seed0" / KILL_MARKER).exists()
        assert not (tmp_path / "easy_maze/sac/seed0/policy").exists()
        # the same sweep again: the finished run is skipped, the killed one resumes from its checkpoint
        s = run_sweep(sac, tmp_path, max_retries=0, progress=False, kill_once=killed)
        assert (s["finished"], s["skipped"], s["failed"]) == (1, 1, 0)
        entry = json.loads((tmp_path / MANIFEST).read_text())["runs"]["easy_maze/sac/seed0"]
        assert entry["status"] == "finished" and 100 <= entry["resumed_from"] < STEPS
        # with retries, Ray reruns the killed task itself and it resumes within the same sweep
        s = run_sweep(lgr2, tmp_path, max_retries=1, progress=False, kill_once=killed)
        assert (s["finished"], s["failed"]) == (1, 0)
        entry = json.loads((tmp_path / MANIFEST).read_text())["runs"]["easy_maze/lgr2/seed0"]
        assert 100 <= entry["resumed_from"] < STEPS
        assert (tmp_path / "easy_maze/lgr2/seed0" / KILL_MARKER).exists()
        # a run whose settings changed is refused by the trainer: reported with its error, not retried
        changed = grid(["easy_maze"], ["sac"], [1], STEPS, overrides={**TINY, "hidden": 32})
        s = run_sweep(changed, tmp_path, max_retries=3, progress=False)
        assert s["failed"] == 1
        error = json.loads((tmp_path / MANIFEST).read_text())["runs"]["easy_maze/sac/seed1"]["error"]
        assert error.startswith("ValueError") and "different settings" in error and "hidden" in error
    finally:
        ray.shutdown()
    assert_gone(address)
    for name in sorted(killed):
        assert_complete(tmp_path / name)
        # the killed runs continued bit for bit: the same rows as the runs never interrupted
        mine = [{k: r[k] for k in SAME} for r in rows(tmp_path / name)]
        assert mine == [{k: r[k] for k in SAME} for r in rows(reference / name)]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_node(args: list[str], log: Path, temp_dir: str) -> subprocess.Popen:
    return subprocess.Popen(
        [str(RAY), "start", *args, "--block", "--disable-usage-stats", "--temp-dir", temp_dir],
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
        env=sub_env(),
    )


def _wait_started(proc: subprocess.Popen, log: Path, within: float = 60) -> None:
    deadline = time.monotonic() + within
    while "Ray runtime started" not in log.read_text():
        assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.2)


def _stop(procs: list[subprocess.Popen]) -> None:
    """SIGTERM to our own ``ray start --block`` processes (each stops the processes it started)."""
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    for proc in procs:
        try:
            proc.wait(timeout=40)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # its own process group (start_new_session)
            proc.wait()


def test_a_second_node_joined_with_ray_start_runs_the_sweep(tmp_path: Path) -> None:
    port = _free_port()
    address = f"127.0.0.1:{port}"
    temp_dir = tempfile.mkdtemp(prefix="lgr2ray")  # short: Ray's unix sockets live under it
    procs: list[subprocess.Popen] = []
    try:
        head_log, node_log = tmp_path / "head.log", tmp_path / "node.log"
        head = ["--head", "--port", str(port), "--num-cpus", "1", "--include-dashboard=false"]
        procs.append(_start_node(head, head_log, temp_dir))
        _wait_started(procs[0], head_log)
        procs.append(_start_node(["--address", address, "--num-cpus", "1"], node_log, temp_dir))
        _wait_started(procs[1], node_log)
        out = tmp_path / "sweep"
        args = ["--tasks", "easy_maze", "--algos", "sac", "--seeds", "0", "1", "--steps", "150", *SET]
        p, summary, _ = sweep_cli(*args, "--address", address, "--out", str(out))
        assert p.returncode == 0, p.stderr
        assert (summary["finished"], summary["failed"], summary["nodes"]) == (2, 0, 2)
        assert summary["run_nodes"] == 2  # one run on each 1-CPU node, at the same time
        manifest = json.loads((out / MANIFEST).read_text())
        assert manifest["ray"]["nodes"] == 2 and manifest["ray"]["cpus"] == 2
        assert len({e["node"] for e in manifest["runs"].values()}) == 2
        for name in manifest["runs"]:
            assert_complete(out / name, 150)
    finally:
        _stop(list(reversed(procs)))
        shutil.rmtree(temp_dir, ignore_errors=True)
    assert [proc.returncode for proc in procs] and all(proc.returncode is not None for proc in procs)
    assert_gone(address)


def test_grid_files_and_method_folders(tmp_path: Path) -> None:
    path = tmp_path / "grid.yaml"
    path.write_text(
        "tasks: [easy_maze, reach]\n"
        "algos: [sac, 'lgr2:k=5,rphi_on=reached', {hier: {k: 5}}]\n"
        "seeds: [0, 1]\n"
        "steps: 300\n"
        "set: {hidden: 16}\n"
        "runs:\n"
        "  - {task: reach, algo: lgr2, options: {k: 7}, seed: 3, steps: 600, set: {batch_size: 32}}\n"
    )
    runs = load_grid(path, overrides={"layers": 2})
    assert len(runs) == 2 * 3 * 2 + 1
    names = {r.name for r in runs}
    assert "reach/lgr2+k=5+rphi_on=reached/seed1" in names and "easy_maze/hier+k=5/seed0" in names
    last = runs[-1]
    assert (last.name, last.steps) == ("reach/lgr2+k=7/seed3", 600)
    cfg = last.config()
    assert (cfg.hidden, cfg.layers, cfg.batch_size, cfg.extra, cfg.total_steps) == (16, 2, 32, {"k": 7}, 600)
    assert cfg.eval_every_steps == 1000 and cfg.checkpoint_every_steps == 2000
    assert grid(["pick_place"], ["sac"], [0], 5000)[0].config().demo_episodes == 1
    # a bare list of runs; steps from the caller
    path.write_text("- {task: reach, algo: sac}\n- {task: reach, algo: sac, seed: 1}\n")
    assert [r.name for r in load_grid(path, steps=100)] == ["reach/sac/seed0", "reach/sac/seed1"]
    assert method_dir("lgr2:reward_params=/a b/c.json") != method_dir("lgr2:reward_params=/a_b/c.json")
    assert "/" not in method_dir("lgr2:reward_params=/a b/c.json")
    path.write_text("tasks: [reach]\nalgos: [sac]\nseeds: [0]\nstep: 5\n")
    with pytest.raises(ValueError, match="unknown keys"):
        load_grid(path)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--algos", "nope"], "unknown algorithm 'nope'"),
        (["--algos", "lgr2:no_such_option=1"], "no_such_option"),
        (["--algos", "sac", "--set", "hiden=3"], "hiden"),
        (["--algos", "sac", "--tasks", "moon"], "unknown task 'moon'"),
    ],
)
def test_bad_runs_are_refused_before_ray_starts(argv, message, tmp_path: Path, capsys) -> None:
    base = ["sweep", "--tasks", "reach", "--seeds", "0", "--steps", "100", "--out", str(tmp_path)]
    with pytest.raises(SystemExit) as e:
        lgr2_main([*base, *argv])
    assert e.value.code == 2
    assert message in capsys.readouterr().err
    assert not ray.is_initialized()


def test_ray_is_imported_only_by_the_sweep_modules() -> None:
    code = (
        "import sys, lgr2_ros, lgr2_ros.cli, lgr2_ros.cli.train, lgr2_ros.rl.training.trainer; "
        "print('ray' in sys.modules)"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert p.stdout.strip() == "False"


def test_an_address_nobody_listens_on_fails_at_once(tmp_path: Path) -> None:
    runs = grid(["reach"], ["sac"], [0], 100, overrides=TINY)
    t = time.perf_counter()
    with pytest.raises(ConnectionError, match=r"no Ray cluster at 127\.0\.0\.1:"):
        run_sweep(runs, tmp_path, address=f"127.0.0.1:{_free_port()}", progress=False)
    assert time.perf_counter() - t < 10
    assert not ray.is_initialized()


def test_evaluated_steps_reads_the_last_evaluation_and_never_fails(tmp_path: Path) -> None:
    """What the sweep's progress bar counts: a run's last evaluated step, 0 for anything unreadable."""
    assert evaluated_steps(tmp_path) == 0  # no metrics.csv yet
    (tmp_path / "metrics.csv").write_text("step,eval/success_rate\n1500,0.0\n3000,0.5\n")
    assert evaluated_steps(tmp_path) == 3000
    (tmp_path / "metrics.csv").write_text("step,eval/success_rate\n")  # header only
    assert evaluated_steps(tmp_path) == 0
    (tmp_path / "metrics.csv").write_bytes(b"\xff\xfe\x00junk")
    assert evaluated_steps(tmp_path) == 0
