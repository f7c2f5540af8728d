"""Perception's error model from bags (bagio.perception_error) and the tracker replayed over them
(perception.replay): synthetic logs with a known error, and a bag written message by message."""

from __future__ import annotations

import json

import numpy as np
import pytest
from bags import Bag

from lgr2_msgs_py import names
from lgr2_ros.bagio import perception_error as pe
from lgr2_ros.perception import replay
from lgr2_ros.world import workspace as ws

DT = 40_000_000
WALL = 10_000_000  # recorder time between ticks (lockstep runs faster than real time)
OPEN = (0.045, 0.045)
HOLD = (ws.BLOCK_HALF, ws.BLOCK_HALF)


def _log(
    n: int,
    ee,
    truth,
    fingers,
    detect: dict[int, np.ndarray],
    late_ticks: int = 0,
    windows=None,
    resets=(),
) -> pe.PerceptionLog:
    """Ticks 0..n-1; ``detect``: tick -> detected position, recorded ``late_ticks`` ticks later."""
    rec = [i * WALL for i in range(n)]
    ee_rows = [(rec[i], i * DT, np.asarray(ee(i), float)) for i in range(n)]
    f_rows = [(rec[i], i * DT, np.asarray(fingers(i), float)) for i in range(n)]
    t_rows = [(rec[i], i * DT, np.asarray(truth(i), float)) for i in range(n)]
    d_rows = [(rec[i] + late_ticks * WALL + WALL // 2, i * DT, v) for i, v in detect.items()]
    det = pe.Stream.of(d_rows, 3)
    return pe.PerceptionLog(
        ee=pe.Stream.of(ee_rows, 3),
        fingers=pe.Stream.of(f_rows, 2),
        truth={"object": pe.Stream.of(t_rows, 3), "bin": pe.empty_stream(3)},
        perceived={"object": det, "bin": pe.empty_stream(3)},
        detections={"object": det, "bin": pe.empty_stream(3)},
        camera_stamps=np.arange(n, dtype=np.int64) * DT,
        windows=windows or [(0, 0, (n - 1) * DT)],
        resets_ns=np.array([r * WALL - 1 for r in resets], dtype=np.int64),
    )


BLOCK = np.array([1.3, 0.7, ws.WORK_Z])


def _at(dx: float, dy: float, dz: float) -> np.ndarray:
    return BLOCK + np.array([dx, dy, dz])


def test_bias_and_noise_are_recovered_per_axis_and_by_gripper_distance() -> None:
    rng = np.random.default_rng(0)
    noise = rng.normal(0, 1, (400, 3))
    noise[:200] -= noise[:200].mean(axis=0)  # exactly zero mean and 2 mm spread in each half
    noise[200:] -= noise[200:].mean(axis=0)
    noise[:200] *= 0.002 / noise[:200].std(axis=0)
    noise[200:] *= 0.002 / noise[200:].std(axis=0)
    bias = np.array([0.003, -0.001, 0.0])

    def ee(i: int) -> np.ndarray:  # near the block for the first half, far for the second
        return _at(0.0, 0.0, 0.01 if i < 200 else 0.3)

    detect = {i: BLOCK + bias * (3 if i < 200 else 1) + noise[i] for i in range(400)}
    m = pe.detection_errors(_log(400, ee, lambda i: BLOCK, lambda i: OPEN, detect), "object")
    near, far = m["0-2 cm"], m[">= 20 cm"]
    assert near["n"] == far["n"] == 200 and m["2-5 cm"]["n"] == 0
    assert (near["bias_x_mm"], near["bias_y_mm"], near["bias_z_mm"]) == (9.0, -3.0, 0.0)
    assert (far["bias_x_mm"], far["bias_y_mm"], far["bias_z_mm"]) == (3.0, -1.0, 0.0)
    assert all(far[f"sd_{axis}_mm"] == 2.0 for axis in "xyz")
    assert near["norm_median_mm"] > far["norm_median_mm"]
    assert m["held"] == {"n": 0}  # the fingers stayed open


def test_frames_lost_while_held_and_the_distance_where_the_block_was_lost() -> None:
    def ee(i: int) -> np.ndarray:
        return _at(0.0, 0.0, 0.1 - 0.01 * min(i, 9))  # down onto the block at tick 9

    def fingers(i: int):
        return HOLD if i >= 10 else OPEN

    detect = {i: BLOCK for i in range(30) if i < 10 or (i % 2 == 0 and i < 14)}
    f = pe.frame_coverage(_log(30, ee, lambda i: BLOCK, fingers, detect), "object")
    assert f["all"]["frames"] == 30 and f["not held"] == {"frames": 10, "missed": 0.0}
    assert f["held"] == {"frames": 20, "missed": pytest.approx(18 / 20)}
    # lost for good from tick 13 on (12 was the last detection)
    assert f["losses"]["count"] == 1 and f["losses"]["held_at_start"] == 1
    assert f["losses"]["distance_at_start_mm"]["median"] == pytest.approx(10.0, abs=1e-6)


def test_latency_and_the_age_of_the_pose_in_force_at_each_tick() -> None:
    v = np.array([0.05, 0.0, 0.0])  # m/s: 2 mm a tick

    def truth(i: int) -> np.ndarray:
        return BLOCK + v * i * 0.04

    log = _log(
        60, lambda i: BLOCK + 0.5, truth, lambda i: OPEN, {i: truth(i) for i in range(60)}, late_ticks=2
    )
    lat = pe.latency(log, "object")
    assert lat["ticks_median"] == 2.0 and lat["ticks_max"] == 2.0
    assert lat["wall_median_ms"] == pytest.approx(25.0)  # 2.5 recorder ticks of 10 ms
    f = pe.in_force_errors(log, "object")
    # at tick i the newest recorded detection is of tick i - 3 (that of i - 2 comes half a tick later)
    assert f["age"]["all"]["median_ms"] == pytest.approx(120.0)
    assert f["all"]["norm_median_mm"] == pytest.approx(6.0, abs=1e-6)
    assert f["without_estimate"] == 3 and f["from_previous_episode"] == 0


def test_a_pose_of_the_previous_episode_is_counted_not_measured() -> None:
    def truth(i: int) -> np.ndarray:
        return BLOCK if i < 20 else _at(0.2, 0.0, 0.0)  # the reset at tick 20 moved it

    detect = {i: truth(i) for i in range(40) if i < 18 or i >= 24}
    log = _log(
        40,
        lambda i: BLOCK + 0.3,
        truth,
        lambda i: OPEN,
        detect,
        windows=[(0, 0, 19 * DT), (1, 20 * DT, 39 * DT)],
    )
    log.resets_ns = np.array([20 * WALL - 1], dtype=np.int64)
    f = pe.in_force_errors(log, "object")
    assert f["from_previous_episode"] == 5  # ticks 20..24: tick 24's detection is recorded after it
    assert f["all"]["norm_p95_mm"] < 1e-6


def test_the_tracker_replayed_carries_the_hidden_block_and_beats_the_stale_detection() -> None:
    def ee(i: int) -> np.ndarray:  # over the block, then lifting it 4 mm a tick from tick 10
        return _at(0.0, 0.0, 0.004 * max(0, i - 10))

    def fingers(i: int):
        return HOLD if i >= 6 else OPEN

    log = _log(40, ee, ee, fingers, {i: BLOCK for i in range(8)})  # hidden once held
    log.resets_ns = np.array([-1], dtype=np.int64)
    raw = pe.in_force_errors(log, "object")
    stream, counts = replay.replay(log)
    filtered = pe.in_force_errors(log, "object", stream)
    assert counts["initialised"] == 1 and counts["accepted"] == 7
    assert raw["held"]["norm_p95_mm"] > 100  # the raw pose stays on the table
    assert filtered["held"]["norm_p95_mm"] < 1.0, filtered["held"]


def _write_bag(path) -> None:
    bag = Bag(path)
    store = bag.store
    for spec in names.TOPICS:
        if spec.name in (names.GRIPPER_STATE, names.PERCEIVED_OBJECT_POSE, names.EPISODE):
            bag.rec.add_topic(spec.name, spec.type, spec.qos)
    ty = store.types
    bag._write(names.EPISODE, ty["std_msgs/msg/String"](data="{}"), "std_msgs/msg/String")
    for i in range(20):
        s = i * DT
        bag._write(
            names.GRIPPER_STATE,
            ty["sensor_msgs/msg/JointState"](
                header=bag._header(s),
                name=list(names.FINGER_LABELS),
                position=np.array(OPEN),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            ),
            "sensor_msgs/msg/JointState",
        )
        bag.ee(s, _at(0.0, 0.0, 0.2), names.EE_POSE)
        bag.ee(s, BLOCK, names.OBJECT_POSE)
        if i % 2 == 0:
            bag.ee(s, _at(0.004, 0.0, 0.0), names.PERCEIVED_OBJECT_POSE)
    bag.status("episode_end", episode=0, start_ns=0, end_ns=19 * DT)
    bag.rec.close()


def test_a_bag_is_read_and_the_command_line_writes_its_tables(tmp_path, capsys) -> None:
    _write_bag(tmp_path / "bag")
    log = pe.read_log(tmp_path / "bag")
    assert len(log.ee) == 20 and len(log.fingers) == 20 and len(log.detections["object"]) == 10
    assert log.windows == [(0, 0, 19 * DT)] and len(log.resets_ns) == 1
    out = tmp_path / "model"
    code = replay.main(
        [
            str(tmp_path / "bag"),
            "--filter",
            "--json",
            f"{out}.json",
            "--csv",
            f"{out}.csv",
            "--markdown",
            f"{out}.md",
        ]
    )
    assert code == 0
    model = json.loads(capsys.readouterr().out.splitlines()[0])
    assert model["object"]["detection"]["all"]["bias_x_mm"] == pytest.approx(4.0)
    assert model["object_filtered"]["detections"]["accepted"] == 9
    assert "| bag | object | all | 10 | 4.0 / 0.0 / 0.0 |" in (tmp_path / "model.md").read_text()
    assert (tmp_path / "model.csv").read_text().startswith("run,object,measure,subset,n,bias_x_mm")
    assert replay.main([str(tmp_path)]) == 2
    assert "not a rosbag2 directory" in capsys.readouterr().err
    assert replay.main([str(tmp_path / "bag"), "--lead", "2"]) == 2
