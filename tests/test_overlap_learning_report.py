"""benchmarks/overlap_learning.py's report: finished runs are copied and evaluated, runs whose folders
are gone are read from their committed copies, and nothing else gets into the tables.

The fresh-episode evaluation is stubbed (it needs a trained policy); everything else is the report's.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import sys
from pathlib import Path

import pytest

from lgr2_ros.rl.training.metrics import write_rows

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def ol(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location(
        "overlap_learning", ROOT / "benchmarks" / "overlap_learning.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("hier_compare", None)


def metrics(path: Path, success: list[float]) -> list[dict]:
    rows = [
        {"step": 15_000 * (i + 1), "eval/success_rate": v, "eval/final_distance": 0.1, "steps_per_s": 120.0}
        for i, v in enumerate(success)
    ]
    path.mkdir(parents=True, exist_ok=True)
    write_rows(path / "metrics.csv", rows)
    return rows


def read(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_finished_runs_and_committed_copies_side_by_side(ol, tmp_path, monkeypatch):
    runs, results = tmp_path / "runs", tmp_path / "results"
    metrics(runs / "serial" / "seed0", [0.1, 0.85, 0.9])
    (runs / "serial" / "seed0" / "policy").mkdir()
    (runs / "serial" / "seed0" / "policy" / "metadata.json").write_text("{}")
    evaluated = []

    def fresh(run: Path, task: str, episodes: int) -> dict:
        evaluated.append(run.name)
        return {"success_rate": 0.97, "episodes": episodes, "step": 45_000}

    monkeypatch.setattr(ol, "fresh_success", fresh)
    # both_cores seed0: gone from runs, committed with a fresh result at its last step
    metrics(results / "pick_place" / "both_cores" / "seed0", [0.8, 0.9, 0.95])
    (results / "pick_place" / "both_cores" / "seed0" / "fresh.json").write_text(
        json.dumps({"success_rate": 0.93, "step": 45_000})
    )
    # both_cores seed1: committed, but its fresh result belongs to an older, shorter run
    metrics(results / "pick_place" / "both_cores" / "seed1", [0.0, 0.5, 0.9])
    (results / "pick_place" / "both_cores" / "seed1" / "fresh.json").write_text(
        json.dumps({"success_rate": 0.5, "step": 30_000})
    )
    # serial seed1: still training (no exported policy), nothing committed
    metrics(runs / "serial" / "seed1", [0.0])

    ol.report(["serial", "both_cores"], [0, 1], runs, results, 100)

    assert evaluated == ["seed0"]
    summary = {(r["mode"], r["seed"]): r for r in read(results / "summary.csv")}
    assert set(summary) == {("serial", "0"), ("both_cores", "0")}
    assert summary[("serial", "0")]["first_step_success_ge_0.8"] == "30000"
    assert summary[("serial", "0")]["fresh_success"] == "0.97"
    assert summary[("both_cores", "0")]["first_step_success_ge_0.8"] == "15000"
    assert summary[("both_cores", "0")]["fresh_success"] == "0.93"
    assert read(results / "pick_place" / "serial" / "seed0" / "metrics.csv") == read(
        runs / "serial" / "seed0" / "metrics.csv"
    )
    side = read(results / "success.csv")
    assert [r["step"] for r in side] == ["15000", "30000", "45000"]
    assert [r["serial_s0/success_rate"] for r in side] == ["0.1", "0.85", "0.9"]
    assert [r["both_cores_s0/success_rate"] for r in side] == ["0.8", "0.9", "0.95"]
