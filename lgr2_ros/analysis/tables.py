"""Markdown tables of IQM [95 % CI] from committed results folders.

A *setting* is one experiment folder holding a ``summary.csv`` (one task, a method x seed grid,
as ``benchmarks/hier_compare.py`` writes it). For every method of a setting the tables give:

* the number of runs (seeds);
* the IQM of the final success (the trainer's last evaluation, 20 episodes at the budget) and
  of the fresh-episode success (``lgr2 evaluate`` on 100 held-out episodes), each with its
  stratified-bootstrap 95 % CI (:func:`lgr2_ros.analysis.stats.iqm_interval`);
* P(reference > method) with its 95 % CI on both scores, over the runs of this setting alone
  (:func:`lgr2_ros.analysis.stats.poi_interval`), for every method but the reference.

Every estimate starts from the same bootstrap seed and number of resamples, so the same CSV
gives the same table byte for byte; each number is rounded once, to two decimals, when the cell
is written. With three seeds the IQM cuts nothing and equals the mean; what it adds is the
interval. :func:`overview_table` puts several settings in one table (the README's),
:func:`setting_table` gives one setting with the per-seed values (the docs'), and
:func:`diagnostics_table` the training figures of the same runs (best evaluation and first
evaluation >= 0.8 per seed, means of final distance, steps/s, subgoal distance, reward drift).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from lgr2_ros.analysis import stats
from lgr2_ros.analysis.runs import ResultsError, Run, load_runs

REFERENCE = "lgr2"
MISSING = "—"
GOAL = 0.8  # the success level whose first evaluation the diagnostics give


@dataclass(frozen=True)
class Setting:
    """One results folder (or several of one task, whose methods differ) shown as a group of
    rows.

    ``methods`` picks the rows and their order (default: every method, in ``summary.csv``
    order); ``labels`` maps a method to its row's markdown label (default :func:`label`)."""

    name: str
    folder: Path | tuple[Path, ...]
    methods: tuple[str, ...] | None = None
    labels: Mapping[str, str] = field(default_factory=dict)

    def label(self, method: str) -> str:
        return self.labels.get(method, label(method))

    @property
    def folders(self) -> tuple[Path, ...]:
        return self.folder if isinstance(self.folder, tuple) else (self.folder,)

    @property
    def where(self) -> str:
        return ", ".join(str(f) for f in self.folders)


@dataclass(frozen=True)
class Row:
    """One method of one setting: its scores per seed and their estimates."""

    method: str
    label: str
    seeds: tuple[int, ...]
    final: tuple[float, ...]  # per seed, seed order; NaN where a run has none
    fresh: tuple[float, ...]
    steps: float
    final_iqm: stats.Interval | None
    fresh_iqm: stats.Interval | None
    final_poi: stats.Interval | None  # P(reference > method); None for the reference itself
    fresh_poi: stats.Interval | None


def label(method: str) -> str:
    """``lgr2`` -> ```lgr2```; a variant ``lgr2:a=1,b=2`` -> ```lgr2`, `a=1`, `b=2```."""
    head, _, rest = method.partition(":")
    return ", ".join(f"`{part}`" for part in [head, *(rest.split(",") if rest else [])])


def kilo(step: float) -> str:
    """A step count as the docs write it: 300150 -> ``300k``."""
    return f"{int(step) // 1000}k"


def _finite(values: Sequence[float]) -> tuple[float, ...]:
    return tuple(v for v in values if math.isfinite(v))


@lru_cache(maxsize=4096)
def _iqm(scores: tuple[float, ...], reps: int, seed: int) -> stats.Interval:
    return stats.iqm_interval(np.array(scores), reps=reps, seed=seed)


@lru_cache(maxsize=4096)
def _poi(x: tuple[float, ...], y: tuple[float, ...], reps: int, seed: int) -> stats.Interval:
    if min(x) > max(y) or max(x) < min(y) or len(set(x) | set(y)) == 1:
        # every run of one above every run of the other (or all tied): every resample gives the
        # same P, so the percentile interval is that point, which the bootstrap would also return
        point = stats.probability_of_improvement([np.array(x)], [np.array(y)])
        return stats.Interval(point, point, point, len(x) * len(y))
    return stats.poi_interval([np.array(x)], [np.array(y)], reps=reps, seed=seed)


def iqm_cell(interval: stats.Interval | None) -> str:
    """``0.72 [0.70, 0.75]``; a single run has no interval: ``0.20 (1 run)``."""
    if interval is None:
        return MISSING
    if interval.n == 1:
        return f"{interval.point:.2f} (1 run)"
    return f"{interval.point:.2f} [{interval.low:.2f}, {interval.high:.2f}]"


def _per_seed(values: Sequence[float]) -> str:
    return " / ".join(f"{v:.2f}" if math.isfinite(v) else MISSING for v in values)


def setting_runs(setting: Setting) -> list[Run]:
    """The runs of a setting's folder, one task only (ResultsError otherwise)."""
    runs = load_runs(list(setting.folders))
    tasks = {r.task for r in runs}
    if len(tasks) != 1:
        raise ResultsError(
            f"{setting.where}: {len(tasks)} tasks ({', '.join(sorted(tasks))}); a setting has one"
        )
    return runs


def rows(
    setting: Setting,
    reference: str = REFERENCE,
    reps: int = stats.DEFAULT_REPS,
    seed: int = stats.DEFAULT_SEED,
) -> list[Row]:
    """One :class:`Row` per method of ``setting``, in the setting's order."""
    by_method: dict[str, list[Run]] = {}
    for run in setting_runs(setting):
        by_method.setdefault(run.method, []).append(run)
    chosen = list(setting.methods) if setting.methods is not None else list(by_method)
    missing = [m for m in chosen if m not in by_method]
    if missing:
        raise ResultsError(f"{setting.where}: no runs of {', '.join(missing)}")
    ref = sorted(by_method.get(reference, []), key=lambda r: r.seed)
    ref_final = _finite([r.final_success for r in ref])
    ref_fresh = _finite([r.fresh_success for r in ref])
    out = []
    for method in chosen:
        runs = sorted(by_method[method], key=lambda r: r.seed)
        final = tuple(r.final_success for r in runs)
        fresh = tuple(r.fresh_success for r in runs)
        f_final, f_fresh = _finite(final), _finite(fresh)
        other = method != reference
        out.append(
            Row(
                method=method,
                label=setting.label(method),
                seeds=tuple(r.seed for r in runs),
                final=final,
                fresh=fresh,
                steps=max(r.steps for r in runs),
                final_iqm=_iqm(f_final, reps, seed) if f_final else None,
                fresh_iqm=_iqm(f_fresh, reps, seed) if f_fresh else None,
                final_poi=_poi(ref_final, f_final, reps, seed) if other and ref_final and f_final else None,
                fresh_poi=_poi(ref_fresh, f_fresh, reps, seed) if other and ref_fresh and f_fresh else None,
            )
        )
    return out


def _seeds_cell(row: Row) -> str:
    n_final, n_fresh = len(_finite(row.final)), len(_finite(row.fresh))
    if n_fresh and n_fresh != n_final:
        return f"{n_final} ({n_fresh} fresh)"
    return str(n_final)


def _poi_cell(row: Row, interval: stats.Interval | None, reference: str) -> str:
    if row.method == reference:
        return MISSING
    return MISSING if interval is None else f"{interval.point:.2f} [{interval.low:.2f}, {interval.high:.2f}]"


def _table(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return "\n".join(lines) + "\n"


def overview_table(
    settings: Sequence[Setting],
    reference: str = REFERENCE,
    reps: int = stats.DEFAULT_REPS,
    seed: int = stats.DEFAULT_SEED,
    per_seed: bool = False,
    poi: bool = True,
) -> str:
    """Several settings in one table: a group of rows each, the setting named on its first row;
    ``per_seed`` adds the per-seed values beside each IQM. P(reference > method) compares the
    runs of one setting only; ``poi=False`` leaves those columns out."""
    header = ["setting", "method", "seeds", "final success, IQM [95 % CI]"]
    header += ["final per seed"] if per_seed else []
    header += ["fresh-episode success, IQM [95 % CI]"]
    header += ["fresh per seed"] if per_seed else []
    header += [f"P(`{reference}` > method), final", f"P(`{reference}` > method), fresh"] if poi else []
    body = []
    for setting in settings:
        for i, row in enumerate(rows(setting, reference, reps, seed)):
            cells = [setting.name if i == 0 else "", row.label, _seeds_cell(row), iqm_cell(row.final_iqm)]
            cells += [_per_seed(row.final)] if per_seed else []
            cells += [iqm_cell(row.fresh_iqm)]
            cells += [_per_seed(row.fresh)] if per_seed else []
            if poi:
                cells += [_poi_cell(row, row.final_poi, reference), _poi_cell(row, row.fresh_poi, reference)]
            body.append(cells)
    return _table(header, body)


def setting_table(
    setting: Setting,
    reference: str = REFERENCE,
    reps: int = stats.DEFAULT_REPS,
    seed: int = stats.DEFAULT_SEED,
) -> str:
    """One setting with the per-seed values beside each IQM; the fresh-episode columns only
    where some run has a fresh-episode success."""
    table = rows(setting, reference, reps, seed)
    steps = kilo(max(r.steps for r in table))
    fresh = any(_finite(r.fresh) for r in table)
    header = ["method", "seeds", f"final success at {steps}, IQM [95 % CI]", "final per seed"]
    if fresh:
        header += ["fresh-episode success, IQM [95 % CI]", "fresh per seed"]
    header += [f"P(`{reference}` > method), final"]
    if fresh:
        header += [f"P(`{reference}` > method), fresh"]
    body = []
    for row in table:
        cells = [row.label, _seeds_cell(row), iqm_cell(row.final_iqm), _per_seed(row.final)]
        if fresh:
            cells += [iqm_cell(row.fresh_iqm), _per_seed(row.fresh)]
        cells += [_poi_cell(row, row.final_poi, reference)]
        if fresh:
            cells += [_poi_cell(row, row.fresh_poi, reference)]
        body.append(cells)
    return _table(header, body)


def _summary_rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "summary.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def _mean(runs: Sequence[dict[str, str]], key: str, fmt: str, unit: str = "") -> str:
    values = [float(r[key]) for r in runs if (r.get(key) or "").strip()]
    return f"{np.mean(values):{fmt}}{unit}" if values else ""


def diagnostics_table(setting: Setting) -> str:
    """The training figures of a setting's runs: best evaluation and first evaluation >= 0.8
    per seed (seed order), and the means over seeds of the final block- or gripper-goal
    distance, steps/s, subgoal distance and higher-level reward drift (blank where a method
    does not have them)."""
    grouped: dict[str, list[dict[str, str]]] = {}
    for row in (r for folder in setting.folders for r in _summary_rows(folder)):
        grouped.setdefault(row["algo"], []).append(row)
    chosen = list(setting.methods) if setting.methods is not None else list(grouped)
    missing = [m for m in chosen if m not in grouped]
    if missing:
        raise ResultsError(f"{setting.where}: no runs of {', '.join(missing)}")
    first = f"first_step_success_ge_{GOAL}"
    header = (
        "method",
        "best evaluation per seed",
        f"first evaluation >= {GOAL}",
        "final distance (m)",
        "steps/s",
        "subgoal distance",
        "reward drift",
    )
    body = []
    for method in chosen:
        runs = sorted(grouped[method], key=lambda r: int(float(r["seed"])))
        body.append(
            (
                setting.label(method),
                _per_seed([float(r.get("best_success") or "nan") for r in runs]),
                " / ".join(kilo(float(r[first])) if (r.get(first) or "").strip() else "never" for r in runs),
                _mean(runs, "final_distance", ".3f"),
                _mean(runs, "steps_per_s", ".0f"),
                _mean(runs, "subgoal_distance", ".3f", " m"),
                _mean(runs, "hi_reward_drift", ".3f"),
            )
        )
    return _table(header, body)
