"""The report's figures, drawn with matplotlib's Agg canvas (no pyplot state) into PNG bytes."""

from __future__ import annotations

import io
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from lgr2_ros.analysis.stats import Interval

FEW_POINTS = 25  # a curve with at most this many evaluations gets a marker at each


@dataclass(frozen=True)
class CurveBand:
    """IQM over runs at each evaluation step, with its bootstrap band."""

    steps: np.ndarray
    point: np.ndarray
    low: np.ndarray
    high: np.ndarray
    runs: int


@dataclass(frozen=True)
class FinalPoint:
    """Only the final score is known (no metrics.csv): IQM [CI] at the run's last step."""

    steps: float
    interval: Interval


def method_colors(methods: Sequence[str]) -> dict[str, tuple]:
    """A colour per method, stable for a given list (tab10, then tab20 past ten methods)."""
    from matplotlib import colormaps

    cmap = colormaps["tab10" if len(methods) <= 10 else "tab20"]
    return {m: cmap(i % cmap.N) for i, m in enumerate(methods)}


def figure(width: float, height: float):
    """A figure on its own Agg canvas (no pyplot state: safe in threads and Ray workers)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _legend(ax, count: int) -> None:
    if count > 8:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    else:
        ax.legend(loc="best", fontsize=7)


def curves_png(
    task: str,
    series: Mapping[str, CurveBand | FinalPoint],
    colors: Mapping[str, tuple],
    ylabel: str = "success rate (IQM over seeds)",
) -> bytes:
    """Success over environment steps on one task: per method the IQM over its runs with a 95 %
    band (a marker with an error bar where only the final score is known)."""
    wide = len(series) > 8
    fig = figure(8.6 if wide else 6.4, 3.8)
    ax = fig.add_subplot(1, 1, 1)
    for method, s in series.items():
        color = colors.get(method)
        if isinstance(s, CurveBand):
            few = len(s.steps) <= FEW_POINTS
            label = f"{method} ({s.runs} run{'s' if s.runs != 1 else ''})"
            ax.plot(s.steps, s.point, color=color, marker="o" if few else None, ms=3, lw=1.6, label=label)
            if len(s.steps) == 1:
                err = [[s.point[0] - s.low[0]], [s.high[0] - s.point[0]]]
                ax.errorbar(s.steps, s.point, yerr=err, fmt="none", ecolor=color, capsize=4)
            else:
                ax.fill_between(s.steps, s.low, s.high, color=color, alpha=0.2, lw=0)
        else:
            iv = s.interval
            err = [[iv.point - iv.low], [iv.high - iv.point]]
            ax.errorbar(
                [s.steps], [iv.point], yerr=err, fmt="s", color=color, capsize=4, ms=5,
                label=f"{method} (final only, {iv.n} run{'s' if iv.n != 1 else ''})",
            )  # fmt: skip
    ax.set_xlabel("environment steps")
    ax.set_ylabel(ylabel)
    ax.set_ylim(-0.04, 1.04)
    ax.set_title(textwrap.fill(task, 70), fontsize=10)
    ax.grid(alpha=0.3)
    _legend(ax, len(series))
    fig.tight_layout()
    return png(fig)


def profile_png(
    profiles: Mapping[str, np.ndarray],
    cis: Mapping[str, np.ndarray],
    taus: np.ndarray,
    colors: Mapping[str, tuple],
    title: str,
) -> bytes:
    """rliable's performance-profile plot: fraction of runs with score > tau, 95 % bands."""
    from rliable import plot_utils

    wide = len(profiles) > 8
    fig = figure(8.6 if wide else 6.4, 3.8)
    ax = fig.add_subplot(1, 1, 1)
    plot_utils.plot_performance_profiles(
        dict(profiles),
        taus,
        performance_profile_cis=dict(cis),
        colors={m: colors[m] for m in profiles},
        ax=ax,
        xlabel=r"success rate $\tau$",
        ylabel=r"fraction of runs with score $> \tau$",
        labelsize="medium",
        ticklabelsize="small",
    )
    ax.set_title(textwrap.fill(title, 80), fontsize=10)
    _legend(ax, len(profiles))
    fig.tight_layout()
    return png(fig)
