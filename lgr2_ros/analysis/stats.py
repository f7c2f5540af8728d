"""Aggregate scores with their uncertainty, after Agarwal et al. (2021), through ``rliable``.

Scores are success rates in [0, 1], one per run (seed). For each method and task:

* the interquartile mean (IQM): the mean of the middle 50 % of the runs' scores (25 % cut from
  each end, as ``scipy.stats.trim_mean(x, 0.25)`` and ``rliable.metrics.aggregate_iqm`` do);
* its stratified-bootstrap confidence interval: runs are resampled with replacement within each
  task (the strata), the statistic recomputed ``reps`` times, and the interval is the
  percentile interval of those values (``rliable.library.get_interval_estimates``);
* performance profiles: the fraction of runs scoring above each threshold tau
  (``rliable.library.create_performance_profile``), with bootstrap bands;
* the probability of improvement P(X > Y): the chance that a random run of X scores above a
  random run of Y on the same task, ties counting one half (the Mann-Whitney U statistic over
  ``n_x * n_y``), averaged over tasks (``rliable.metrics.probability_of_improvement``).

rliable draws its bootstrap indices from NumPy's global random state, so every estimate here
runs inside :func:`seeded`, which seeds that state and puts it back afterwards: the same scores,
``reps`` and ``seed`` give the same interval, whatever else was computed before. The per-cell
statistics use NumPy versions of ``aggregate_iqm`` and ``probability_of_improvement`` that
compute the same numbers without scipy's per-call overhead (the tests hold them equal), so
thousands of resamples stay fast.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

DEFAULT_REPS = 2000
DEFAULT_SEED = 0
CONFIDENCE = 0.95
TAUS = np.linspace(0.0, 1.0, 51)


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval, over ``n`` runs (or run pairs)."""

    point: float
    low: float
    high: float
    n: int

    def __str__(self) -> str:
        return f"{self.point:.2f} [{self.low:.2f}, {self.high:.2f}]"


@contextmanager
def seeded(seed: int) -> Iterator[None]:
    """NumPy's global random state seeded with ``seed`` inside, restored on the way out."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            # a resample whose scores all tie has a NaN Mann-Whitney p-value; only U is used
            warnings.simplefilter("ignore", RuntimeWarning)
            yield
    finally:
        np.random.set_state(state)


def iqm(scores: np.ndarray, axis: int | tuple[int, ...] | None = None) -> np.ndarray | float:
    """Interquartile mean: ``scipy.stats.trim_mean(scores, 0.25, axis)`` (``axis=None``: over all
    values, which is ``rliable.metrics.aggregate_iqm``); a tuple of axes is flattened first."""
    a = np.asarray(scores, dtype=float)
    if axis is None:
        a, axis = a.reshape(-1), 0
    elif isinstance(axis, tuple):
        keep = [d for d in range(a.ndim) if d not in axis]
        a = np.transpose(a, [*axis, *keep]).reshape(-1, *[a.shape[d] for d in keep])
        axis = 0
    n = a.shape[axis]
    cut = int(0.25 * n)
    s = np.sort(a, axis=axis)
    return np.take(s, np.arange(cut, n - cut), axis=axis).mean(axis=axis)


def _interval_estimates(score_dict, func, reps: int, confidence: float):
    from rliable import library

    return library.get_interval_estimates(score_dict, func, reps=reps, confidence_interval_size=confidence)


def iqm_interval(
    scores: Sequence[float] | np.ndarray,
    reps: int = DEFAULT_REPS,
    seed: int = DEFAULT_SEED,
    confidence: float = CONFIDENCE,
) -> Interval:
    """IQM of one method on one task (one score per run) with its bootstrap CI."""
    x = np.asarray(scores, dtype=float).reshape(-1, 1)
    if len(x) == 0:
        raise ValueError("no scores")
    point = float(iqm(x))
    if len(x) == 1 or np.all(x == x[0]):
        return Interval(point, point, point, len(x))  # every resample is the same
    with seeded(seed):
        est, ci = _interval_estimates({"x": x}, lambda s: np.array([iqm(s)]), reps, confidence)
    return Interval(float(est["x"][0]), float(ci["x"][0, 0]), float(ci["x"][1, 0]), len(x))


def iqm_table(
    table: Mapping[str, Mapping[str, np.ndarray]],
    reps: int = DEFAULT_REPS,
    seed: int = DEFAULT_SEED,
    confidence: float = CONFIDENCE,
) -> dict[str, dict[str, Interval]]:
    """method -> task -> IQM [CI]; every cell is bootstrapped on its own from ``seed``, so a
    cell's interval depends on its scores alone."""
    return {
        m: {t: iqm_interval(x, reps, seed, confidence) for t, x in tasks.items()}
        for m, tasks in table.items()
    }


def _poi_one(x: np.ndarray, y: np.ndarray) -> float:
    x, y = np.ravel(x)[:, None], np.ravel(y)[None, :]
    return float(((x > y).sum() + 0.5 * (x == y).sum()) / (x.size * y.size))


def probability_of_improvement(xs: Sequence[np.ndarray], ys: Sequence[np.ndarray]) -> float:
    """P(X > Y) averaged over tasks: ``xs[i]`` and ``ys[i]`` are the runs of X and Y on task i."""
    if len(xs) != len(ys) or not len(xs):
        raise ValueError("one score array of X and one of Y per task, at least one task")
    return float(np.mean([_poi_one(x, y) for x, y in zip(xs, ys, strict=True)]))


def poi_interval(
    xs: Sequence[np.ndarray],
    ys: Sequence[np.ndarray],
    reps: int = DEFAULT_REPS,
    seed: int = DEFAULT_SEED,
    confidence: float = CONFIDENCE,
) -> Interval:
    """P(X > Y) over the tasks both ran, with its CI: the runs of X and of Y are resampled
    independently within each task (rliable's StratifiedIndependentBootstrap)."""
    arrays = []
    for x, y in zip(xs, ys, strict=True):
        arrays += [np.asarray(x, dtype=float).reshape(-1, 1), np.asarray(y, dtype=float).reshape(-1, 1)]
    point = probability_of_improvement(arrays[0::2], arrays[1::2])
    n = sum(a.size * b.size for a, b in zip(arrays[0::2], arrays[1::2], strict=True))

    def func(*a: np.ndarray) -> float:
        return probability_of_improvement(a[0::2], a[1::2])

    with seeded(seed):
        _, ci = _interval_estimates({"x,y": arrays}, func, reps, confidence)
    return Interval(point, float(np.ravel(ci["x,y"])[0]), float(np.ravel(ci["x,y"])[1]), n)


def score_distribution(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Fraction of all runs and tasks with a score above each tau: ``rliable.library.
    score_distributions`` in one NumPy comparison instead of a Python call per tau."""
    return (np.asarray(scores, dtype=float)[..., None] > np.asarray(taus)).reshape(-1, len(taus)).mean(0)


def _profile_of(per_task: Sequence[np.ndarray], taus: np.ndarray) -> np.ndarray:
    """Fraction of runs above each tau, per task, averaged over tasks (the score distribution
    again when every task has as many runs)."""
    return np.mean([score_distribution(x, taus) for x in per_task], axis=0)


def performance_profiles(
    table: Mapping[str, Mapping[str, np.ndarray]],
    taus: np.ndarray = TAUS,
    tasks: Sequence[str] | None = None,
    reps: int = DEFAULT_REPS,
    seed: int = DEFAULT_SEED,
    confidence: float = CONFIDENCE,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """method -> profile over ``taus`` (fraction of runs with score > tau) and its (2, len(taus))
    band. Over ``tasks`` (each method must have them all) or else each method's own tasks.

    A method with as many runs on every task goes through ``create_performance_profile``
    with its (runs x tasks) matrix; one with uneven run counts is resampled task by task
    (rliable's independent bootstrap) and its tasks weigh equally."""
    from rliable import library

    taus = np.asarray(taus, dtype=float)
    profiles, cis = {}, {}
    for method, cells in table.items():
        chosen = [np.asarray(cells[t], dtype=float) for t in (tasks if tasks is not None else cells)]
        with seeded(seed):
            if len({len(x) for x in chosen}) == 1:
                matrix = np.stack(chosen, axis=1)
                prof, ci = library.create_performance_profile(
                    {method: matrix},
                    taus,
                    custom_profile_func=score_distribution,
                    reps=reps,
                    confidence_interval_size=confidence,
                )
            else:
                arrays = [x.reshape(-1, 1) for x in chosen]
                prof, ci = _interval_estimates(
                    {method: arrays}, lambda *a: _profile_of(a, taus), reps, confidence
                )
        profiles[method], cis[method] = np.asarray(prof[method], float), np.asarray(ci[method], float)
    return profiles, cis


def shared_tasks(table: Mapping[str, Mapping[str, np.ndarray]], methods: Sequence[str]) -> list[str]:
    """The tasks every one of ``methods`` has scores on, sorted."""
    sets = [set(table[m]) for m in methods if m in table]
    return sorted(set.intersection(*sets)) if sets else []


def improvement_over(
    table: Mapping[str, Mapping[str, np.ndarray]],
    reference: str,
    reps: int = DEFAULT_REPS,
    seed: int = DEFAULT_SEED,
    confidence: float = CONFIDENCE,
) -> dict[str, tuple[list[str], Interval, dict[str, float]]]:
    """baseline -> (the tasks it shares with ``reference``, P(reference > baseline) over them
    with its CI, and the per-task point values), for every baseline sharing a task."""
    out = {}
    mine = table.get(reference, {})
    for method, cells in table.items():
        if method == reference:
            continue
        tasks = sorted(set(mine) & set(cells))
        if not tasks:
            continue
        xs, ys = [mine[t] for t in tasks], [cells[t] for t in tasks]
        per_task = {t: probability_of_improvement([mine[t]], [cells[t]]) for t in tasks}
        out[method] = (tasks, poi_interval(xs, ys, reps, seed, confidence), per_task)
    return out


def curve_band(
    curves: Sequence[tuple[np.ndarray, np.ndarray]],
    reps: int = DEFAULT_REPS,
    seed: int = DEFAULT_SEED,
    confidence: float = CONFIDENCE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Steps every run evaluated at, and the IQM over runs at each with its bootstrap band
    (rliable's sample-efficiency curve: scores of shape runs x 1 task x steps)."""
    if not curves:
        raise ValueError("no curves")
    common = curves[0][0]
    for steps, _ in curves[1:]:
        common = np.intersect1d(common, steps)
    if not len(common):
        return common, common, common, common
    values = np.stack([v[np.searchsorted(s, common)] for s, v in curves])[:, None, :]
    point = np.asarray(iqm(values, axis=(0, 1)), dtype=float)
    if len(curves) == 1:
        return common, point, point, point
    with seeded(seed):
        _, ci = _interval_estimates({"c": values}, lambda s: iqm(s, axis=(0, 1)), reps, confidence)
    return common, point, np.asarray(ci["c"][0], float), np.asarray(ci["c"][1], float)
