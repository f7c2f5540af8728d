"""The results tables of README.md and docs/results/*.md are what scripts/results_tables.py
renders from the committed summary.csv files, and the renderer computes what it says."""

from __future__ import annotations

import csv
import importlib.util
import shutil
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from lgr2_ros.analysis import stats, tables

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "results_tables.py"
SUMMARY_HEADER = ["task", "algo", "seed", "steps", "final_success", "best_success", "fresh_success"]


def _load_script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("results_tables", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the class is built
    spec.loader.exec_module(module)
    return module


rt = _load_script()


def _copy_tree(dest: Path) -> None:
    """The files the tables read and live in, copied under ``dest``."""
    for file in {t.file for t in rt.TABLES}:
        (dest / file).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / file, dest / file)
    for folder in {f for t in rt.TABLES for f in t.folders}:
        (dest / folder).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / folder / "summary.csv", dest / folder / "summary.csv")


def _edit_summary(path: Path, algo: str, seed: int, column: str, value: str) -> None:
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        header, rows = list(reader.fieldnames or []), list(reader)
    hits = [r for r in rows if r["algo"] == algo and int(r["seed"]) == seed]
    assert len(hits) == 1
    assert hits[0][column] != value
    hits[0][column] = value
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=header)
        writer.writeheader()
        writer.writerows(rows)


def _write_summary(folder: Path, rows: list[tuple[str, int, float, float]]) -> None:
    folder.mkdir(parents=True)
    with (folder / "summary.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(SUMMARY_HEADER)
        for algo, seed, final, fresh in rows:
            writer.writerow(["maze", algo, seed, 300150, final, final, fresh])


def _cells(table: str, method: str) -> list[str]:
    row = next(line for line in table.splitlines() if line.startswith(f"| `{method}` |"))
    return [c.strip() for c in row.strip().strip("|").split("|")]


def test_the_committed_tables_are_the_generated_ones() -> None:
    """Drift between the committed tables and the committed CSVs fails here; the check compares
    with the same resamples and seed the tables were written with."""
    for table in rt.TABLES:
        committed = rt.extract((ROOT / table.file).read_text(encoding="utf-8"), table.name)
        assert committed == table.render(ROOT), (
            f"{table.file}: table {table.name} differs from {', '.join(table.folders)}; "
            "run python scripts/results_tables.py"
        )
    assert rt.main(["--check"]) == 0


def test_every_table_has_its_markers_and_the_readme_table_every_setting() -> None:
    for table in rt.TABLES:
        text = (ROOT / table.file).read_text(encoding="utf-8")
        assert text.count(rt.start_marker(table.name)) == 1
        assert text.count(rt.end_marker(table.name)) == 1
    readme = rt.extract((ROOT / "README.md").read_text(encoding="utf-8"), "overview")
    for setting in rt._settings(ROOT).values():
        assert f"| {setting.name} | `lgr2` |" in readme
    assert "±" not in readme


def test_the_check_fails_on_a_changed_csv_and_names_the_table(tmp_path: Path, capsys) -> None:
    _copy_tree(tmp_path)
    assert rt.main(["--check", "--root", str(tmp_path)]) == 0
    _edit_summary(tmp_path / "results/maze_layout/summary.csv", "hac", 1, "final_success", "0.5")
    assert rt.main(["--check", "--root", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "README.md: table overview differs from" in err
    # rewriting brings the copy back in line, and the docs' table shows the new value
    assert rt.main(["--root", str(tmp_path)]) == 0
    assert rt.main(["--check", "--root", str(tmp_path)]) == 0
    docs = rt.extract((tmp_path / "docs/results/maze.md").read_text(encoding="utf-8"), "maze_layout")
    assert _cells(docs, "hac")[3] == "0.95 / 0.50 / 0.95"


def test_the_check_names_a_hand_edited_docs_table(tmp_path: Path, capsys) -> None:
    _copy_tree(tmp_path)
    path = tmp_path / "docs/results/pick_place.md"
    text = path.read_text(encoding="utf-8")
    table = rt.extract(text, "pick_place_demo_starts_450k")
    row = next(line for line in table.splitlines() if line.startswith("| `hier` |"))
    path.write_text(text.replace(row, row.replace("0.68 [", "0.70 [", 1)), encoding="utf-8")
    assert rt.main(["--check", "--root", str(tmp_path)]) == 1
    assert "docs/results/pick_place.md: table pick_place_demo_starts_450k differs" in capsys.readouterr().err


def test_the_check_fails_without_markers(tmp_path: Path, capsys) -> None:
    _copy_tree(tmp_path)
    path = tmp_path / "docs/results/maze.md"
    path.write_text(
        path.read_text(encoding="utf-8").replace(rt.end_marker("maze_raw_training"), ""), encoding="utf-8"
    )
    assert rt.main(["--check", "--root", str(tmp_path)]) == 1
    assert (
        "table maze_raw_training no <!-- results-table:maze_raw_training:end -->" in capsys.readouterr().err
    )


def test_a_hand_computed_case_comes_out_in_the_cells(tmp_path: Path) -> None:
    """Four seeds [0, 0.5, 1, 1]: the IQM drops one run from each end, (0.5 + 1) / 2 = 0.75.
    Against [0, 0, 1, 1]: P(X > Y) = (1 + 2 + 3 + 3) / 16 = 0.5625 (ties count one half)."""
    folder = tmp_path / "exp"
    _write_summary(
        folder,
        [
            ("lgr2", 2, 1.0, 0.9),
            ("lgr2", 0, 0.0, 0.1),  # out of seed order on purpose
            ("lgr2", 1, 0.5, 0.3),
            ("lgr2", 3, 1.0, 0.9),
            ("l2r", 0, 0.0, 0.2),
            ("l2r", 1, 0.0, 0.2),
            ("l2r", 2, 1.0, 0.2),
            ("l2r", 3, 1.0, 0.2),
            ("dac", 0, 0.25, float("nan")),
        ],
    )
    setting = tables.Setting("toy", folder)
    reps = 200
    table = tables.setting_table(setting, reps=reps, seed=0)
    lgr2, l2r, dac = _cells(table, "lgr2"), _cells(table, "l2r"), _cells(table, "dac")
    iv = stats.iqm_interval([0.0, 0.5, 1.0, 1.0], reps=reps, seed=0)
    assert iv.point == 0.75
    assert lgr2[:4] == ["`lgr2`", "4", f"0.75 [{iv.low:.2f}, {iv.high:.2f}]", "0.00 / 0.50 / 1.00 / 1.00"]
    assert lgr2[4].startswith("0.60 [")  # fresh: (0.3 + 0.9) / 2
    assert lgr2[6:] == ["—", "—"]
    assert l2r[2].startswith("0.50 [")
    assert l2r[5] == "0.20 / 0.20 / 0.20 / 0.20"
    assert l2r[4] == "0.20 [0.20, 0.20]"  # equal runs: every resample is the same
    assert l2r[6].startswith("0.56 [")
    assert l2r[7].startswith("0.75 [")  # three of the four fresh LGR2 runs beat every 0.2
    assert dac[1:5] == ["1", "0.25 (1 run)", "0.25", "—"]
    assert dac[7] == "—"
    training = tables.diagnostics_table(setting)
    assert (
        _cells(training, "lgr2")
        == ["`lgr2`", "0.00 / 0.50 / 1.00 / 1.00", "never / never / never / never"] + [""] * 4
    )
    # the same files give the same table, with the caches emptied in between
    tables._iqm.cache_clear()
    tables._poi.cache_clear()
    assert tables.setting_table(setting, reps=reps, seed=0) == table


def test_a_setting_with_two_tasks_or_a_missing_method_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "exp"
    _write_summary(folder, [("lgr2", 0, 1.0, 1.0)])
    with pytest.raises(tables.ResultsError, match="no runs of hac"):
        tables.rows(tables.Setting("toy", folder, ("lgr2", "hac")), reps=10)
    with (folder / "summary.csv").open("a", newline="") as f:
        csv.writer(f).writerow(["pick_place", "lgr2", 0, 300076, 0.0, 0.0, ""])
    with pytest.raises(tables.ResultsError, match="2 tasks"):
        tables.rows(tables.Setting("toy", folder), reps=10)


def test_cells_round_once_to_two_decimals() -> None:
    assert tables.iqm_cell(stats.Interval(0.7166667, 0.6999999, 0.7500001, 3)) == "0.72 [0.70, 0.75]"
    assert tables.iqm_cell(None) == "—"
    assert tables.label("lgr2:rphi_on=reached,k=3") == "`lgr2`, `rphi_on=reached`, `k=3`"
    assert np.isclose(float(tables.iqm_cell(stats.Interval(2 / 3, 0.5, 1.0, 3)).split()[0]), 0.67)


def test_a_separated_or_tied_pair_skips_the_bootstrap_and_gets_its_interval() -> None:
    for x, y in [
        ((0.7, 0.75, 0.7), (0.05, 0.0, 0.15)),
        ((0.0,) * 3, (0.0,) * 3),
        ((0.94, 0.97), (0.99, 1.0)),
    ]:
        tables._poi.cache_clear()
        fast = tables._poi(x, y, stats.DEFAULT_REPS, stats.DEFAULT_SEED)
        assert fast == stats.poi_interval([np.array(x)], [np.array(y)])
