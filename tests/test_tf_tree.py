"""The TF core without ROS: quaternion algebra, lookups through the tree, the sim's frames, extrinsics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lgr2_msgs_py import names
from lgr2_ros.graph.tf_tree import (
    SIM_BASE_IN_WORLD,
    CameraExtrinsics,
    FramePoses,
    SimFrames,
    TfTree,
    Transform,
    quat_multiply,
    quat_rotate,
)

RNG = np.random.default_rng(7)


def _random(parent: str, child: str, stamp_ns: int = 0) -> Transform:
    return Transform(parent, child, RNG.uniform(-2, 2, 3), RNG.normal(size=4), stamp_ns)


def _matrix(t: Transform) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(t.rotation).as_matrix()
    m[:3, 3] = t.translation
    return m


def test_quaternion_algebra_matches_scipy() -> None:
    for _ in range(20):
        a, b = Rotation.random(random_state=RNG), Rotation.random(random_state=RNG)
        v = RNG.normal(size=3)
        np.testing.assert_allclose(quat_rotate(a.as_quat(), v), a.apply(v), atol=1e-12)
        ab = quat_multiply(a.as_quat(), b.as_quat())
        np.testing.assert_allclose(Rotation.from_quat(ab).as_matrix(), (a * b).as_matrix(), atol=1e-12)


def test_chaining_and_inverting_are_the_homogeneous_matrices() -> None:
    a, b = _random("world", "base_link"), _random("base_link", "tool0")
    np.testing.assert_allclose(_matrix(a.then(b)), _matrix(a) @ _matrix(b), atol=1e-12)
    np.testing.assert_allclose(_matrix(a.inverse()), np.linalg.inv(_matrix(a)), atol=1e-12)
    back = a.then(a.inverse().then(_random("world", "x")))
    assert (back.parent, back.child) == ("world", "x")
    with pytest.raises(ValueError, match="cannot chain world -> base_link with world -> x"):
        a.then(_random("world", "x"))


def test_a_transform_is_normalized_and_bad_ones_are_refused_with_the_reason() -> None:
    t = Transform("world", "a", [1, 2, 3], [0, 0, 0, 2])
    assert t.rotation.tolist() == [0.0, 0.0, 0.0, 1.0] and t.translation.dtype == float
    for kwargs, why in (
        ({"translation": [np.nan, 0, 0]}, "NaN or inf"),
        ({"rotation": [0, 0, 0, 0]}, "zero quaternion"),
        ({"rotation": [0, 0, 1]}, "rotation 4"),
        ({"child": "world"}, "to itself"),
        ({"child": "/tool0"}, "leading '/'"),
        ({"parent": ""}, "parent frame"),
    ):
        args = {"parent": "world", "child": "a", "translation": [0, 0, 0], "rotation": [0, 0, 0, 1], **kwargs}
        with pytest.raises(ValueError, match=why):
            Transform(**args)


def test_lookups_walk_up_and_down_the_tree() -> None:
    world_base, base_cam, base_tool = (
        _random("world", "base_link"),
        _random("base_link", "cam"),
        _random("base_link", "tool0", 40),
    )
    tree = TfTree()
    tree.add([world_base, base_cam, base_tool])
    assert tree.frames() == {"world", "base_link", "cam", "tool0"}
    m = {t.child: _matrix(t) for t in (world_base, base_cam, base_tool)}
    world_tool = m["base_link"] @ m["tool0"]
    np.testing.assert_allclose(_matrix(tree.lookup("world", "tool0")), world_tool, atol=1e-12)
    np.testing.assert_allclose(_matrix(tree.lookup("tool0", "world")), np.linalg.inv(world_tool), atol=1e-12)
    cam_tool = np.linalg.inv(m["cam"]) @ m["tool0"]  # siblings: up to base_link, down again
    np.testing.assert_allclose(_matrix(tree.lookup("cam", "tool0")), cam_tool, atol=1e-12)
    assert tree.lookup("world", "tool0").stamp_ns == 40
    # the newest transform of an edge replaces the older one
    moved = Transform("base_link", "tool0", [0.1, 0.2, 0.3], stamp_ns=80)
    tree.add([moved])
    np.testing.assert_allclose(tree.lookup("base_link", "tool0").translation, [0.1, 0.2, 0.3])


def test_the_tree_refuses_a_second_parent_and_loops_and_names_missing_links() -> None:
    tree = TfTree()
    tree.add([_random("world", "base_link"), _random("base_link", "tool0")])
    with pytest.raises(ValueError, match="'tool0' already has the parent 'base_link'"):
        tree.add([_random("world", "tool0")])
    with pytest.raises(ValueError, match="closes a loop"):
        tree.add([_random("tool0", "world")])
    with pytest.raises(LookupError, match="no TF path from 'world' to 'camera'"):
        tree.lookup("world", "camera")
    tree.add([_random("map", "odom")])  # a second tree: no path between them
    with pytest.raises(LookupError, match="frames known: base_link, map, odom, tool0, world"):
        tree.lookup("odom", "tool0")


def test_the_sim_frames_compose_back_to_the_camera_and_gripper_poses() -> None:
    frames = SimFrames(names.BASE_FRAME, names.TOOL_FRAME)
    cam_pos, cam_quat = np.array([1.95, 0.75, 1.05]), Rotation.from_euler("xyz", [-2.3, 0.1, 1.6]).as_quat()
    static = frames.static(cam_pos, cam_quat, 40_000_000)
    assert [(t.parent, t.child) for t in static] == [
        (names.WORLD_FRAME, names.BASE_FRAME),
        (names.BASE_FRAME, names.OPTICAL_FRAME),
    ]
    np.testing.assert_array_equal(static[0].translation, SIM_BASE_IN_WORLD)
    tree = TfTree()
    tree.add(static)
    ee = np.array([1.3, 0.8, 0.5])
    tree.add([frames.tool(ee, 80_000_000)])
    cam = tree.lookup(names.WORLD_FRAME, names.OPTICAL_FRAME)
    np.testing.assert_allclose(cam.translation, cam_pos, atol=1e-12)
    assert abs(abs(float(np.dot(cam.rotation, cam_quat))) - 1.0) < 1e-12  # q and -q are one rotation
    tool = tree.lookup(names.WORLD_FRAME, names.TOOL_FRAME)
    np.testing.assert_allclose(tool.translation, ee, atol=1e-12)
    assert tool.rotation.tolist() == [0.0, 0.0, 0.0, 1.0] and tool.stamp_ns == 80_000_000


def test_sim_frames_refuse_clashing_names() -> None:
    for base, tool in (("base_link", "base_link"), ("world", "tool0"), ("base_link", names.OPTICAL_FRAME)):
        with pytest.raises(ValueError, match="must differ"):
            SimFrames(base, tool)
    with pytest.raises(ValueError, match="tool_frame"):
        SimFrames("base_link", "")


def test_frame_poses_wait_for_the_static_transforms_and_keep_the_tool_stamps() -> None:
    frames = SimFrames("base_link", "tool0")
    poses = FramePoses(names.WORLD_FRAME, "tool0", keep=3)
    ticks = [frames.tool([1.0 + i, 0.5, 0.4], 1000 + i) for i in range(5)]
    assert poses.add(ticks[:4]) == []  # no world -> base_link yet: they wait, the newest 3
    static = frames.static(np.array([2.0, 0.7, 1.0]), np.array([0.0, 0.0, 0.0, 1.0]), 5000)
    joined = poses.add(static)
    assert [p.stamp_ns for p in joined] == [1001, 1002, 1003]  # the tool's stamps, not the later static's
    np.testing.assert_allclose(
        [p.translation for p in joined], [[2.0, 0.5, 0.4], [3.0, 0.5, 0.4], [4.0, 0.5, 0.4]]
    )
    assert [p.stamp_ns for p in poses.add([ticks[4], _random("base_link", "other")])] == [1004]
    direct = FramePoses("base_link", "tool0")  # a transform straight from the fixed frame
    assert direct.add([ticks[0]])[0] is ticks[0]


def test_camera_extrinsics_take_the_first_source_that_has_the_pose() -> None:
    param = Transform(names.WORLD_FRAME, names.OPTICAL_FRAME, [9.0, 0.0, 0.0])
    tf = CameraExtrinsics("tf", param)
    assert tf.pose("cam")[0] == "param"
    tf.set_topic(np.array([5.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    assert tf.pose("cam")[0] == "topic"
    tf.add_tf(
        [Transform(names.WORLD_FRAME, "base_link", [1.0, 0, 0]), Transform("base_link", "cam", [0, 2.0, 0])]
    )
    source, pose = tf.pose("cam")
    assert source == "tf" and pose.translation.tolist() == [1.0, 2.0, 0.0]
    assert tf.pose("another_camera")[0] == "topic"  # not in the tree
    topic = CameraExtrinsics("topic")
    assert topic.pose("cam") is None and topic.order == ("topic", "param")
    only = CameraExtrinsics("param", param)
    only.set_topic(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    assert only.pose("cam") == ("param", param)
    with pytest.raises(ValueError, match="needs extrinsics"):
        CameraExtrinsics("param")
    with pytest.raises(ValueError, match="one of tf, topic, param"):
        CameraExtrinsics("calibration")
