"""TF on the graph through real DDS between real processes: the bridge's tree, consumers of it, bags."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import time

import numpy as np
import pytest
from ros_helpers import Probe, node_cmd, statuses, wait_for

from lgr2_msgs_py import convert, data, names
from lgr2_ros.graph.tf_tree import SIM_BASE_IN_WORLD, TfTree, Transform, quat_rotate
from lgr2_ros.world import workspace as ws


@pytest.fixture(scope="module")
def probe():
    p = Probe()
    yield p
    p.close()


def _stamp(t) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def _transforms(msg) -> list[Transform]:
    """Transforms of a TFMessage as rosbags deserializes it."""
    out = []
    for t in msg.transforms:
        tr, r = t.transform.translation, t.transform.rotation
        out.append(
            Transform(
                t.header.frame_id,
                t.child_frame_id,
                [tr.x, tr.y, tr.z],
                [r.x, r.y, r.z, r.w],
                _stamp(t.header.stamp),
            )
        )
    return out


def _read(bag, topics: set[str]) -> dict[str, list]:
    from rosbags.rosbag2 import Reader

    from lgr2_ros.bagio.recorder import typestore

    store, out = typestore(), {t: [] for t in topics}
    with Reader(bag) as reader:
        wanted = [c for c in reader.connections if c.topic in topics]
        for conn, _, raw in reader.messages(connections=wanted):
            out[conn.topic].append(store.deserialize_cdr(raw, conn.msgtype))
    return out


def test_an_episode_on_tf_poses_and_its_bag_composes_to_the_ground_truth(tmp_path, probe, procs) -> None:
    """Planner and controller on pose_source tf (not /lgr2/ee_pose) reach the goal; the evaluation
    bag's /tf_static and /tf give the camera and gripper poses of /lgr2/camera_pose and
    /lgr2/ee_pose, the markers' frames are in the tree, and bag-report reads the bag."""
    from lgr2_ros.bagio.report import read_bag

    bag = tmp_path / "bag"
    procs.node("sim_bridge", task="pick_place", mode="lockstep", start_paused=True)
    procs.node("language", task="pick_place")
    procs.node("planner", task="pick_place", use_sim_time=True, pose_source="tf")
    procs.node(
        "controller",
        task="pick_place",
        use_sim_time=True,
        watchdog_timeout=0.0,
        subgoal_sync="stamp",
        pose_source="tf",
    )
    ev = procs.start(
        "evaluate",
        node_cmd("evaluate", task="pick_place", episodes=1, seed=3, bag=str(bag), use_sim_time=True),
        stdout=subprocess.PIPE,
    )

    def subscribers(topic: str) -> set[str]:
        return {i.node_name for i in probe.node.get_subscriptions_info_by_topic(topic)}

    wait_for(lambda: {"planner", "controller"} <= subscribers(names.TF), 60, "planner and controller on /tf")
    assert {"planner", "controller"} <= subscribers(names.TF_STATIC)
    assert not {"planner", "controller"} & subscribers(names.EE_POSE)
    out, _ = ev.communicate(timeout=240)
    assert ev.returncode == 0, procs.log("evaluate")
    summary = json.loads(out.decode().strip().splitlines()[-1])
    assert summary["episodes"] == 1 and summary["success_rate"] == 1.0, summary

    got = _read(bag, {names.TF, names.TF_STATIC, names.CAMERA_POSE, names.EE_POSE, names.MARKERS})
    tree = TfTree()
    assert len(got[names.TF_STATIC]) == 1  # the camera does not move: sent once, at the first reset
    for m in got[names.TF_STATIC]:
        tree.add(_transforms(m))
    world_base = tree.lookup(names.WORLD_FRAME, names.BASE_FRAME)
    np.testing.assert_allclose(world_base.translation, SIM_BASE_IN_WORLD, atol=1e-12)
    assert world_base.rotation.tolist() == [0.0, 0.0, 0.0, 1.0]

    cam = tree.lookup(names.WORLD_FRAME, names.OPTICAL_FRAME)
    for m in got[names.CAMERA_POSE]:
        p, q = m.pose.position, m.pose.orientation
        assert np.linalg.norm(cam.translation - [p.x, p.y, p.z]) < 1e-3
        assert abs(abs(float(np.dot(cam.rotation, [q.x, q.y, q.z, q.w]))) - 1.0) < 1e-9
    # REP 103 optical axes: z looks at the table, image down (y) points down in the world
    view = quat_rotate(cam.rotation, np.array([0.0, 0.0, 1.0]))
    to_table = np.array([*ws.TABLE_CENTER, ws.TABLE_TOP_Z]) - cam.translation
    assert float(np.dot(view, to_table / np.linalg.norm(to_table))) > 0.95
    assert quat_rotate(cam.rotation, np.array([0.0, 1.0, 0.0]))[2] < -0.5

    truth = {_stamp(m.header.stamp): m.pose for m in got[names.EE_POSE]}
    matched = set()
    for m in got[names.TF]:
        moved = _transforms(m)
        assert [(t.parent, t.child) for t in moved] == [(names.BASE_FRAME, names.TOOL_FRAME)]
        tree.add(moved)
        pose = truth.get(moved[0].stamp_ns)
        if pose is not None:
            tool = tree.lookup(names.WORLD_FRAME, names.TOOL_FRAME)
            assert (
                np.linalg.norm(tool.translation - [pose.position.x, pose.position.y, pose.position.z]) < 1e-3
            )
            o = pose.orientation
            assert abs(abs(float(np.dot(tool.rotation, [o.x, o.y, o.z, o.w]))) - 1.0) < 1e-9
            matched.add(moved[0].stamp_ns)
    assert matched == set(truth) and len(truth) >= 10  # every recorded tick has its /tf

    marker_frames = {mk.header.frame_id for arr in got[names.MARKERS] for mk in arr.markers}
    assert marker_frames and marker_frames <= tree.frames(), marker_frames

    contents = read_bag(bag)
    assert contents.summary["success_rate"] == summary["success_rate"]
    assert contents.qos[names.TF_STATIC] == ["transient_local"] and contents.qos[names.TF] == ["volatile"]
    assert contents.types[names.TF] == "tf2_msgs/msg/TFMessage"


CAMERA_FRAME = "probe_camera_optical_frame"  # perception must look up the frame its images name


def test_perception_takes_its_extrinsics_from_tf_then_the_topic_then_the_parameter(probe, procs) -> None:
    """The probe plays the camera (a bin-task frame rendered by the sim's core): TF knows the true
    camera pose, /lgr2/camera_pose is 0.2 m off in y and the ``extrinsics`` parameter 0.3 m off
    in x, so each source shows in where the bin is perceived."""
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import CameraInfo, Image
    from tf2_msgs.msg import TFMessage

    from lgr2_ros.graph.bridge import SimBridgeCore

    core = SimBridgeCore("bin", seed=4, width=320, height=240)
    core.reset(4)
    rgb, depth_mm, info = core.render()
    cam_pos, cam_quat = core.camera_pose()
    bin_pos = core.snapshot().bin_pos.copy()
    core.close()
    stamp = 40_000_000
    world_base = Transform(names.WORLD_FRAME, names.BASE_FRAME, SIM_BASE_IN_WORLD, stamp_ns=stamp)
    base_cam = world_base.inverse().then(Transform(names.WORLD_FRAME, CAMERA_FRAME, cam_pos, cam_quat))
    probe.publisher(names.TF_STATIC, TFMessage).publish(convert.tf_to_msg([world_base, base_cam]))
    topic_off, param_off = np.array([0.0, 0.2, 0.0]), np.array([0.3, 0.0, 0.0])
    probe.publisher(names.CAMERA_POSE, PoseStamped).publish(
        convert.pose_to_msg(data.Pose(stamp, cam_pos + topic_off, cam_quat))
    )
    intrinsics = data.Intrinsics(0, info.width, info.height, info.fx, info.fy, info.cx, info.cy, CAMERA_FRAME)
    pubs = {
        topic: probe.publisher(topic, ty)
        for topic, ty in (
            (names.CAMERA_INFO, CameraInfo),
            (names.COLOR_IMAGE, Image),
            (names.DEPTH_IMAGE, Image),
        )
    }
    sent: list[int] = []  # a new stamp per frame: perception answers a re-sent stamp as it did before

    def publish_frame() -> None:
        t = stamp + 40_000_000 * len(sent)
        sent.append(t)
        pubs[names.CAMERA_INFO].publish(
            convert.intrinsics_to_msg(dataclasses.replace(intrinsics, stamp_ns=t))
        )
        pubs[names.COLOR_IMAGE].publish(convert.color_to_msg(data.Image(t, rgb, CAMERA_FRAME)))
        pubs[names.DEPTH_IMAGE].publish(convert.depth_to_msg(data.Image(t, depth_mm, CAMERA_FRAME)))

    probe.listen(names.PERCEIVED_BIN_POSE, PoseStamped)
    probe.listen(names.STATUS, convert.DiagnosticArray)
    extrinsics = [*(cam_pos + param_off).tolist(), *cam_quat.tolist()]

    for source, expected_off in (("tf", np.zeros(3)), ("topic", topic_off), ("param", param_off)):
        probe.clear(names.STATUS)
        node = procs.node(
            "perception",
            task="bin",
            extrinsics_source=source,
            extrinsics=str(extrinsics),
            measure_error=False,
        )

        def uses(src: str = source) -> bool:
            return any(s.values.get("source") == src for s in statuses(probe, "perception", "extrinsics"))

        def publish_frames() -> bool:
            publish_frame()
            return uses()

        # its one 'extrinsics' event is volatile: the probe hears the node before it gets a frame
        wait_for(lambda: probe.hears(names.STATUS, "perception"), 30, "perception's status")
        wait_for(publish_frames, 60, f"perception using its {source} extrinsics", step=0.2)
        probe.clear(names.PERCEIVED_BIN_POSE)  # frames perceived before the source in use was settled
        wait_for(
            lambda: publish_frames() and probe.messages(names.PERCEIVED_BIN_POSE), 20, "a pose", step=0.2
        )
        seen = convert.pose_from_msg(probe.messages(names.PERCEIVED_BIN_POSE)[-1][1])
        assert seen.stamp_ns in sent
        assert np.linalg.norm(seen.position - (bin_pos + expected_off)) < 0.01, (
            source,
            seen.position,
            bin_pos,
        )
        node.send_signal(signal.SIGINT)
        node.wait(timeout=20)
        time.sleep(0.3)  # its endpoints leave the graph before the next one starts


def test_realtime_markers_go_out_at_the_next_tick_not_beside_the_state(probe, procs) -> None:
    """In realtime the scene (the maze's walls take ~6 ms to build) is published at the start of
    the next tick, before its step, stamped with the tick it shows: about one tick period after
    that tick's state, when its command has long been answered, instead of right behind it
    (ticks of 200 ms here, so the probe's own lag on a loaded machine cannot blur the two)."""
    from geometry_msgs.msg import PoseStamped
    from visualization_msgs.msg import MarkerArray

    from lgr2_ros.graph.markers import GRIPPER_PATH_NS, WALL_NS

    probe.listen(names.MARKERS, MarkerArray)
    probe.listen(names.EE_POSE, PoseStamped)
    procs.node("sim_bridge", task="maze", mode="realtime", seed=3, rate_hz=5.0)  # 200 ms ticks

    def pathed() -> list:
        return [
            (t, m)
            for t, m in probe.messages(names.MARKERS)
            if any(mk.ns == GRIPPER_PATH_NS for mk in m.markers)
        ]

    wait_for(lambda: len(pathed()) >= 5, 40, "five marker messages with the gripper's path")
    state_at = {convert.stamp_ns(m.header.stamp): t for t, m in probe.messages(names.EE_POSE)}
    gaps = []
    for got_at, m in pathed():
        stamp = convert.stamp_ns(m.markers[0].header.stamp)
        assert any(mk.ns == WALL_NS for mk in m.markers)
        if stamp in state_at:  # a state the probe heard (it may lose one on a loaded machine)
            gaps.append(got_at - state_at[stamp])
    assert len(gaps) >= 3, gaps
    assert float(np.median(gaps)) > 0.1, gaps  # a 200 ms period later, not the ~6 ms of building
