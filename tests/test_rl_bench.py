"""`lgr2 bench sac` prints one JSON object with the agreed fields (tiny run on reach)."""

from __future__ import annotations

import json

from lgr2_ros.cli import main


def test_bench_sac_reports_speed_and_flops(tmp_path, capsys) -> None:
    out = tmp_path / "bench.json"
    args = [
        "bench",
        "sac",
        "--task",
        "reach",
        "--rounds",
        "1",
        "--block-episodes",
        "1",
        "--updates",
        "5",
        "--no-ablation",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    keys = ("ours_steps_per_s", "sb3_steps_per_s", "ratio_vs_sb3", "updates_per_s", "gflops_per_s")
    for key in (*keys, "ours_steps_per_cpu_s", "sb3_steps_per_cpu_s", "ratio_vs_sb3_cpu_time"):
        assert isinstance(result[key], float) and result[key] > 0, key
    # one torch thread: the process cannot spend (much) more CPU time than wall time on the same work
    assert result["ours_steps_per_cpu_s"] >= 0.9 * result["ours_steps_per_s"]
    cpu_ratio = result["ours_steps_per_cpu_s"] / result["sb3_steps_per_cpu_s"]
    assert abs(result["ratio_vs_sb3_cpu_time"] - cpu_ratio) < 0.02
    assert 1.0 < result["update_gflop"] < 1.3
    # ours on both cores: the update's halves on two threads, then with collection overlapped too
    for name in ("ours_split", "ours_overlap"):
        assert result[f"{name}_steps_per_s"] > 0 and len(result[f"{name}_steps_per_s_blocks"]) == 1
        assert result[f"{name}_cpu_per_wall"] > 0 and result[f"{name}_updates_per_s"] > 0
    best = max(("ours", "ours_split", "ours_overlap"), key=lambda n: result[f"{n}_steps_per_s"])
    assert result["ratio_vs_sbx_ours"] == best
    assert [row["config"].get("update_threads") for row in result["ablation"]] == [None, 2]
    assert json.loads(out.read_text())["ratio_vs_sb3"] == result["ratio_vs_sb3"]
