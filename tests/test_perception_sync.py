"""Perceived poses synced to their tick (lockstep), without ROS: the tick assembly, the camera
schedule, the perception node's per-frame bookkeeping and the graph rule that switches it on."""

from __future__ import annotations

import numpy as np
import pytest

from lgr2_ros.graph.defaults import GraphChoices, graph_params
from lgr2_ros.graph.state import CameraSchedule, TickAssembler, camera_period_ticks
from lgr2_ros.perception.frames import FramePairer, FramePoses

T = 40  # ns per tick in these tests
Q = np.array([0.0, 0.0, 0.0, 1.0])


def _obj(x: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([x, 0.0, 0.0]), Q


def _synced(period: int = 1) -> TickAssembler:
    return TickAssembler(("ee", "fingers"), framed=("object",), schedule=CameraSchedule(period, T))


def _state(a: TickAssembler, stamp: int):
    assert a.add("ee", stamp, np.zeros(3)) is None
    return a.add("fingers", stamp, np.zeros(2))


def test_the_bridges_camera_period_in_ticks() -> None:
    assert camera_period_ticks(0.04, 25.0) == 1
    assert camera_period_ticks(0.04, 30.0) == 1  # faster than the ticks: every tick
    assert camera_period_ticks(0.04, 12.5) == 2
    assert camera_period_ticks(0.04, 5.0) == 5
    assert camera_period_ticks(0.08, 5.0) == 2  # the kitchen's 12.5 Hz ticks
    assert camera_period_ticks(0.04, 0.0) == 0


def test_a_camera_tick_waits_for_the_pose_of_its_own_stamp_not_the_newest() -> None:
    a = _synced()
    assert a.add("object", 0, _obj(0.0)) is None
    s = _state(a, 0)
    assert s is not None and s.object_pos[0] == 0.0
    assert _state(a, T) is None  # the newest pose is tick 0's: tick 40 waits for its frame
    s = a.add("object", T, _obj(1.0))
    assert s is not None and s.stamp_ns == T and s.object_pos[0] == 1.0
    # the pose may come first too
    assert a.add("object", 2 * T, _obj(2.0)) is None
    s = _state(a, 2 * T)
    assert s is not None and s.object_pos[0] == 2.0


def test_a_latest_input_joins_the_newest_pose_at_once() -> None:
    """What realtime keeps (and what made lockstep act on a stale frame)."""
    a = TickAssembler(("ee", "fingers"), latest=("object",))
    a.add("object", 0, _obj(0.0))
    s = _state(a, T)
    assert s is not None and s.object_pos[0] == 0.0


def test_ticks_between_frames_take_the_newest_pose_not_after_them() -> None:
    a = _synced(period=2)
    assert a.start_episode(0) is None
    a.add("object", 0, _obj(0.0))
    assert _state(a, 0).object_pos[0] == 0.0
    s = _state(a, T)  # no frame at tick 1: the pose of tick 0
    assert s is not None and s.object_pos[0] == 0.0
    assert _state(a, 2 * T) is None  # tick 2 has a frame: it waits
    a.add("object", 4 * T, _obj(4.0))  # (a pose after a tick never joins it)
    s = a.add("object", 2 * T, _obj(2.0))
    assert s is not None and s.stamp_ns == 2 * T and s.object_pos[0] == 2.0
    s = _state(a, 3 * T)
    assert s.object_pos[0] == 2.0


def test_a_new_episode_restarts_the_schedule_and_forgets_the_old_block() -> None:
    a = _synced(period=3)
    a.start_episode(0)
    a.add("object", 0, _obj(0.0))
    assert _state(a, 0) is not None
    assert _state(a, T) is not None
    start = 2 * T  # the reset: the new episode's first tick (a frame, though 2 is not 0 mod 3)
    a.start_episode(start)
    assert _state(a, start) is None  # the old block's pose does not join the new episode
    assert a.add("object", T, _obj(9.0)) is None  # a late pose of the old episode is dropped
    s = a.add("object", start, _obj(5.0))
    assert s is not None and s.object_pos[0] == 5.0
    assert _state(a, start + T).object_pos[0] == 5.0
    assert _state(a, start + 2 * T).object_pos[0] == 5.0
    assert _state(a, start + 3 * T) is None  # the next frame of the new schedule


def test_a_tick_waiting_on_the_old_schedule_completes_when_the_episode_is_known() -> None:
    """The episode message may come after its first ticks: a tick the old schedule gave a frame
    that the new one does not waits only until the message is in."""
    a = _synced(period=2)
    a.start_episode(0)
    a.add("object", 0, _obj(0.0))
    assert _state(a, 0) is not None
    a.add("object", 3 * T, _obj(3.0))  # the reset at tick 3: its frame
    assert _state(a, 3 * T).object_pos[0] == 3.0  # (by the old schedule no frame: the newest)
    assert _state(a, 4 * T) is None  # the old schedule (from 0) has a frame at 4: it waits
    s = a.start_episode(3 * T)  # from 3, tick 4 has none: the pose of 3 joins it
    assert s is not None and s.stamp_ns == 4 * T and s.object_pos[0] == 3.0


def test_without_a_known_episode_a_slow_camera_never_makes_a_tick_wait() -> None:
    sched = CameraSchedule(5, T)
    assert not sched.has_frame(0) and not sched.has_frame(5 * T)
    assert CameraSchedule(1, T).has_frame(7 * T)  # every tick has a frame: no episode needed
    a = _synced(period=5)
    a.add("object", 0, _obj(0.0))
    assert _state(a, T).object_pos[0] == 0.0


def test_a_re_sent_tick_is_emitted_again_and_memory_stays_bounded() -> None:
    a = _synced()
    a.add("object", T, _obj(1.0))
    assert _state(a, T) is not None
    assert _state(a, T) is not None  # the bridge re-sent the tick: answered again
    assert _state(a, 0) is None  # older than the last tick
    for i in range(2, 200):
        a.add("object", i * T, _obj(float(i)))
    assert len(a._frames["object"]) == TickAssembler.FRAMES_KEPT


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="camera schedule"):
        TickAssembler(("ee",), framed=("object",))
    with pytest.raises(ValueError, match="period >= 1"):
        CameraSchedule(0, T)


def test_colour_and_depth_pair_by_stamp_in_either_order() -> None:
    p = FramePairer(keep=2)
    assert p.add("color", 1, "c1") is None
    assert p.add("depth", 2, "d2") is None
    assert p.add("color", 2, "c2") == ("c2", "d2")
    assert p.add("depth", 1, "d1") is None  # its colour was dropped with the pair of 2
    assert p.add("depth", 3, "d3") is None
    assert p.add("color", 3, "c3") == ("c3", "d3")
    assert p.add("color", 3, "c3") is None  # handed out once; a re-send pairs again
    assert p.add("depth", 3, "d3") == ("c3", "d3")
    with pytest.raises(ValueError, match="kind"):
        p.add("infra", 1, None)


def test_every_frame_gives_a_pose_once_the_block_was_seen_held_ones_marked() -> None:
    fp = FramePoses(("object",))
    assert fp.frame(0, {}) == {}  # not seen yet this episode: nothing to give
    out = fp.frame(T, {"object": np.array([1.0, 2.0, 3.0])})
    assert not out["object"].held and out["object"].stamp_ns == T
    out = fp.frame(2 * T, {})
    held = out["object"]
    assert held.held and held.stamp_ns == 2 * T and held.detected_ns == T
    assert held.position.tolist() == [1.0, 2.0, 3.0] and fp.held_frames["object"] == 1
    out = fp.frame(3 * T, {"bin": np.zeros(3)})  # a detection of another object goes out too
    assert out["object"].held and not out["bin"].held
    assert fp.frame(4 * T, {}).keys() == {"object"}  # only the task's objects are held over
    fp.reset()
    assert fp.frame(5 * T, {}) == {}


def test_lockstep_perception_reads_every_frame_and_syncs_perceived_poses() -> None:
    lock = graph_params(
        GraphChoices(mode="lockstep", perception=True, poses="perceived", camera_rate_hz=25.0)
    )
    assert lock["perception"]["image_reliability"] == "reliable"
    assert lock["perception"]["perception_sync"] == "stamp"
    for node in ("planner", "controller"):
        assert lock[node]["perception_sync"] == "stamp" and lock[node]["camera_rate_hz"] == 25.0
    truth = graph_params(GraphChoices(mode="lockstep", perception=True, camera_rate_hz=25.0))
    assert truth["perception"]["image_reliability"] == "reliable"
    assert "perception_sync" not in truth["perception"] and "perception_sync" not in truth["planner"]
    real = graph_params(GraphChoices(mode="realtime", perception=True, poses="perceived"))
    assert "image_reliability" not in real["perception"] and "perception_sync" not in real["controller"]
    default_rate = graph_params(GraphChoices(mode="lockstep", perception=True, poses="perceived"))
    assert default_rate["controller"]["camera_rate_hz"] == default_rate["sim_bridge"]["camera_rate_hz"] > 0


def test_the_error_tool_measures_the_pose_a_stamp_synced_consumer_used() -> None:
    """Detections of a moving block recorded a tick after their tick: a consumer joining the
    newest one acts on the previous frame, one waiting for its own stamp on the exact one."""
    from lgr2_ros.bagio import perception_error as pe

    dt, wall, n = 40_000_000, 10_000_000, 40
    block = np.array([1.3, 0.7, 0.42])

    def truth(i: int) -> np.ndarray:
        return block + np.array([0.05 * i * 0.04, 0.0, 0.0])  # 2 mm a tick

    rows = [(i * wall, i * dt, truth(i)) for i in range(n)]
    det = pe.Stream.of([(i * wall + wall + 1, i * dt, truth(i)) for i in range(0, n, 2)], 3)
    log = pe.PerceptionLog(
        ee=pe.Stream.of([(r, s, v + 0.5) for r, s, v in rows], 3),
        fingers=pe.Stream.of([(r, s, np.array([0.045, 0.045])) for r, s, _ in rows], 2),
        truth={"object": pe.Stream.of(rows, 3), "bin": pe.empty_stream(3)},
        perceived={"object": det, "bin": pe.empty_stream(3)},
        detections={"object": det, "bin": pe.empty_stream(3)},
        camera_stamps=np.arange(0, n, 2, dtype=np.int64) * dt,  # a frame every other tick
        windows=[(0, 0, (n - 1) * dt)],
    )
    latest = pe.in_force_errors(log, "object")
    stamp = pe.in_force_errors(log, "object", sync="stamp")
    assert latest["age"]["all"]["median_ms"] > 40.0 and latest["all"]["norm_median_mm"] > 2.0
    assert stamp["without_estimate"] == 0 and stamp["ticks"] == n
    # camera ticks: their own frame (age 0); the others: the frame one tick before (2 mm off)
    assert stamp["age"]["all"]["median_ms"] == pytest.approx(20.0)
    assert stamp["age"]["all"]["p95_ms"] == pytest.approx(40.0)
    assert stamp["all"]["norm_p95_mm"] == pytest.approx(2.0, abs=1e-6)
    with pytest.raises(ValueError, match="sync"):
        pe.in_force_errors(log, "object", sync="newest")
