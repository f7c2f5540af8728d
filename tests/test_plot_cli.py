"""`lgr2 plot` as a user sees it: PNG pixels where the evaluations are, one-line errors otherwise."""

from __future__ import annotations

import argparse
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib.colors import to_rgb

from lgr2_ros.cli import main
from lgr2_ros.cli import plot as plot_cli

METRIC = "eval/success_rate"
FIRST_COLOUR = np.array(to_rgb(matplotlib.rcParams["axes.prop_cycle"].by_key()["color"][0]))


def _run(tmp_path, steps, values, name: str = "lgr2") -> str:
    folder = tmp_path / "runs" / name / "seed0"
    folder.mkdir(parents=True)
    lines = ["step,episodes,eval/success_rate"] + [
        f"{s},{i},{'' if v is None else v}" for i, (s, v) in enumerate(zip(steps, values, strict=True))
    ]
    (folder / "metrics.csv").write_text("\n".join(lines) + "\n")
    return str(folder)


def _png_pixels(path) -> np.ndarray:
    return mpimg.imread(path)[..., :3]  # rows from the top, RGB floats


def _pixel_of(fig, ax, x: float, y: float) -> tuple[int, int]:
    """(row, column) in the saved PNG of the data point (x, y)."""
    fig.canvas.draw()
    px, py = ax.transData.transform((x, y))
    height = fig.get_figheight() * fig.dpi
    return int(np.rint(height - py)), int(np.rint(px))


def _colour_near(img: np.ndarray, row: int, col: int, colour: np.ndarray, radius: int = 1) -> bool:
    patch = img[row - radius : row + radius + 1, col - radius : col + radius + 1]
    return bool((np.abs(patch - colour).max(axis=-1) < 0.08).any())


def _render(runs: list[str], tmp_path):
    """The CLI's PNG and, from the same code, the figure to locate data points in it."""
    png = tmp_path / "out.png"
    assert main(["plot", *runs, "--out", str(png)]) == 0
    fig = plot_cli.render(plot_cli.read_groups(runs, METRIC), METRIC, None)
    return _png_pixels(png), fig, fig.axes[0]


def test_a_run_with_one_evaluation_row_is_a_visible_marker(tmp_path) -> None:
    img, fig, ax = _render([_run(tmp_path, [15000], [0.5])], tmp_path)
    row, col = _pixel_of(fig, ax, 15000, 0.5)
    assert _colour_near(img, row, col, FIRST_COLOUR)
    # a marker, not a hairline: the colour fills a few pixels around the point in every direction
    for dr, dc in ((-3, 0), (3, 0), (0, -3), (0, 3)):
        assert _colour_near(img, row + dr, col + dc, FIRST_COLOUR, radius=0), (dr, dc)


def test_a_curve_of_few_points_has_a_marker_at_each(tmp_path) -> None:
    steps = [10000, 20000, 30000]
    img, fig, ax = _render([_run(tmp_path, steps, [0.5, 0.5, 0.5])], tmp_path)
    for step in steps:
        row, col = _pixel_of(fig, ax, step, 0.5)
        # 3 px above a flat line is off the line itself: only a marker puts the colour there
        assert _colour_near(img, row - 3, col, FIRST_COLOUR, radius=0), step
    row, col = _pixel_of(fig, ax, 15000, 0.5)  # between two evaluations: the line, no marker
    assert not _colour_near(img, row - 3, col, FIRST_COLOUR, radius=0)


def test_a_long_curve_is_a_plain_line(tmp_path) -> None:
    steps = list(range(1000, 1000 * (plot_cli.FEW_POINTS + 10), 1000))
    run = _run(tmp_path, steps, [0.5] * len(steps))
    fig = plot_cli.render(plot_cli.read_groups([run], METRIC), METRIC, None)
    assert fig.axes[0].lines[0].get_marker() in ("None", "", None)


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


def test_a_run_with_nothing_to_draw_is_one_line_and_a_failure(tmp_path, capsys) -> None:
    run = _run(tmp_path, [1000, 2000], [None, None])
    assert main(["plot", run, "--out", str(tmp_path / "x.png")]) == 1
    assert "no 'eval/success_rate' values" in _one_line_error(capsys)
    assert not (tmp_path / "x.png").exists()


def test_seeds_that_share_no_step_are_nothing_to_draw(tmp_path, capsys) -> None:
    a = _run(tmp_path / "a", [1000], [0.5])
    b = tmp_path / "a" / "runs" / "lgr2" / "seed1"
    b.mkdir()
    (b / "metrics.csv").write_text("step,eval/success_rate\n2000,0.5\n")
    assert main(["plot", a, str(b), "--out", str(tmp_path / "x.png")]) == 1
    assert "share no evaluation step" in _one_line_error(capsys)


@pytest.mark.parametrize("what", ["folder", "folder without metrics.csv", "csv"])
def test_a_missing_run_is_one_line_and_exit_2(tmp_path, capsys, what) -> None:
    target = {
        "folder": tmp_path / "runs" / "doesnotexist",
        "folder without metrics.csv": tmp_path,
        "csv": tmp_path / "nope.csv",
    }[what]
    assert main(["plot", str(target), "--out", str(tmp_path / "x.png")]) == 2
    assert str(target) in _one_line_error(capsys)


def test_the_command_itself_prints_no_traceback(tmp_path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "lgr2_ros.cli", "plot", "runs/doesnotexist", "--out", str(tmp_path / "x.png")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "runs/doesnotexist" in r.stderr and "Traceback" not in r.stderr


def test_run_returns_the_status_instead_of_raising(tmp_path, capsys) -> None:
    args = argparse.Namespace(
        runs=[str(tmp_path / "gone")], out=str(tmp_path / "x.png"), metric=METRIC, title=None
    )
    assert plot_cli.run(args) == 2
    _one_line_error(capsys)
