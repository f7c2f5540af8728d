"""benchmarks/hier_compare.py's summaries: fresh results committed per run, tables from those files.

Small results folders are written here (metrics.csv per run, the fresh evaluation stubbed), so
no training or policy is needed.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def hc():
    spec = importlib.util.spec_from_file_location("hier_compare", ROOT / "benchmarks" / "hier_compare.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# (method, seed) -> success at each evaluation step; 'hac' reaches 0.5 at 240k / 195k / 240k and
# 0.8 only on seed 0, at 255k: a range of firsts at 0.5 must not borrow seed 0's 255k
STEPS = [15_300, 195_300, 240_300, 255_300, 300_150]
CURVES = {
    ("hac", 0): [0.0, 0.3, 0.5, 0.85, 0.8],
    ("hac", 1): [0.0, 0.55, 0.6, 0.6, 0.65],
    ("hac", 2): [0.0, 0.4, 0.5, 0.7, 0.7],
    ("dac", 0): [0.0, 0.0, 0.05, 0.0, 0.0],
    ("dac", 1): [0.0, 0.05, 0.0, 0.0, 0.0],
    ("dac", 2): [0.0, 0.0, 0.0, 0.05, 0.0],
}
# fresh success per run: dac's std over seeds is 0.0047 (0.00, not 0.005 -> 0.01), hac's 0.0249
# (0.02, not 0.025 -> 0.03)
FRESH = {
    ("hac", 0): 0.06,
    ("hac", 1): 0.12,
    ("hac", 2): 0.08,
    ("dac", 0): 0.01,
    ("dac", 1): 0.01,
    ("dac", 2): 0.02,
}


def _write_runs(root: Path) -> None:
    for (algo, seed), curve in CURVES.items():
        folder = root / "maze" / algo / f"seed{seed}"
        folder.mkdir(parents=True)
        with (folder / "metrics.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["step", "steps_per_s", "eval/success_rate", "eval/final_distance"])
            for i, (step, success) in enumerate(zip(STEPS, curve, strict=True)):
                w.writerow([step, 100.0 + seed + i / 3, success, round(0.3 - success / 4, 6)])


def _main(hc, monkeypatch, *argv: str) -> None:
    monkeypatch.setattr(sys, "argv", ["hier_compare.py", *argv])
    hc.main()


def _fresh_stub(run: Path, task: str, episodes: int) -> dict:
    algo, seed = run.parent.name, int(run.name.removeprefix("seed"))
    return {
        "success_rate": FRESH[(algo, seed)],
        "episodes": episodes,
        "first_seed": 2_000_000,
        "step": STEPS[-1],
        "policy_metadata_sha256": "0" * 64,
    }


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _table_row(tables: str, algo: str) -> list[str]:
    (line,) = [ln for ln in tables.splitlines() if ln.startswith(f"| `{algo}` |")]
    return [c.strip() for c in line.strip("|").split("|")]


@pytest.fixture
def grid(hc, tmp_path, monkeypatch, capsys):
    """A --report --fresh 100 of a finished grid: runs/ holds the runs, results/ what is committed."""
    runs, results = tmp_path / "runs", tmp_path / "results"
    _write_runs(runs)
    monkeypatch.setattr(hc, "fresh_success", _fresh_stub)
    monkeypatch.setattr(hc, "plot", lambda *a, **k: None)
    monkeypatch.setattr(hc, "tqdm", lambda it, **k: it)
    _main(
        hc,
        monkeypatch,
        *("--report", "--tasks", "maze", "--algos", "hac", "dac", "--steps", "300000"),
        *("--runs", str(runs), "--results", str(results), "--fresh", "100"),
    )
    return runs, results, capsys.readouterr().out


def test_each_fresh_result_is_committed_beside_the_runs_metrics(hc, grid) -> None:
    _, results, _ = grid
    for (algo, seed), value in FRESH.items():
        folder = results / "maze" / algo / f"seed{seed}"
        assert (folder / "metrics.csv").is_file()
        fresh = json.loads((folder / "fresh.json").read_text())
        assert fresh["success_rate"] == value and fresh["episodes"] == 100 and fresh["step"] == STEPS[-1]
    summary = {(r["algo"], int(r["seed"])): r for r in _rows(results / "summary.csv")}
    assert {k: float(r["fresh_success"]) for k, r in summary.items()} == FRESH


def test_tables_round_each_statistic_once_and_take_ranges_from_the_same_rows(hc, grid) -> None:
    _, results, printed = grid
    tables = (results / "tables.md").read_text()
    assert printed.strip() in tables
    header = next(ln for ln in tables.splitlines() if ln.startswith("| method"))
    assert "success at 300k" in header and "100 fresh episodes" in header
    columns = [c.strip() for c in header.strip("|").split("|")]
    dac = dict(zip(columns, _table_row(tables, "dac"), strict=True))
    hac = dict(zip(columns, _table_row(tables, "hac"), strict=True))
    assert dac["100 fresh episodes"] == "0.01 ± 0.00"
    assert hac["100 fresh episodes"] == "0.09 ± 0.02"
    assert hac["final per seed"] == "0.8 / 0.65 / 0.7"
    assert hac["first evaluation >= 0.5"] == "195-240k"
    assert hac["first evaluation >= 0.8"] == "255k / never / never"
    by_method = {r["algo"]: r for r in _rows(results / "by_method.csv")}
    assert by_method["dac"]["fresh_std"] == "0.0047" and by_method["hac"]["fresh_std"] == "0.0249"
    assert by_method["hac"]["first_ge_0.5_per_seed"] == "240k / 195k / 240k"
    assert by_method["hac"]["first_ge_0.5_range"] == "195-240k"


def test_rebuild_needs_only_the_committed_files(hc, grid, monkeypatch) -> None:
    runs, results, _ = grid
    before = {n: (results / n).read_bytes() for n in ("summary.csv", "by_method.csv", "tables.md")}
    shutil.rmtree(runs)
    (results / "by_method.csv").unlink()
    (results / "tables.md").unlink()  # summary.csv stays: it lists the grid's runs
    _main(hc, monkeypatch, "--rebuild", "--results", str(results))
    assert {n: (results / n).read_bytes() for n in before} == before


def test_a_fresh_value_listed_without_its_file_is_kept(hc, grid, monkeypatch) -> None:
    _, results, _ = grid
    for path in results.glob("maze/*/seed*/fresh.json"):
        path.unlink()
    with pytest.raises(SystemExit, match="--fresh N"):  # never silently drop a listed value
        _main(hc, monkeypatch, "--rebuild", "--results", str(results))
    _main(hc, monkeypatch, "--rebuild", "--results", str(results), "--fresh", "100")
    fresh = json.loads((results / "maze" / "dac" / "seed2" / "fresh.json").read_text())
    assert fresh["success_rate"] == 0.02 and fresh["episodes"] == 100 and fresh["step"] == STEPS[-1]
    assert fresh["policy_metadata_sha256"] is None
    assert "0.01 ± 0.00" in (results / "tables.md").read_text()


def test_a_fresh_result_of_an_earlier_step_is_left_out(hc, grid, monkeypatch, capsys) -> None:
    _, results, _ = grid
    path = results / "maze" / "dac" / "seed0" / "fresh.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "step": 150_000}))
    _main(hc, monkeypatch, "--rebuild", "--results", str(results))
    assert "measured at step 150000" in capsys.readouterr().err
    row = next(r for r in _rows(results / "summary.csv") if r["algo"] == "dac" and r["seed"] == "0")
    assert row["fresh_success"] == ""


def test_span_and_spec_names(hc) -> None:
    assert hc.span(["195300", "240300", "240300"]) == "195-240k"
    assert hc.span(["427000", "", "450000"]) == "427-450k, 1 never"
    assert hc.span(["", ""]) == "never" and hc.span([202566, 202566]) == "202k"
    spec = "lgr2:subgoal_reach=2.0,high_gamma=0.74"
    assert hc.spec_name(hc.sweep.method_dir(spec)) == spec and hc.spec_name("hac") == "hac"


# a comparison grid's folder: its summary and the tables made from it (other results have tables too)
GRIDS = sorted(
    p.parent.name for p in (ROOT / "results").glob("*/tables.md") if (p.parent / "summary.csv").is_file()
)


@pytest.mark.parametrize("name", GRIDS)
def test_the_committed_summaries_are_what_the_committed_run_files_give(hc, tmp_path, name) -> None:
    committed = ROOT / "results" / name
    copy = tmp_path / name
    shutil.copytree(committed, copy, ignore=shutil.ignore_patterns("*.png", "*.jsonl"))
    hc.write_report(copy, hc.committed_grid(copy))
    for file in ("summary.csv", "by_method.csv", "tables.md"):
        assert (copy / file).read_text() == (committed / file).read_text(), file
    listed = [r for r in _rows(committed / "summary.csv") if r["fresh_success"] != ""]
    for r in listed:  # every fresh value in a summary has its file beside the run's metrics.csv
        assert (hc.run_dir(committed, r["task"], r["algo"], int(r["seed"])) / "fresh.json").is_file()


def test_an_evaluation_cache_in_a_runs_folder_is_not_a_result(hc, tmp_path) -> None:
    (tmp_path / "fresh.json").write_text(json.dumps({"0" * 64 + ":100:2000000": 0.5}))
    assert hc.read_fresh(tmp_path, 300_150) is None
