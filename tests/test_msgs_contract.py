"""The topic contract: every dataclass <-> message round trip, labels, QoS, versioned JSON."""

from __future__ import annotations

import numpy as np
import pytest

from lgr2_msgs_py import convert, data, names


def test_pose_point_round_trip_and_stamp_is_exact() -> None:
    p = data.Pose(1_234_567_890_123, np.array([1.3, 0.75, 0.42]), np.array([0.0, 0.0, 0.6, 0.8]))
    back = convert.pose_from_msg(convert.pose_to_msg(p))
    assert back.stamp_ns == p.stamp_ns and back.frame_id == names.WORLD_FRAME
    np.testing.assert_array_equal(back.position, p.position)
    np.testing.assert_array_equal(back.orientation, p.orientation)
    q = data.Point(5, np.array([1.0, 2.0, 3.0]))
    assert convert.point_from_msg(convert.point_to_msg(q)).point.tolist() == [1.0, 2.0, 3.0]


def test_non_finite_pose_is_refused_with_the_reason() -> None:
    m = convert.pose_to_msg(data.Pose(0, np.array([np.nan, 0.0, 0.0])))
    with pytest.raises(ValueError, match="NaN"):
        convert.pose_from_msg(m)
    assert np.isnan(convert.pose_from_msg(m, check=False).position[0])


def test_command_is_a_labelled_jointstate() -> None:
    c = data.Command(40_000_000, np.array([0.5, -1.0, 0.25, 1.0]), names.WATCHDOG_FRAME)
    m = convert.command_to_msg(c)
    assert list(m.name) == ["dx", "dy", "dz", "grip"]
    back = convert.command_from_msg(m)
    assert back.stamp_ns == c.stamp_ns and back.frame_id == names.WATCHDOG_FRAME
    np.testing.assert_array_equal(back.action, c.action)
    m.name = ["x", "y", "z", "g"]
    with pytest.raises(ValueError, match="must name"):
        convert.command_from_msg(m)


def test_gripper_state_and_status_round_trip() -> None:
    g = convert.gripper_state_from_msg(
        convert.gripper_state_to_msg(data.GripperState(7, np.array([0.01, 0.02])))
    )
    assert g.stamp_ns == 7 and g.fingers.tolist() == [0.01, 0.02]
    s = data.Status("language", "rejected", "x 3.00 is outside the table", 1, {"instruction": "go"}, 9)
    assert convert.status_from_msg(convert.status_to_msg(s)) == [s]


def test_diagnostics_round_trip() -> None:
    parts = [
        data.Diagnostic("controller: loop", data.OK, "25.0 ticks/s", "controller", {"tick_hz": "25.00"}),
        data.Diagnostic("controller: contract", data.WARN, "/lgr2/subgoal: ...", "controller", {}),
        data.Diagnostic("controller: input", data.STALE, "", "controller", {"last_rejection": ""}),
    ]
    m = convert.diagnostics_to_msg(parts, 1_500_000_000)
    assert [s.hardware_id for s in m.status] == ["controller"] * 3 and m.header.stamp.sec == 1
    assert convert.diagnostics_from_msg(m) == parts
    assert names.TOPIC_BY_NAME[names.DIAGNOSTICS].type == "diagnostic_msgs/msg/DiagnosticArray"


def test_images_and_camera_info_round_trip() -> None:
    rgb = np.random.default_rng(0).integers(0, 255, (6, 8, 3), dtype=np.uint8)
    depth = np.arange(48, dtype=np.uint16).reshape(6, 8) * 100
    c = convert.image_from_msg(convert.color_to_msg(data.Image(3, rgb, names.OPTICAL_FRAME)))
    d = convert.image_from_msg(convert.depth_to_msg(data.Image(3, depth, names.OPTICAL_FRAME)))
    np.testing.assert_array_equal(c.pixels, rgb)
    np.testing.assert_array_equal(d.pixels, depth)
    assert convert.depth_to_msg(data.Image(3, depth, "f")).encoding == names.DEPTH_ENCODING
    bgr = convert.color_to_msg(data.Image(3, rgb, "f"))
    bgr.encoding = "bgr8"
    np.testing.assert_array_equal(convert.image_from_msg(bgr).pixels, rgb[..., ::-1])
    i = data.Intrinsics(3, 640, 480, 615.0, 615.0, 319.5, 239.5, names.OPTICAL_FRAME)
    assert convert.intrinsics_from_msg(convert.intrinsics_to_msg(i)) == i
    bad = convert.intrinsics_to_msg(i)
    bad.k = [0.0] * 9
    with pytest.raises(ValueError, match="K matrix"):
        convert.intrinsics_from_msg(bad)


def test_versioned_json() -> None:
    text = data.dump_json("episode", {"seed": 3})
    assert data.load_json("episode", text)["seed"] == 3
    with pytest.raises(ValueError, match="expected a 'maze_layout'"):
        data.load_json("maze_layout", text)
    with pytest.raises(ValueError, match="version"):
        data.load_json("episode", text.replace('"version": 1', '"version": 2'))


def test_every_topic_has_a_standard_type_and_latched_topics_are_transient_local() -> None:
    from lgr2_msgs_py.qos import for_topic

    for spec in names.TOPICS:
        assert convert.message_class(spec.type) is not None
        assert spec.type.split("/")[0] in {
            "std_msgs",
            "geometry_msgs",
            "sensor_msgs",
            "diagnostic_msgs",
            "rosgraph_msgs",
            "visualization_msgs",  # /lgr2/markers
        }
    assert for_topic(names.REWARD_PARAMS).durability.name == "TRANSIENT_LOCAL"
    assert for_topic(names.GOAL).depth == 1
    assert for_topic(names.COLOR_IMAGE).reliability.name == "BEST_EFFORT"


def test_writers_and_the_recorder_buffer_the_per_tick_streams_only() -> None:
    """A lagging recorder must not lose ticks; latched topics must not replay a history."""
    from lgr2_msgs_py.qos import RECORDER_DEPTH, WRITER_DEPTH, for_publisher, for_recorder, for_topic

    for name in (names.EE_POSE, names.GRIPPER_CMD, names.SUBGOAL, names.OBJECT_POSE):
        assert for_topic(name).depth <= 10
        assert for_publisher(name).depth == WRITER_DEPTH
        assert for_recorder(names.TOPIC_BY_NAME[name].qos).depth == RECORDER_DEPTH
        assert for_publisher(name).reliability == for_topic(name).reliability
    for name in (names.REWARD_PARAMS, names.GOAL, names.COLOR_IMAGE):
        assert for_publisher(name).depth == for_topic(name).depth
        assert for_recorder(names.TOPIC_BY_NAME[name].qos).depth == for_topic(name).depth
