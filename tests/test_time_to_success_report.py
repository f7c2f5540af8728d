"""benchmarks/time_to_success.py's report: the first evaluation at the target on the CPU-time axis,
or the success and the time at the cap for a run that never got there, from the copied CSVs."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest

from lgr2_ros.rl.training.metrics import write_rows

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def tts():
    spec = importlib.util.spec_from_file_location(
        "time_to_success", ROOT / "benchmarks" / "time_to_success.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def rows(points: list[tuple[int, float, float]]) -> list[dict]:
    return [{"step": s, "time/cpu_s": c, "eval/success_rate": v} for s, c, v in points]


def test_report_times_the_first_evaluation_at_the_target_and_bounds_the_rest(tts, tmp_path: Path) -> None:
    runs, results = tmp_path / "runs", tmp_path / "results"
    # ours dips below the target after reaching it: the first crossing counts, at 600 s
    curves = {
        "l2r": rows([(15_000, 100.0, 0.0), (30_000, 600.0, 0.85), (45_000, 900.0, 0.7)]),
        "sb3": rows([(5_000, 400.0, 0.0), (10_000, 3600.0, 0.45)]),
        "sbx": rows([(5_000, 300.0, 0.0), (10_000, 4800.0, 0.9)]),
    }
    for method, points in curves.items():
        folder = runs / method / "seed0"
        folder.mkdir(parents=True)
        write_rows(folder / "metrics.csv", points)
    summary = tts.report(runs, results, target=0.8)
    with summary.open(newline="") as f:
        by_run = {f"{r['algo']}/seed{r['seed']}": r for r in csv.DictReader(f)}
    assert by_run["l2r/seed0"]["reached"] == "True"
    assert float(by_run["l2r/seed0"]["cpu_s_to_target"]) == 600.0
    assert int(by_run["l2r/seed0"]["steps_to_target"]) == 30_000
    assert by_run["sb3/seed0"]["reached"] == "False" and by_run["sb3/seed0"]["cpu_s_to_target"] == ""
    assert float(by_run["sb3/seed0"]["cpu_s_last"]) == 3600.0
    assert float(by_run["sb3/seed0"]["success_best"]) == 0.45
    assert float(by_run["sbx/seed0"]["cpu_s_to_target"]) == 4800.0  # later than sb3's cap: sb3 bounds it
    # sb3 was still short at its cap of 3600 s: ours took at most 600 / 3600 of its time
    assert float(by_run["l2r/seed0"]["ratio_vs_faster_peer"]) == pytest.approx(600 / 3600, abs=1e-3)
    assert (
        by_run["l2r/seed0"]["ratio_is"] == "upper bound" and by_run["l2r/seed0"]["faster_peer"] == "sb3/seed0"
    )
    assert (results / "pick_place" / "l2r" / "seed0" / "metrics.csv").is_file()
    assert (results / "success_vs_time.png").stat().st_size > 0
    # the report reads the committed copies: it needs no runs folder once they exist
    again = tts.report(tmp_path / "gone", results, target=0.8)
    assert again.read_text() == summary.read_text()
