"""The report's statistics against hand-computed values, rliable's own functions and the
committed results tables."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from lgr2_ros.analysis import stats
from lgr2_ros.analysis.runs import (
    ResultsError,
    folder_method,
    load_runs,
    method_folder,
    score_table,
    task_labels,
)

REPS = 300  # enough for the properties checked, fast on a busy core


def test_iqm_is_the_mean_of_the_middle_half() -> None:
    assert stats.iqm(np.arange(8)) == 3.5  # (2 + 3 + 4 + 5) / 4
    assert stats.iqm([10.0, 0.0, 1.0, 2.0, 3.0, -10.0, 4.0, 5.0]) == 2.5  # order and outliers do not matter
    assert stats.iqm([0.7, 0.75, 0.7]) == pytest.approx(2.15 / 3)  # int(0.75) = 0 cut from 3 runs
    assert stats.iqm(np.arange(8).reshape(4, 2)) == 3.5  # over all runs and tasks


def test_iqm_matches_rliable_aggregate_iqm() -> None:
    from rliable import metrics

    rng = np.random.default_rng(3)
    for _ in range(40):
        x = rng.integers(0, 21, size=(rng.integers(1, 13), rng.integers(1, 4))) / 20
        assert stats.iqm(x) == pytest.approx(metrics.aggregate_iqm(x))
    curves = rng.random((5, 1, 7))
    per_step = stats.iqm(curves, axis=(0, 1))
    assert per_step == pytest.approx([metrics.aggregate_iqm(curves[..., i]) for i in range(7)])


def test_probability_of_improvement_by_hand() -> None:
    x, y = np.array([0.9, 0.5, 0.5]), np.array([0.5, 0.2])
    # pairs (x, y): (0.9, 0.5) > , (0.9, 0.2) > , (0.5, 0.5) tie, (0.5, 0.2) > , (0.5, 0.5) tie, (0.5, 0.2) >
    assert stats.probability_of_improvement([x], [y]) == pytest.approx((4 + 0.5 * 2) / 6)
    assert stats.probability_of_improvement([y], [x]) == pytest.approx((0 + 0.5 * 2) / 6)
    assert stats.probability_of_improvement([x], [x]) == 0.5
    # two tasks weigh equally, whatever their run counts
    assert stats.probability_of_improvement([x, np.array([1.0])], [y, np.array([0.0, 1.0])]) == pytest.approx(
        (5 / 6 + 0.75) / 2
    )


def test_probability_of_improvement_matches_rliable() -> None:
    from rliable import metrics

    rng = np.random.default_rng(5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for _ in range(40):
            tasks = rng.integers(1, 4)
            x = rng.integers(0, 5, size=(rng.integers(1, 7), tasks)) / 4  # coarse: many ties
            y = rng.integers(0, 5, size=(rng.integers(1, 7), tasks)) / 4
            ours = stats.probability_of_improvement(list(x.T), list(y.T))
            assert ours == pytest.approx(metrics.probability_of_improvement(x, y))


def test_interval_contains_the_point_and_is_deterministic() -> None:
    scores = [0.1, 0.4, 0.45, 0.5, 0.55, 0.6, 0.9, 0.95]
    a = stats.iqm_interval(scores, reps=REPS, seed=1)
    assert a.point == pytest.approx(stats.iqm(scores))
    assert a.low <= a.point <= a.high and a.low < a.high
    assert a.low >= 0.0 and a.high <= 1.0
    np.random.seed(123)  # the global state before does not matter ...
    b = stats.iqm_interval(scores, reps=REPS, seed=1)
    assert (b.low, b.high) == (a.low, a.high)
    assert np.random.randint(1 << 30) == np.random.RandomState(123).randint(1 << 30)  # ... and is restored
    c = stats.iqm_interval(scores, reps=REPS, seed=2)
    assert (c.low, c.high) != (a.low, a.high)
    wider = stats.iqm_interval(scores, reps=REPS, seed=1, confidence=0.99)
    assert wider.low <= a.low and wider.high >= a.high


def test_interval_of_one_run_or_equal_runs_is_the_point() -> None:
    assert stats.iqm_interval([0.3]) == stats.Interval(0.3, 0.3, 0.3, 1)
    assert stats.iqm_interval([1.0, 1.0, 1.0]) == stats.Interval(1.0, 1.0, 1.0, 3)


def test_poi_interval_contains_the_point_and_is_deterministic() -> None:
    xs = [np.array([0.8, 0.9, 0.7, 0.85]), np.array([0.6, 0.65])]
    ys = [np.array([0.5, 0.75, 0.6]), np.array([0.6, 0.4, 0.5])]
    a = stats.poi_interval(xs, ys, reps=REPS, seed=1)
    assert a.point == pytest.approx((11 / 12 + (5.5 / 6)) / 2)
    assert a.low <= a.point <= a.high <= 1.0
    assert a == stats.poi_interval(xs, ys, reps=REPS, seed=1)
    assert a.n == 4 * 3 + 2 * 3


def test_poi_interval_equals_rliables_with_the_same_seed() -> None:
    """On the same resamples the NumPy statistic gives the interval rliable's own
    probability_of_improvement gives."""
    from rliable import library, metrics

    x = np.array([[0.8, 0.6], [0.9, 0.65], [0.7, 0.6]])
    y = np.array([[0.5, 0.6], [0.75, 0.4], [0.6, 0.5]])
    with stats.seeded(4):
        _, ci = library.get_interval_estimates({"x,y": [x, y]}, metrics.probability_of_improvement, reps=REPS)
    with stats.seeded(4):
        _, mine = library.get_interval_estimates(
            {"x,y": [x, y]},
            lambda a, b: stats.probability_of_improvement(list(a.T), list(b.T)),
            reps=REPS,
        )
    assert np.ravel(mine["x,y"]) == pytest.approx(np.ravel(ci["x,y"]))


def test_performance_profile_by_hand_and_against_rliable() -> None:
    from rliable import library

    taus = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    table = {
        "a": {"t1": np.array([0.0, 0.5, 1.0]), "t2": np.array([0.25, 0.5, 0.75])},
        "b": {"t1": np.array([0.1, 0.2]), "t2": np.array([0.3, 0.4, 0.9, 1.0])},
    }
    profiles, cis = stats.performance_profiles(table, taus, reps=REPS, seed=0)
    # a: six runs; above 0: 5, above .25: 4, above .5: 2, above .75: 1, above 1: 0
    assert profiles["a"] == pytest.approx([5 / 6, 4 / 6, 2 / 6, 1 / 6, 0.0])
    matrix = np.stack([table["a"]["t1"], table["a"]["t2"]], axis=1)
    assert profiles["a"] == pytest.approx(library.score_distributions(matrix, taus))
    # b has 2 and 4 runs: per-task fractions, tasks weighing equally
    assert profiles["b"] == pytest.approx([1.0, (0 + 1) / 2, (0 + 0.5) / 2, (0 + 0.5) / 2, 0.0])
    for m in table:
        assert cis[m].shape == (2, len(taus))
        assert np.all(cis[m][0] <= profiles[m] + 1e-12) and np.all(profiles[m] <= cis[m][1] + 1e-12)
    _, again_cis = stats.performance_profiles(table, taus, reps=REPS, seed=0)
    assert all(np.array_equal(cis[m], again_cis[m]) for m in table)
    only_t1, _ = stats.performance_profiles(table, taus, tasks=["t1"], reps=REPS)
    assert only_t1["b"] == pytest.approx([1.0, 0.0, 0.0, 0.0, 0.0])


def test_improvement_over_lists_each_baseline_on_shared_tasks() -> None:
    table = {
        "lgr2": {"t1": np.array([1.0, 0.8]), "t2": np.array([0.5, 0.5])},
        "base": {"t1": np.array([0.8, 0.8]), "t3": np.array([0.0])},
        "alone": {"t3": np.array([0.1])},
    }
    out = stats.improvement_over(table, "lgr2", reps=REPS)
    assert set(out) == {"base"}
    tasks, iv, per_task = out["base"]
    assert tasks == ["t1"] and per_task == {"t1": pytest.approx(0.75)}
    assert iv.point == pytest.approx(0.75) and iv.low <= 0.75 <= iv.high


def test_curve_band_aligns_steps_and_bounds_the_iqm() -> None:
    curves = [
        (np.array([10.0, 20.0, 30.0]), np.array([0.0, 0.5, 1.0])),
        (np.array([10.0, 20.0, 30.0, 40.0]), np.array([0.2, 0.6, 0.9, 1.0])),
        (np.array([10.0, 30.0]), np.array([0.1, 0.8])),
    ]
    steps, point, low, high = stats.curve_band(curves, reps=REPS)
    assert steps == pytest.approx([10.0, 30.0])
    assert point == pytest.approx([0.1, 0.9])
    assert np.all(low <= point) and np.all(point <= high)
    one = stats.curve_band(curves[:1])
    assert np.array_equal(one[1], one[2]) and np.array_equal(one[1], one[3])


def _write(path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def test_loader_reads_summaries_curves_and_run_folders(tmp_path) -> None:
    exp = tmp_path / "exp"
    _write(
        exp / "summary.csv",
        "task,algo,seed,steps,final_success,best_success,fresh_success\n"
        "maze,lgr2,0,300,0.7,0.8,0.59\n"
        "maze,lgr2,1,300,0.75,0.75,\n"
        'maze,"lgr2:k=3,a=1",0,300,0.2,0.4,0.19\n',
    )
    _write(exp / "maze" / "lgr2" / "seed0" / "metrics.csv", "step,eval/success_rate\n150,0.1\n300,0.7\n")
    _write(
        exp / "maze" / "lgr2+k=3+a=1" / "seed0" / "metrics.csv", "step,eval/success_rate\n150,0.0\n300,0.2\n"
    )
    runs = {(r.method, r.seed): r for r in load_runs([exp])}
    assert set(runs) == {("lgr2", 0), ("lgr2", 1), ("lgr2:k=3,a=1", 0)}
    assert runs["lgr2", 0].fresh_success == 0.59 and math.isnan(runs["lgr2", 1].fresh_success)
    assert runs["lgr2", 0].curve == exp / "maze" / "lgr2" / "seed0" / "metrics.csv"
    assert runs["lgr2", 1].curve is None
    assert runs["lgr2:k=3,a=1", 0].curve is not None
    assert method_folder("lgr2:k=3,a=1") == "lgr2+k=3+a=1" and folder_method("lgr2+k=3+a=1") == "lgr2:k=3,a=1"

    # a tree of run folders with no summary: final success is the last evaluation
    tree = tmp_path / "runs"
    _write(tree / "reach" / "sac" / "seed2" / "metrics.csv", "step,eval/success_rate\n100,0.5\n200,0.9\n")
    _write(tree / "reach" / "sac" / "seed2" / "fresh.json", '{"success_rate": 0.97, "step": 200}')
    (run,) = load_runs([tree])
    assert (run.experiment, run.task, run.method, run.seed) == ("runs", "reach", "sac", 2)
    assert (run.final_success, run.fresh_success, run.steps) == (0.9, 0.97, 200.0)

    both = load_runs([exp, tree, exp])  # a path given twice counts once
    assert len(both) == 4
    labels = set(task_labels(both).values())
    assert labels == {"exp/maze", "runs/reach"}  # two experiments: tasks are not pooled
    table = score_table(both, "final_success")
    assert table["lgr2"]["exp/maze"] == pytest.approx([0.7, 0.75])
    assert "lgr2" in score_table(both, "fresh_success") and table["sac"]["runs/reach"] == pytest.approx([0.9])

    with pytest.raises(ResultsError, match="does not exist"):
        load_runs([tmp_path / "missing"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(ResultsError, match=r"no summary\.csv"):
        load_runs([tmp_path / "empty"])


def test_the_committed_results_load() -> None:
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "results"
    runs = load_runs([root / "hier_compare_maze"])
    table = score_table(runs, "fresh_success")
    assert set(table) >= {"lgr2", "l2r", "hier", "hac", "dac", "lgr2_no_her"}
    assert all(len(x) == 3 for cells in table.values() for x in cells.values())
    assert all(r.curve is not None for r in runs)
    everything = load_runs([root])
    assert len({r.experiment for r in everything}) >= 20
    assert {r.method for r in everything if r.experiment == "hier_rphi"} == {
        "rphi_on=reached",
        "rphi_on=subgoal",
    }
