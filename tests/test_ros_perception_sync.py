"""Perceived poses synced to their tick through real DDS: ``lgr2 bringup --mode lockstep
--perception --poses perceived`` runs the perception node on every frame (reliable images) and
planner and controller wait on each camera tick for the pose of their own stamp, so the run is
as deterministic as one on ground truth."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from ros_helpers import ROOT

from lgr2_ros.bagio.perception_error import read_log
from lgr2_ros.bagio.report import read_bag

TICK_NS = 40_000_000


def _run(tmp_path) -> None:
    tmp_path.mkdir()
    params = tmp_path / "params.yaml"
    params.write_text("evaluate:\n  ros__parameters:\n    record_images: false\n    max_ticks: 14\n")
    cmd = [sys.executable, "-m", "lgr2_ros.cli", "bringup", "--task", "pick_place", "--mode", "lockstep"]
    cmd += ["--perception", "--poses", "perceived", "--camera-rate", "12.5", "--width", "320"]
    cmd += ["--height", "240", "--evaluate", "2", "--seed", "1", "--bag", str(tmp_path / "bag")]
    for f in ("config/lgr2.yaml", "config/pick_place.yaml", str(params)):
        cmd += ["--params-file", f]
    r = subprocess.run(
        [*cmd, "--log-dir", str(tmp_path / "logs")], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    logs = "".join(p.read_text() for p in (tmp_path / "logs").glob("*.log"))
    assert r.returncode == 0, r.stderr + logs


def test_every_frame_gets_its_pose_and_the_perceived_run_repeats_exactly(tmp_path) -> None:
    for i in range(2):
        _run(tmp_path / str(i))
    commands = []
    for i in range(2):
        bag = tmp_path / str(i) / "bag"
        log = read_log(bag)
        assert len(log.windows) == 2
        for _, lo, hi in log.windows:
            frames = {int(s) for s in log.camera_stamps if lo <= s <= hi}
            # a frame every other tick of the episode (12.5 Hz), counted from its first tick
            assert frames == set(range(lo, hi + 1, 2 * TICK_NS)), sorted((s - lo) // TICK_NS for s in frames)
            poses = {int(s) for s in log.perceived["object"].stamp_ns if lo <= s <= hi}
            assert poses == frames  # one pose for every frame (none lost), none between frames
        commands.append([e.data.commands for e in read_bag(bag).episodes])
    for a, b in zip(*commands, strict=True):
        assert len(a) == len(b) >= 10
        np.testing.assert_array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
