"""The one CSV writer: the union of the rows' keys, empty cells where a row lacks one, no temp file left."""

from __future__ import annotations

import csv

from lgr2_ros.rl.training.metrics import MetricsLog, write_rows


def test_rows_with_different_keys_share_one_header(tmp_path) -> None:
    path = write_rows(tmp_path / "sub" / "m.csv", [{"step": 1, "a": 0.5}, {"step": 2, "b": 3}])
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["step", "a", "b"]
    assert rows == [{"step": "1", "a": "0.5", "b": ""}, {"step": "2", "a": "", "b": "3"}]
    assert sorted(p.name for p in path.parent.iterdir()) == ["m.csv"]


def test_metrics_log_grows_columns_and_truncates_on_resume(tmp_path) -> None:
    log = MetricsLog(tmp_path / "metrics.csv")
    log.append({"step": 10, "eval/success_rate": 0.1})
    log.append({"step": 20, "eval/success_rate": 0.2, "train/drift": 0.3})
    again = MetricsLog(tmp_path / "metrics.csv")
    assert again.fields == ["step", "eval/success_rate", "train/drift"]
    again.truncate(10)
    with (tmp_path / "metrics.csv").open(newline="") as f:
        assert [r["step"] for r in csv.DictReader(f)] == ["10"]
