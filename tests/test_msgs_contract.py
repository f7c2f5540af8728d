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


def test_servo_twist_and_gripper_command_round_trip_exactly() -> None:
    t = data.Twist(1_000_040_000_000, np.array([1.25, -0.1 / 3, 0.7]), names.BASE_FRAME)
    m = convert.twist_to_msg(t)
    assert m.header.frame_id == "base_link"
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1000, 40_000_000)
    back = convert.twist_from_msg(m)
    assert back.stamp_ns == t.stamp_ns and back.frame_id == t.frame_id
    np.testing.assert_array_equal(back.linear, t.linear)
    np.testing.assert_array_equal(back.angular, np.zeros(3))
    m.twist.angular.z = float("nan")
    with pytest.raises(ValueError, match="twist angular velocity contains NaN"):
        convert.twist_from_msg(m)
    stop = convert.twist_to_msg(data.Twist(names.WATCHDOG_STAMP_NS, np.zeros(3), names.BASE_FRAME))
    assert (stop.header.stamp.sec, stop.header.stamp.nanosec) == (0, 0)
    g = convert.gripper_command_to_msg(-0.1 / 3)
    assert list(g.data) == [-0.1 / 3] and convert.gripper_command_from_msg(g) == -0.1 / 3
    for bad in ([], [1.0, 1.0]):
        with pytest.raises(ValueError, match="must hold one value"):
            convert.gripper_command_from_msg(convert.Float64MultiArray(data=bad))
    with pytest.raises(ValueError, match="gripper command contains NaN"):
        convert.gripper_command_from_msg(convert.Float64MultiArray(data=[float("inf")]))
    assert names.TOPIC_BY_NAME[names.SERVO_TWIST].type == "geometry_msgs/msg/TwistStamped"
    assert names.TOPIC_BY_NAME[names.GRIPPER_COMMANDS].type == "std_msgs/msg/Float64MultiArray"


def test_kitchen_joint_states_round_trip_in_any_joint_order_and_name_what_is_wrong() -> None:
    q, v = np.linspace(-1.0, 1.0, 9) / 3, np.linspace(0.5, -0.5, 9) / 7
    m = convert.joints_to_msg(data.Joints(80_000_000, names.KITCHEN_ARM_JOINTS, q, v))
    assert list(m.name) == list(names.KITCHEN_ARM_JOINTS) and m.header.stamp.nanosec == 80_000_000
    back = convert.joints_from_msg(m, names.KITCHEN_ARM_JOINTS)
    np.testing.assert_array_equal(back.position, q)
    np.testing.assert_array_equal(back.velocity, v)
    # a driver's own order, with joints the contract does not name: picked by name
    m.name, m.position, m.velocity = ["base_yaw", *m.name[::-1]], [9.0, *q[::-1]], [9.0, *v[::-1]]
    back = convert.joints_from_msg(m, names.KITCHEN_ARM_JOINTS)
    assert back.names == names.KITCHEN_ARM_JOINTS and back.stamp_ns == 80_000_000
    np.testing.assert_array_equal(back.position, q)
    np.testing.assert_array_equal(back.velocity, v)
    with pytest.raises(ValueError, match=r"lacks \['microwave'\]"):
        convert.joints_from_msg(
            convert.joints_to_msg(
                data.Joints(0, names.KITCHEN_DEVICE_JOINTS[:-1], np.zeros(13), np.zeros(13))
            ),
            names.KITCHEN_DEVICE_JOINTS,
        )
    m.velocity = []
    with pytest.raises(ValueError, match="a position and a velocity per name: 10 names, 10 positions, 0"):
        convert.joints_from_msg(m, names.KITCHEN_ARM_JOINTS)
    m.velocity = [float("nan")] * 10
    with pytest.raises(ValueError, match="joint velocities contains NaN"):
        convert.joints_from_msg(m, names.KITCHEN_ARM_JOINTS)
    assert np.isnan(convert.joints_from_msg(m, names.KITCHEN_ARM_JOINTS, check=False).velocity).all()
    for topic in (names.JOINT_STATES, names.KITCHEN_DEVICES):
        assert names.TOPIC_BY_NAME[topic].type == "sensor_msgs/msg/JointState"


def test_the_kettle_round_trips_as_an_odometry() -> None:
    b = data.BodyState(
        5,
        np.array([-0.27, 0.35, 1.62]),
        np.array([0.1, -0.2, 0.3, 0.9]) / 3,
        np.array([0.01, 0.0, -0.02]),
        np.array([0.3, -0.1, 0.0]),
        child_frame_id=names.KETTLE_FRAME,
    )
    m = convert.body_to_msg(b)
    assert (m.header.frame_id, m.child_frame_id) == (names.WORLD_FRAME, names.KETTLE_FRAME)
    back = convert.body_from_msg(m)
    for name in ("position", "orientation", "linear", "angular"):
        np.testing.assert_array_equal(getattr(back, name), getattr(b, name))
    assert (back.stamp_ns, back.frame_id, back.child_frame_id) == (5, b.frame_id, b.child_frame_id)
    m.twist.twist.angular.y = float("inf")
    with pytest.raises(ValueError, match="body angular velocity contains NaN or inf"):
        convert.body_from_msg(m)
    assert names.TOPIC_BY_NAME[names.KITCHEN_KETTLE].type == "nav_msgs/msg/Odometry"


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
            "nav_msgs",  # /lgr2/kitchen/kettle (Odometry)
            "tf2_msgs",  # /tf, /tf_static (built from msgs/tf2_msgs where no ROS install has it)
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


def test_transforms_round_trip_through_a_tfmessage() -> None:
    from lgr2_ros.graph.tf_tree import Transform

    sent = [
        Transform(names.WORLD_FRAME, names.BASE_FRAME, np.array([0.6919, 0.7441, 0.0]), stamp_ns=40_000_001),
        Transform(
            names.BASE_FRAME, names.TOOL_FRAME, np.array([0.6, 0.05, 0.42]), np.array([0.0, 0.0, 0.6, 0.8]), 7
        ),
    ]
    m = convert.tf_to_msg(sent)
    assert [(t.header.frame_id, t.child_frame_id) for t in m.transforms] == [
        ("world", "base_link"),
        ("base_link", "tool0"),
    ]
    back = [Transform(**f) for f in convert.tf_from_msg(m)]
    for a, b in zip(sent, back, strict=True):
        assert (a.parent, a.child, a.stamp_ns) == (b.parent, b.child, b.stamp_ns)
        np.testing.assert_array_equal(a.translation, b.translation)
        np.testing.assert_array_equal(a.rotation, b.rotation)
    # the bridge's per-tick message: built once, moved to each tick in place
    convert.move_transform(m.transforms[1], 80_000_000, np.array([0.1, -0.2, 0.3]))
    moved = Transform(**convert.tf_from_msg(m)[1])
    assert moved.stamp_ns == 80_000_000 and moved.translation.tolist() == [0.1, -0.2, 0.3]
    assert moved.child == names.TOOL_FRAME
    m.transforms[1].transform.rotation.w = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        [Transform(**f) for f in convert.tf_from_msg(m)]


def test_tf_topics_have_tf2_ros_qos_and_the_type_hash_of_tf2_msgs() -> None:
    """The QoS of tf2_ros' broadcasters and listeners, and upstream's TFMessage (rviz2, tf2_echo read it)."""
    import rclpy

    from lgr2_msgs_py.qos import for_publisher, for_tf_listener, for_topic

    assert (
        for_topic(names.TF_STATIC).durability.name == "TRANSIENT_LOCAL"
        and for_topic(names.TF_STATIC).depth == 1
    )
    assert for_publisher(names.TF_STATIC).depth == 1  # latched: the current transforms only
    assert (
        for_topic(names.TF).durability.name == "VOLATILE"
        and for_topic(names.TF).reliability.name == "RELIABLE"
    )
    assert for_tf_listener(names.TF_STATIC).depth == for_tf_listener(names.TF).depth == 100
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("tf_type_hash_probe", context=ctx, start_parameter_services=False)
        node.create_publisher(convert.TFMessage, "/tf_type_hash_probe", 1)
        (info,) = node.get_publishers_info_by_topic("/tf_type_hash_probe")
        assert info.topic_type == "tf2_msgs/msg/TFMessage"
        assert str(info.topic_type_hash) == (
            "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
        )
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
