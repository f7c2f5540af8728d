"""The results page: tables of IQM [95 % CI], success curves, performance profiles, the
probability of improvement, and rollout videos and bag top views handed in by the caller."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from lgr2_ros.analysis import figures, html, stats
from lgr2_ros.analysis.runs import SCORE_LABELS, SCORES, Run, read_curve, score_table, task_labels

REFERENCE = "lgr2"
BAG_WIDTH = 600  # pixels the bag's top view is shown at
CITATION = (
    "R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare: Deep Reinforcement "
    "Learning at the Edge of the Statistical Precipice. NeurIPS 2021 (arXiv:2108.13411)."
)


@dataclass
class Rollout:
    """One shipped policy's card: a video of an episode, and beside it a bag's top view."""

    title: str
    caption: str = ""
    video: bytes | None = None
    video_mime: str = "video/mp4"
    width: int | None = None
    image: bytes | None = None
    image_caption: str = ""


@dataclass
class ReportOptions:
    reference: str = REFERENCE
    reps: int = stats.DEFAULT_REPS
    seed: int = stats.DEFAULT_SEED
    confidence: float = stats.CONFIDENCE
    title: str = "LGR2 results"
    sources: Sequence[str] = field(default_factory=list)


def _progress(items: Iterable, desc: str):
    return items


def _anchor(task: str) -> str:
    return "task-" + "".join(c if c.isalnum() else "-" for c in task)


def _fmt(iv: stats.Interval | None) -> str:
    return "—" if iv is None else str(iv)


def _methods_in_order(methods: Iterable[str], reference: str) -> list[str]:
    ms = sorted(set(methods))
    return ([reference] if reference in ms else []) + [m for m in ms if m != reference]


def _curve_series(
    runs: list[Run], task: str, labels: dict[Run, str], cells: dict[str, dict[str, stats.Interval]], opts
) -> dict[str, figures.CurveBand | figures.FinalPoint]:
    by_method: dict[str, list[Run]] = {}
    for r in runs:
        if labels[r] == task:
            by_method.setdefault(r.method, []).append(r)
    series: dict[str, figures.CurveBand | figures.FinalPoint] = {}
    for method in _methods_in_order(by_method, opts.reference):
        rs = sorted(by_method[method], key=lambda r: r.seed)
        curves = [read_curve(r.curve) for r in rs if r.curve is not None]
        curves = [c for c in curves if len(c[0])]
        if curves and len(curves) == len(rs):
            steps, point, low, high = stats.curve_band(curves, opts.reps, opts.seed, opts.confidence)
            if len(steps):
                series[method] = figures.CurveBand(steps, point, low, high, len(curves))
                continue
        iv = cells.get(method, {}).get(task)
        steps = [r.steps for r in rs if math.isfinite(r.steps)]
        if iv is not None and steps:
            series[method] = figures.FinalPoint(float(np.median(steps)), iv)
    return series


def _results_section(
    runs: list[Run],
    tables: dict[str, dict[str, np.ndarray]],
    cells: dict[str, dict[str, dict[str, stats.Interval]]],
    poi: dict[str, dict],
    colors: dict[str, tuple],
    opts: ReportOptions,
    progress: Callable,
) -> list:
    labels = task_labels(runs)
    tasks = sorted(set(labels.values()))
    out: list = [
        html.tag("h2", "Results per task", id="results"),
        html.tag(
            "p",
            f"IQM [{opts.confidence:.0%} CI] of the runs' success rates; the interval is a "
            f"stratified bootstrap over seeds ({opts.reps} resamples, seed {opts.seed}). "
            f"P({opts.reference} > method) is the probability that a run of {opts.reference} "
            "scores above a run of the method on this task (ties count one half).",
            class_="note",
        ),
    ]
    for task in progress(tasks, desc="tasks"):
        methods = _methods_in_order([r.method for r in runs if labels[r] == task], opts.reference)
        rows, classes = [], []
        for m in methods:
            n = sum(1 for r in runs if labels[r] == task and r.method == m)
            row = [m, n]
            for score in SCORES:
                row.append(_fmt(cells[score].get(m, {}).get(task)))
            for score in SCORES:
                per_task = poi[score].get(m, (None, None, {}))[2]
                row.append(f"{per_task[task]:.2f}" if task in per_task else "—")
            rows.append(row)
            classes.append("ref" if m == opts.reference else None)
        headers = ["method", "runs"]
        headers += [f"{SCORE_LABELS[s]}: IQM [CI]" for s in SCORES]
        headers += [f"P({opts.reference} > method), {SCORE_LABELS[s]}" for s in SCORES]
        series = _curve_series(runs, task, labels, cells["final_success"], opts)
        out += [
            html.tag("h3", task, id=_anchor(task)),
            html.table(headers, rows, numeric=[False, True, True, True, True, True], row_classes=classes),
        ]
        if series:
            png = figures.curves_png(task, series, colors)
            out.append(
                html.image(
                    png,
                    f"success curves on {task}",
                    "Evaluation success over training steps: IQM over seeds at each evaluation, "
                    f"shaded {opts.confidence:.0%} bootstrap band (a square with an error bar: "
                    "only the final score is recorded).",
                )
            )
    return out


def _profile_section(tables, colors, opts: ReportOptions) -> list:
    out: list = [html.tag("h2", "Performance profiles", id="profiles")]
    for score in SCORES:
        table = tables[score]
        if not table:
            continue
        methods = _methods_in_order(table, opts.reference)
        shared = stats.shared_tasks(table, methods)
        if shared:
            scope = f"over the {len(shared)} task(s) every method ran"
            tasks = shared
        else:
            scope = "over each method's own tasks (no task is shared by all)"
            tasks = None
        ordered = {m: table[m] for m in methods}
        profiles, cis = stats.performance_profiles(
            ordered, stats.TAUS, tasks, opts.reps, opts.seed, opts.confidence
        )
        title = f"{SCORE_LABELS[score]}: fraction of runs above tau, {scope}"
        png = figures.profile_png(profiles, cis, stats.TAUS, colors, title)
        out.append(
            html.image(
                png,
                f"performance profile, {SCORE_LABELS[score]}",
                f"Score distribution: for each threshold tau, the fraction of runs whose "
                f"{SCORE_LABELS[score]} exceeds tau ({opts.confidence:.0%} stratified bootstrap "
                "band); a curve above another is better at every threshold. Tasks weigh equally.",
            )
        )
    return out


def _poi_section(poi, opts: ReportOptions) -> list:
    out: list = [
        html.tag("h2", f"Probability of improvement of {opts.reference}", id="improvement"),
        html.tag(
            "p",
            f"P({opts.reference} > baseline): over the tasks both ran, the chance that a random run "
            f"of {opts.reference} scores above a random run of the baseline on the same task (ties "
            "one half), averaged over those tasks; the CI resamples each method's runs "
            "independently within each task. Above 0.5 with the whole interval above 0.5: an "
            "improvement the seeds support.",
            class_="note",
        ),
    ]
    rows = []
    for score in SCORES:
        for method, (tasks, iv, _) in poi[score].items():
            rows.append([SCORE_LABELS[score], method, len(tasks), str(iv), ", ".join(tasks)])
    if rows:
        out.append(
            html.table(["score", "baseline", "tasks", "P [CI]", "shared tasks"], rows, [0, 0, 1, 1, 0])
        )
    else:
        out.append(html.tag("p", f"No baseline shares a task with {opts.reference}.", class_="note"))
    return out


def _rollout_section(rollouts: Sequence[Rollout]) -> list:
    if not rollouts:
        return []
    cards = []
    for r in rollouts:
        media = []
        if r.video is not None:
            media.append(
                html.tag(
                    "figure",
                    html.join(
                        [
                            html.video(r.video, r.video_mime, r.title, r.width),
                            html.tag("figcaption", r.caption),
                        ]
                    ),
                    style=f"max-width: {max(r.width or 0, 240)}px",
                )
            )
        if r.image is not None:
            media.append(html.image(r.image, f"bag top view, {r.title}", r.image_caption, width=BAG_WIDTH))
        cards.append(
            html.tag(
                "div",
                html.join([html.tag("h3", r.title), html.tag("div", html.join(media), class_="media")]),
                class_="card",
            )
        )
    return [html.tag("h2", "Policies", id="policies"), html.tag("div", html.join(cards), class_="cards")]


def _contents(tasks: Sequence[str], rollouts: bool, reference: str) -> html.Markup:
    links = [("#results", "Results per task"), ("#profiles", "Performance profiles")]
    links.append(("#improvement", f"Probability of improvement of {reference}"))
    if rollouts:
        links.append(("#policies", "Policies"))
    items = [html.tag("li", html.tag("a", text, href=href)) for href, text in links]
    task_links = html.join(html.join([html.tag("a", t, href=f"#{_anchor(t)}"), " "]) for t in tasks)
    return html.tag(
        "nav", html.join([html.tag("ul", html.join(items)), html.tag("p", task_links, class_="meta")])
    )


def build_report(
    runs: list[Run],
    rollouts: Sequence[Rollout] = (),
    options: ReportOptions | None = None,
    progress: Callable = _progress,
) -> str:
    """The page as one HTML string. ``progress(iterable, desc=...)`` wraps the slow loops (a
    tqdm bar, for one)."""
    opts = options or ReportOptions()
    tables = {s: score_table(runs, s) for s in SCORES}
    cells = {
        s: {
            m: {t: stats.iqm_interval(x, opts.reps, opts.seed, opts.confidence) for t, x in tasks.items()}
            for m, tasks in progress(list(tables[s].items()), desc=f"IQM {SCORE_LABELS[s]}")
        }
        for s in SCORES
    }
    poi = {
        s: stats.improvement_over(tables[s], opts.reference, opts.reps, opts.seed, opts.confidence)
        for s in SCORES
    }
    colors = figures.method_colors(_methods_in_order({r.method for r in runs}, opts.reference))
    head = [
        html.tag("h1", opts.title),
        html.tag(
            "p",
            f"{len(runs)} runs of {len({r.method for r in runs})} methods on "
            f"{len(set(task_labels(runs).values()))} task(s)"
            + (f", from {', '.join(opts.sources)}" if opts.sources else "")
            + ". Statistics after Agarwal et al. (2021) with rliable: interquartile mean (IQM), "
            "stratified bootstrap confidence intervals, performance profiles and the "
            "probability of improvement.",
            class_="meta",
        ),
    ]
    body = [*head, _contents(sorted(set(task_labels(runs).values())), bool(rollouts), opts.reference)]
    body += _results_section(runs, tables, cells, poi, colors, opts, progress)
    body += _profile_section(tables, colors, opts)
    body += _poi_section(poi, opts)
    body += _rollout_section(rollouts)
    body.append(html.tag("p", html.join(["Reference: ", CITATION]), class_="note"))
    return html.page(opts.title, body)
