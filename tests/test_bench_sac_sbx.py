"""`lgr2 bench sac` without SBX says so and still times the others; the one-core blocks hold to one CPU."""

from __future__ import annotations

import json
import os
import sys

import torch

from lgr2_ros.cli import main
from lgr2_ros.rl.training import bench


def test_bench_sac_without_sbx_reports_it_and_times_ours_at_one_core(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "sbx", None)  # `import sbx` raises ImportError, installed or not
    args = ["bench", "sac", "--task", "reach", "--rounds", "1", "--block-episodes", "1"]
    assert main([*args, "--updates", "5", "--no-ablation", "--no-sb3"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["sbx"].startswith("not installed (pip install lgr2_ros[sbx]: ")
    assert result["sbx_steps_per_s"] is None and result["ratio_vs_sbx"] is None
    assert result["sbx_steps_per_s_1core_blocks"] == []
    assert result["ours_steps_per_s_1core"] > 0 and result["ours_steps_per_s"] > 0
    assert result["one_core"] == min(os.sched_getaffinity(0))
    assert 0 < result["ours_cpu_per_wall_1core"] <= 1.1  # one core: no more CPU time than wall time
    assert set(result["load_average"]) == {"before", "after"}
    assert isinstance(result["cpu_model"], str) and isinstance(result["cpu_amx"], list)


def test_one_core_pins_every_thread_and_restores() -> None:
    allowed, threads = os.sched_getaffinity(0), torch.get_num_threads()
    core = min(allowed)
    with bench._threading(1, core):
        assert torch.get_num_threads() == 1
        for tid in os.listdir("/proc/self/task"):
            assert os.sched_getaffinity(int(tid)) == {core}
    assert os.sched_getaffinity(0) == allowed and torch.get_num_threads() == threads
