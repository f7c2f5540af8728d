"""``lgr2 bag-report BAG --html``: one evaluation bag as one self-contained page, checked in
headless Chromium (tests/browser.py): no console error, every image decoded, every video with
its metadata and a duration, a screenshot that is not blank."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from bags import DT, T0, Bag
from browser import assert_healthy, assert_self_contained, chromium, inspect

from lgr2_msgs_py import names
from lgr2_ros.bagio.metrics import summarize
from lgr2_ros.bagio.page import episode_videos, image_rgb
from lgr2_ros.bagio.report import read_bag
from lgr2_ros.cli import main

GOAL = (1.35, 0.80, 0.55)
TICKS = 6  # per episode, DT apart: 25 Hz
H, W = 48, 64
POLICY = {"task": "pick_place", "policy": "policies/pick_place/lgr2", "algorithm": "lgr2"}
POLICY |= {"policy_sha256": "ab" * 32}


def _frame(i: int) -> np.ndarray:
    """A gradient with a yellow block moving right, one step per tick."""
    frame = np.zeros((H, W, 3), np.uint8)
    frame[:, :, 0] = np.linspace(0, 255, W, dtype=np.uint8)[None, :]
    frame[:, :, 2] = 90
    x = 4 + 8 * (i % 7)
    frame[16:32, x : x + 10] = (255, 255, 0)
    return frame


def _episode(bag: Bag, index: int, start: int, reach: bool, images: bool) -> int:
    """The gripper carries the block towards the goal; it gets there when ``reach``."""
    bag.status("episode_start", episode=index, start_ns=start, task="pick_place",
               goal=",".join(f"{v:.6f}" for v in GOAL), tolerance=0.05)  # fmt: skip
    block0 = np.array([1.25, 0.70, 0.42])
    end_at = np.array(GOAL) if reach else block0 + 0.3 * (np.array(GOAL) - block0)
    for i, f in enumerate(np.linspace(0.0, 1.0, TICKS)):
        stamp = start + i * DT
        p = block0 + (end_at - block0) * f
        bag.ee(stamp, p)
        bag.ee(stamp, p, topic=names.OBJECT_POSE)
        bag.command(stamp, (0.1 * np.sin(i), 0.2 * i, 0.0, 1.0))
        if images:
            bag.image(stamp, _frame(i))
            if i == 1:
                bag.image(stamp, _frame(i))  # a re-sent frame is shown once
            bag.image(stamp, np.full((H, W), 700, np.uint16), "16UC1", topic=names.DEPTH_IMAGE)
    end = start + (TICKS - 1) * DT
    bag.status("episode_end", episode=index, start_ns=start, end_ns=end, success=reach)
    return end


def _bag(path: Path, images: bool, custom: bool = True) -> Path:
    """Two pick_place episodes, the first reaching the goal, the second not; with ``images``, a
    colour frame per tick, a frame after the last episode and one in an encoding not shown."""
    bag = Bag(path, images=images)
    end = _episode(bag, 0, T0, reach=True, images=images)
    end = _episode(bag, 1, end + DT, reach=False, images=images)
    if images:
        bag.image(end + 10 * DT, _frame(0))  # after the last episode: in none
        bag.image(end + 11 * DT, np.zeros((H, W, 2), np.uint8), "yuv422")
    if custom:
        live = summarize([{"success": True, "time_to_success_s": 0.2}, {"success": False}])
        bag.rec.set_custom_data("lgr2_policy", json.dumps(POLICY))
        bag.rec.set_custom_data("lgr2_summary", json.dumps(live))
    bag.rec.close()
    return path


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    with chromium(tmp_path_factory.mktemp("browser")) as d:
        yield d


def _last_json(capsys) -> dict:
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_a_bag_with_images_is_one_page_with_a_video_per_episode(tmp_path, capsys, driver) -> None:
    bag = _bag(tmp_path / "bag", images=True)
    assert main(["bag-report", str(bag), "--html"]) == 0
    line = _last_json(capsys)
    page = bag / "report.html"
    assert line["html"] == str(page) and line["png"] == str(bag / "report.png")
    assert line["success_rate"] == 0.5 and line["episodes"] == 2
    text = page.read_text(encoding="utf-8")
    assert_self_contained(text)
    assert "success rate 0.50</strong> over 2 episodes (1 successful)" in text
    assert POLICY["policy_sha256"] in text and "policies/pick_place/lgr2" in text
    assert "recorded live" in text and "Failed episodes are highlighted." in text
    assert text.count("<video") == 2 and text.count("data:video/mp4;base64,") == 2
    assert f"{TICKS} frames of {names.COLOR_IMAGE} ({W} x {H}) between the episode" in text
    assert "at 25 fps, the rate they were stamped at" in text
    assert "1 frame(s) stamped outside every episode" in text and "1 in yuv422" in text
    assert "pick_place #0: success at 0.16 s" in text and "pick_place #1: failure" in text

    state = inspect(driver, page)
    assert_healthy(state, images=1, videos=2)  # the figure; a video per episode
    assert [round(v["duration"], 2) for v in state["videos"]] == [0.24, 0.24]  # 6 frames at 25 fps


def test_a_bag_without_images_still_gives_a_page_with_no_video(tmp_path, capsys, driver) -> None:
    bag = _bag(tmp_path / "bag", images=False, custom=False)
    out = tmp_path / "pages" / "plain.html"
    assert main(["bag-report", str(bag), "--html", str(out), "--png", str(tmp_path / "v.png")]) == 0
    assert _last_json(capsys)["html"] == str(out)
    text = out.read_text(encoding="utf-8")
    assert_self_contained(text)
    assert "<video" not in text and "The bag recorded no colour image" in text
    assert "success rate 0.50" in text and "no custom data lgr2_policy" in text
    assert "recorded live" not in text  # no live summary in the metadata: one column
    state = inspect(driver, out)
    assert_healthy(state, images=1, videos=0)


def test_frames_are_thinned_shrunk_and_played_at_the_rate_asked(tmp_path) -> None:
    bag = _bag(tmp_path / "bag", images=True)
    contents = read_bag(bag)
    assert contents.custom["lgr2_policy"] == json.dumps(POLICY)
    camera = episode_videos(bag, contents, fps=5.0, every=2, width=32, fmt="webm", progress=False)
    assert [v.episode for v in camera.videos] == [0, 1]
    for v in camera.videos:
        assert (v.frames, v.fps, v.size, v.source_size) == (3, 5.0, (32, 24), (W, H))
        assert v.mime == "video/webm" and v.data[:4] == b"\x1a\x45\xdf\xa3"
        assert v.camera_hz == pytest.approx(12.5)  # every other frame of a 25 Hz camera
    assert camera.messages == 2 * (TICKS + 1) + 2 and camera.skipped == {"yuv422": 1}


def test_frames_in_no_episode_make_one_video_of_the_bag(tmp_path) -> None:
    bag = Bag(tmp_path / "bag", images=True)
    for i in range(4):
        bag.image(T0 + i * 100_000_000, _frame(i))  # 10 Hz, no episode announced
    bag.rec.close()
    contents = read_bag(tmp_path / "bag")
    assert contents.episodes == []
    camera = episode_videos(tmp_path / "bag", contents, progress=False)
    assert [(v.episode, v.frames, v.fps) for v in camera.videos] == [(None, 4, 10.0)]


def _msg(pixels: np.ndarray, encoding: str, pad: int = 0) -> SimpleNamespace:
    h, w = pixels.shape[:2]
    rows = pixels.reshape(h, -1)
    rows = np.concatenate([rows, np.zeros((h, pad), np.uint8)], axis=1)
    return SimpleNamespace(encoding=encoding, height=h, width=w, step=rows.shape[1], data=rows.reshape(-1))


def test_images_are_decoded_to_rgb_from_every_8_bit_colour_encoding() -> None:
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    assert np.array_equal(image_rgb(_msg(rgb, "rgb8", pad=3)), rgb)  # rows padded to a wider step
    assert np.array_equal(image_rgb(_msg(rgb[..., ::-1].copy(), "bgr8")), rgb)
    rgba = np.concatenate([rgb, np.full((2, 3, 1), 255, np.uint8)], axis=2)
    assert np.array_equal(image_rgb(_msg(rgba, "rgba8")), rgb)
    bgra = np.concatenate([rgb[..., ::-1], np.full((2, 3, 1), 255, np.uint8)], axis=2)
    assert np.array_equal(image_rgb(_msg(bgra, "bgra8")), rgb)
    grey = np.array([[0, 128, 255]], np.uint8)
    assert np.array_equal(image_rgb(_msg(grey[..., None], "mono8")), np.repeat(grey[..., None], 3, 2))
    assert image_rgb(_msg(np.zeros((2, 6), np.uint8), "16UC1")) is None  # depth: not a colour frame
    short = _msg(rgb, "rgb8")
    short.data = short.data[:-1]
    assert image_rgb(short) is None


def _refusal(argv: list[str], capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    captured = capsys.readouterr()
    lines = [ln for ln in captured.err.splitlines() if ln.strip()]
    assert len(lines) == 1, captured.err
    return code, lines[0]


def test_a_missing_bag_or_one_that_is_not_a_bag_is_one_line_and_exit_2(tmp_path, capsys) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "junk.txt").write_text("not a bag\n")
    cases = [
        ([str(tmp_path / "nowhere"), "--html"], f"bag {tmp_path / 'nowhere'} does not exist"),
        ([str(tmp_path / "empty"), "--html"], "is not a rosbag2 bag (no metadata.yaml)"),
        ([str(tmp_path / "junk.txt"), "--html"], "cannot be read as a rosbag2 bag"),
        ([str(tmp_path / "empty"), "--html", "--fps", "0"], "--fps must be above 0"),
        ([str(tmp_path / "empty"), "--frame-every", "0"], "--frame-every must be at least 1"),
    ]
    for argv, expected in cases:
        code, line = _refusal(["bag-report", *argv], capsys)
        assert code == 2 and line.startswith("lgr2 bag-report: ") and expected in line, line
    assert not list(tmp_path.rglob("report.html"))
