"""The bag report on bags written here (no ROS graph): episodes survive the topics' arrival order."""

from __future__ import annotations

import json

import numpy as np
import pytest
from bags import DT, T0, Bag

from lgr2_msgs_py import names
from lgr2_ros.bagio.report import read_bag

GOAL = (0.10, 0.20, 0.30)


def _episode(bag: Bag, index: int, start: int, path, reward_params_late: bool) -> int:
    if not reward_params_late:
        bag.reward_params(GOAL)
    bag.status(
        "episode_start",
        episode=index,
        start_ns=start,
        task="reach",
        goal=",".join(f"{v:.6f}" for v in GOAL),
        tolerance=0.05,
    )
    if reward_params_late:
        bag.reward_params(GOAL)
    for i, xyz in enumerate(path):
        bag.ee(start + i * DT, xyz)
        bag.command(start + i * DT, (0.1 * i, 0.0, 0.0, 0.0))
    end = start + (len(path) - 1) * DT
    bag.status("episode_end", episode=index, start_ns=start, end_ns=end, success=True)
    return end


@pytest.mark.parametrize("late", [False, True])
def test_every_announced_episode_is_replayed_whatever_order_its_topics_arrived_in(tmp_path, late) -> None:
    bag = Bag(tmp_path / "bag")
    far, near = (0.5, 0.5, 0.5), (0.11, 0.2, 0.3)
    end = _episode(bag, 0, T0, [far, far, near], reward_params_late=late)
    _episode(bag, 1, end + DT, [far, near], reward_params_late=late)
    bag.rec.close()

    contents = read_bag(tmp_path / "bag")
    assert [e.index for e in contents.episodes] == [0, 1]
    assert [e.metrics["time_to_success_s"] for e in contents.episodes] == pytest.approx([0.08, 0.04])
    assert contents.summary["episodes"] == 2 and contents.summary["success_rate"] == 1.0
    assert contents.episodes[0].data.goal == pytest.approx(GOAL)
    assert contents.episodes[0].metrics["ticks"] == 3


PICK_GOAL = (1.35, 0.80, 0.55)


def _pick_episode(bag: Bag, index: int, start: int, task: str = "pick_place", goal=PICK_GOAL) -> int:
    """The gripper goes down to a block, lifts it to the goal; the block follows from tick 3 on."""
    bag.status(
        "episode_start",
        episode=index,
        start_ns=start,
        task=task,
        goal=",".join(f"{v:.6f}" for v in goal),
        tolerance=0.05,
    )
    block0 = np.array([1.25, 0.70, 0.42])
    ee = [np.array([1.30, 0.75, 0.50]), np.array([1.27, 0.72, 0.45]), block0]
    ee += [block0 + (np.array(goal) - block0) * f for f in np.linspace(0.25, 1.0, 5)]
    for i, p in enumerate(ee):
        stamp = start + i * DT
        bag.ee(stamp, p)
        bag.ee(stamp, p if i >= 2 else block0, topic=names.OBJECT_POSE)
        bag.command(stamp, (0.1 * np.sin(i), 0.3 * i, 0.0, 1.0 if i >= 2 else -1.0))
    end = start + (len(ee) - 1) * DT
    bag.status("episode_end", episode=index, start_ns=start, end_ns=end, success=True)
    return end


def _pick_bag(tmp_path, task: str = "pick_place", goal=PICK_GOAL):
    bag = Bag(tmp_path / "bag")
    end = _pick_episode(bag, 0, T0, task, goal)
    _pick_episode(bag, 1, end + DT, task, goal)
    bag.rec.close()
    return tmp_path / "bag"


def test_the_summary_names_its_units_and_rounds_each_mean_once(tmp_path, capsys) -> None:
    from lgr2_ros.bagio.metrics import DECIMALS, UNITS
    from lgr2_ros.cli import main

    bag = _pick_bag(tmp_path)
    contents = read_bag(bag)
    summary = contents.summary
    assert set(summary) <= set(UNITS)
    for key in ("time_to_success_s", "path_length_m", "command_jerk_rms_m_s3"):
        assert summary[key] is not None, key
    assert summary["command_jerk_rms"] == summary["command_jerk_rms_m_s3"]  # the older name stays
    episodes = [e.metrics for e in contents.episodes]
    for key, decimals in DECIMALS.items():
        if key in summary and summary[key] is not None and key in episodes[0]:
            vals = [e[key] for e in episodes if e.get(key) is not None]
            assert summary[key] == round(float(np.mean(vals)), decimals), key  # from unrounded values
    assert summary["path_length_m"] != float(np.mean([e["path_length_m"] for e in episodes]))  # rounded

    png = tmp_path / "r.png"
    assert main(["bag-report", str(bag), "--episodes", "--png", str(png)]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.strip().splitlines()]
    assert [x["episode"] for x in lines[:-1]] == [0, 1] and lines[-1]["png"] == str(png)
    for line in lines:
        for key, decimals in DECIMALS.items():
            if line.get(key) is not None:
                assert line[key] == round(line[key], decimals), (key, line[key])
        assert line["command_jerk_rms_m_s3"] == line["command_jerk_rms"]
        assert set(line) - {"episode", "png"} <= set(UNITS)


def _legend_texts(fig) -> list[str]:
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


def test_the_report_plot_has_a_legend_units_and_the_goal_height(tmp_path) -> None:
    import matplotlib.image as mpimg
    from matplotlib.colors import to_rgb

    from lgr2_ros.bagio.report import GOAL, figure, plot

    contents = read_bag(_pick_bag(tmp_path))
    fig = figure(contents)
    texts = _legend_texts(fig)
    for label in ("gripper path", "gripper start", "block path", "block start"):
        assert label in texts, texts
    assert any(t.startswith("goal") for t in texts), texts
    top = [ax for ax in fig.axes if ax.get_ylabel() == "y [m]"]
    side = [ax for ax in fig.axes if ax.get_ylabel() == "z [m]"]
    assert len(top) == len(side) == 2
    assert all(ax.get_xlabel() == "x [m]" for ax in top) and all(ax.get_xlabel() == "t [s]" for ax in side)
    assert all(any("goal z = 0.550 m" in t.get_text() for t in ax.texts) for ax in top)
    for ax in side:
        (goal_line,) = [ln for ln in ax.lines if ln.get_label() == "goal z"]
        assert list(goal_line.get_ydata()) == pytest.approx([PICK_GOAL[2]] * 2)

    # in the PNG the goal's height is a line of the goal colour across the side view
    png = plot(contents, tmp_path / "report.png")
    img = mpimg.imread(png)[..., :3]
    fig.canvas.draw()
    ax = side[0]
    (x0, _), (x1, _) = ax.transAxes.transform((0.25, 0)), ax.transAxes.transform((0.75, 0))
    _, y = ax.transData.transform((0, PICK_GOAL[2]))
    row = int(np.rint(fig.get_figheight() * fig.dpi - y))
    cols = np.linspace(x0, x1, 7).round().astype(int)
    band = img[row - 1 : row + 2][:, cols]
    assert (np.abs(band - np.array(to_rgb(GOAL))).max(axis=-1) < 0.1).any(axis=0).all()


def test_a_maze_report_is_a_top_view_only_with_its_legend(tmp_path) -> None:
    from lgr2_ros.bagio.report import figure

    contents = read_bag(_pick_bag(tmp_path, task="maze", goal=(1.35, 0.80, 0.42)))
    fig = figure(contents)
    assert [ax.get_ylabel() for ax in fig.axes] == ["y [m]", "y [m]"]
    assert "gripper path" in _legend_texts(fig) and "block path" not in _legend_texts(fig)


def test_summaries_round_means_of_unrounded_episodes_and_read_older_episode_keys() -> None:
    from lgr2_ros.bagio.metrics import round_episode, summarize

    episodes = [
        {
            "success": True,
            "time_to_success_s": 0.12345,
            "path_length_m": 0.123444,
            "command_jerk_rms_m_s3": 12.3456,
        },
        {
            "success": True,
            "time_to_success_s": 0.12354,
            "path_length_m": 0.123454,
            "command_jerk_rms_m_s3": 12.3478,
        },
        # an episode the evaluator rejected, written with the older jerk key only
        {
            "success": False,
            "ticks": 0,
            "time_to_success_s": None,
            "path_length_m": 0.0,
            "command_jerk_rms": None,
        },
    ]
    s = summarize(episodes)
    assert s["success_rate"] == 0.6667 and s["episodes"] == 3 and s["successes"] == 2
    assert s["time_to_success_s"] == 0.123  # mean 0.123495: rounded once, not 0.1235 -> 0.124
    assert s["path_length_m"] == round((0.123444 + 0.123454) / 3, 4)
    assert s["command_jerk_rms_m_s3"] == s["command_jerk_rms"] == 12.35  # the rejected episode has none
    assert round_episode(episodes[2])["command_jerk_rms_m_s3"] is None
    assert round_episode(episodes[0]) == {
        "success": True,
        "time_to_success_s": 0.123,
        "path_length_m": 0.1234,
        "command_jerk_rms_m_s3": 12.35,
    }


def test_a_kitchen_report_draws_the_device_angles_against_their_goal_bands(tmp_path) -> None:
    """Success is each sub-task within the tolerance (microwave; knob with slide), not the 3-d
    distance: here both errors are 0.25, so the distance (0.35) would miss the 0.3 tolerance."""
    from lgr2_ros.bagio.report import KNOB, MICROWAVE, figure

    goal, dt = (-0.75, -0.88, -0.01), 80_000_000
    bag = Bag(tmp_path / "bag")
    bag.status(
        "episode_start", episode=0, start_ns=T0, task="kitchen", goal="-0.75,-0.88,-0.01", tolerance=0.3
    )
    for i in range(10):
        micro = max(-0.5, -0.1 * i)
        knob, slide = (-0.63, -0.01) if i >= 8 else (0.0, 0.0)
        bag.devices(T0 + i * dt, {"microwave": micro, "knob_Joint_2": knob, "bottom_left_burner": slide})
        bag.ee(T0 + i * dt, (-0.3 - 0.01 * i, 0.4, 2.0))
    bag.status("episode_end", episode=0, start_ns=T0, end_ns=T0 + 9 * dt, success=True)
    bag.rec.close()

    (ep,) = read_bag(tmp_path / "bag").episodes
    assert ep.metrics["success"] and ep.metrics["time_to_success_s"] == pytest.approx(8 * 0.08)
    assert ep.metrics["final_distance_m"] == pytest.approx(0.25)
    np.testing.assert_allclose(ep.data.achieved[-1], (-0.5, -0.63, -0.01))
    np.testing.assert_allclose(ep.data.goal, goal)
    fig = figure(read_bag(tmp_path / "bag"))
    angles, slide = fig.axes[:2]
    assert (angles.get_ylabel(), slide.get_ylabel()) == ("angle [rad]", "slide [mm]")
    bands = sorted((round(b.get_bbox().y0, 3), round(b.get_bbox().y1, 3)) for b in angles.patches)
    assert bands == [(-1.18, -0.58), (-1.05, -0.45)]  # knob and microwave: goal ± tolerance
    lines = {ln.get_color(): ln.get_ydata() for ln in angles.lines if len(ln.get_xdata()) == 10}
    assert (lines[MICROWAVE][-1], lines[KNOB][-1]) == pytest.approx((-0.5, -0.63))
    (slide_mm,) = [ln.get_ydata() for ln in slide.lines if len(ln.get_xdata()) == 10]
    assert slide_mm[-1] == pytest.approx(-10.0)
    texts = _legend_texts(fig)
    assert "microwave hinge [rad]" in texts and "gripper path" not in texts
    assert "device angles over time" in fig._suptitle.get_text()
