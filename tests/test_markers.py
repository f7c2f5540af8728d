"""/lgr2/markers: the pure core's markers, the message round trip, the viewer configs, a bag with
markers, and the topic through real DDS from a running bridge and planner."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import yaml
from ros_helpers import ROOT, Probe, wait_for

from lgr2_msgs_py import convert, names
from lgr2_ros.graph import markers as mk
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import MazeLayout

LAYOUT = MazeLayout(11, 11, 5, 4, ((2, 5), (8, 5), (4, 2), (4, 8)))


def _keys(ms: list[mk.Marker]) -> list[tuple[str, int]]:
    return [(m.ns, m.id) for m in ms]


# -- the pure core ---------------------------------------------------------------------------
def test_goal_sphere_diameter_is_twice_the_tolerance_and_the_subgoal_is_smaller() -> None:
    goal = mk.goal_marker(np.array([1.3, 0.8, 0.5]), 0.05)
    assert goal.kind == "sphere" and goal.action == "add"
    assert goal.scale == pytest.approx((0.10, 0.10, 0.10))
    assert goal.position == pytest.approx((1.3, 0.8, 0.5))
    sub = mk.subgoal_marker(np.array([1.2, 0.7, 0.45]))
    assert sub.kind == "sphere" and max(sub.scale) < min(goal.scale)
    assert (goal.ns, goal.id) != (sub.ns, sub.id)


def test_every_marker_is_in_the_world_frame() -> None:
    scene = mk.SceneMarkers()
    scene.reset(LAYOUT, 7, bin_pos=np.array([1.3, 0.8, 0.4]))
    for i in range(3):
        scene.tick(np.array([1.2 + 0.01 * i, 0.7, 0.42]), np.array([1.3, 0.7, 0.42]))
    everything = scene.markers(9) + mk.GoalMarkers().update(np.array([1.3, 0.8, 0.5]), 0.05, np.ones(3))
    assert {m.frame_id for m in everything} == {names.WORLD_FRAME}
    assert set(m.ns for m in everything) <= set(mk.NAMESPACES)


def test_walls_and_gates_are_the_layouts_cells() -> None:
    ms = mk.maze_markers(LAYOUT)
    walls = [m for m in ms if m.ns == mk.WALL_NS]
    gates = [m for m in ms if m.ns == mk.GATE_NS]
    wall_cells = [(r, c) for r in range(11) for c in range(11) if LAYOUT.grid[r, c]]
    assert sorted(m.id for m in walls) == sorted(r * 11 + c for r, c in wall_cells)
    assert sorted(m.id for m in gates) == sorted(r * 11 + c for r, c in LAYOUT.gates)
    sx, sy = LAYOUT.cell_size
    for m in walls + gates:
        r, c = divmod(m.id, 11)
        assert m.kind == "cube"
        assert m.position[:2] == pytest.approx(tuple(LAYOUT.cell_center(r, c)))
        assert m.scale[:2] == pytest.approx((sx, sy))
    for m in walls:
        assert m.scale[2] == pytest.approx(mk.WALL_HEIGHT)
        assert m.position[2] - 0.5 * m.scale[2] == pytest.approx(ws.TABLE_TOP_Z)  # standing on the table


def test_wall_height_is_the_maze_assets() -> None:
    from lgr2_ros.envs.maze import WALL_HEIGHT

    assert mk.WALL_HEIGHT == WALL_HEIGHT


def test_ids_are_stable_across_ticks_and_paths_keep_the_last_n() -> None:
    scene = mk.SceneMarkers(path_ticks=5)
    first = scene.reset(LAYOUT, 0, bin_pos=np.array([1.3, 0.8, 0.4]))
    assert first[0].action == "delete_all" and _keys(first[1:]) == _keys(scene.scene())
    seen = []
    for i in range(12):
        scene.tick(np.array([1.1 + 0.01 * i, 0.7, 0.42]), np.array([1.3, 0.7 + 0.01 * i, 0.42]))
        if i >= 1:
            seen.append(_keys(scene.markers(i)))
    assert all(k == seen[0] for k in seen)
    assert len(set(seen[0])) == len(seen[0])  # no two markers share (ns, id)
    path = {m.ns: m for m in scene.markers()}
    gripper = path[mk.GRIPPER_PATH_NS]
    assert gripper.kind == "line_strip" and len(gripper.points) == 5
    assert gripper.points[-1] == pytest.approx((1.1 + 0.11, 0.7, 0.42))
    assert len(path[mk.BLOCK_PATH_NS].points) == 5
    assert mk.BIN_NS in path
    again = scene.reset(None)
    assert [m.action for m in again] == ["delete_all"] and mk.GRIPPER_PATH_NS not in {
        m.ns for m in scene.markers()
    }


def test_goal_markers_are_sent_only_when_they_change_and_deleted_with_the_goal() -> None:
    g = mk.GoalMarkers()
    goal, sub = np.array([1.3, 0.8, 0.5]), np.array([1.25, 0.75, 0.45])
    shown = g.update(goal, 0.04, None)
    assert [(m.ns, m.action) for m in shown] == [(mk.GOAL_NS, "add"), (mk.SUBGOAL_NS, "delete")]
    assert shown[0].scale == pytest.approx((0.08,) * 3)
    assert [m.action for m in g.update(goal, 0.04, sub)] == ["add", "add"]
    assert g.update(goal, 0.04, sub.copy()) is None
    assert [m.action for m in g.update(None, 0.04, sub)] == ["delete", "delete"]
    assert g.update(None, 0.04, None) is None


# -- the contract --------------------------------------------------------------------------
def test_markers_topic_is_in_the_contract_so_bags_record_it() -> None:
    spec = names.TOPIC_BY_NAME[names.MARKERS]
    assert spec.name == "/lgr2/markers" and spec.type == "visualization_msgs/msg/MarkerArray"
    assert convert.message_class(spec.type) is convert.MarkerArray


def test_markers_round_trip_through_messages() -> None:
    from visualization_msgs.msg import Marker

    scene = mk.SceneMarkers()
    ms = scene.reset(LAYOUT, 123_456_789_012, bin_pos=np.array([1.3, 0.8, 0.4]))
    scene.tick(np.array([1.1, 0.7, 0.42]), np.array([1.3, 0.7, 0.42]))
    scene.tick(np.array([1.2, 0.7, 0.42]), np.array([1.3, 0.7, 0.43]))
    ms += scene.markers(123_456_789_052)
    ms += mk.GoalMarkers().update(np.array([1.3, 0.8, 0.5]), 0.05, None, 5)
    msg = convert.markers_to_msg(ms)
    kinds = {m.ns: m.type for m in msg.markers if m.action == Marker.ADD}
    assert kinds[mk.WALL_NS] == Marker.CUBE and kinds[mk.GOAL_NS] == Marker.SPHERE
    assert kinds[mk.GRIPPER_PATH_NS] == Marker.LINE_STRIP
    assert msg.markers[0].action == Marker.DELETEALL
    back = [mk.Marker(**d) for d in convert.markers_from_msg(msg)]
    assert back == ms
    # and through CDR, as a subscriber and the bag recorder get them (colours are float32 there)
    from rclpy.serialization import deserialize_message, serialize_message

    wire = [
        mk.Marker(**d)
        for d in convert.markers_from_msg(deserialize_message(serialize_message(msg), type(msg)))
    ]
    assert _keys(wire) == _keys(ms)
    for a, b in zip(wire, ms, strict=True):
        assert a.points == b.points and a.scale == b.scale and a.stamp_ns == b.stamp_ns
        assert a.color == pytest.approx(b.color, abs=1e-6)
    bad = convert.marker_to_msg(ms[1])
    bad.type = Marker.TEXT_VIEW_FACING
    with pytest.raises(ValueError, match="not one lgr2 publishes"):
        convert.marker_fields(bad)


def test_bag_report_reads_a_bag_with_markers(tmp_path, capsys) -> None:
    from bags import DT, T0, Bag
    from rclpy.serialization import serialize_message

    from lgr2_ros.bagio.report import read_bag
    from lgr2_ros.cli import main

    bag = Bag(tmp_path / "bag")
    spec = names.TOPIC_BY_NAME[names.MARKERS]
    bag.rec.add_topic(spec.name, spec.type, spec.qos)
    scene = mk.SceneMarkers()
    bag.rec.write(names.MARKERS, 1, serialize_message(convert.markers_to_msg(scene.reset(LAYOUT, T0))))
    goal = (1.3, 0.8, 0.5)
    bag.reward_params(goal)
    bag.status(
        "episode_start", episode=0, start_ns=T0, task="reach", goal=",".join(map(str, goal)), tolerance=0.05
    )
    path = [(1.1, 0.7, 0.5), (1.2, 0.75, 0.5), (1.29, 0.8, 0.5)]
    for i, xyz in enumerate(path):
        bag.ee(T0 + i * DT, xyz)
        bag.command(T0 + i * DT, (0.1, 0.0, 0.0, 0.0))
        scene.tick(np.array(xyz))
        bag.rec.write(
            names.MARKERS, bag.clock + 1, serialize_message(convert.markers_to_msg(scene.markers()))
        )
    bag.status("episode_end", episode=0, start_ns=T0, end_ns=T0 + 2 * DT, success=True)
    bag.rec.close()
    contents = read_bag(tmp_path / "bag")
    assert contents.counts[names.MARKERS] == 4
    assert contents.types[names.MARKERS] == "visualization_msgs/msg/MarkerArray"
    assert contents.summary["episodes"] == 1 and contents.summary["success_rate"] == 1.0
    assert main(["bag-report", str(tmp_path / "bag"), "--png", str(tmp_path / "r.png")]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["episodes"] == 1


# -- viewer configs --------------------------------------------------------------------------
def test_rviz_config_parses_and_shows_grid_tf_markers_and_the_camera() -> None:
    cfg = yaml.safe_load((ROOT / "config" / "lgr2.rviz").read_text())
    manager = cfg["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == names.WORLD_FRAME
    displays = {d["Class"]: d for d in manager["Displays"]}
    assert {"rviz_default_plugins/Grid", "rviz_default_plugins/TF"} <= set(displays)
    assert displays["rviz_default_plugins/MarkerArray"]["Topic"]["Value"] == names.MARKERS
    assert displays["rviz_default_plugins/Image"]["Topic"]["Value"] == names.COLOR_IMAGE
    assert displays["rviz_default_plugins/Image"]["Topic"]["Reliability Policy"] == "Best Effort"
    assert set(displays["rviz_default_plugins/MarkerArray"]["Namespaces"]) == set(mk.NAMESPACES)


def test_foxglove_layout_parses_with_a_3d_panel_on_markers_and_an_image_panel() -> None:
    layout = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    panels = layout["configById"]
    three_d = [v for k, v in panels.items() if k.startswith("3D!")]
    images = [v for k, v in panels.items() if k.startswith("Image!")]
    assert len(three_d) == 1 and len(images) == 1
    assert three_d[0]["topics"][names.MARKERS]["visible"] is True
    assert three_d[0]["followTf"] == names.WORLD_FRAME
    assert images[0]["imageMode"]["imageTopic"] == names.COLOR_IMAGE
    assert {layout["layout"]["first"], layout["layout"]["second"]} == set(panels)


# -- real DDS --------------------------------------------------------------------------------


def test_a_running_bridge_and_planner_publish_the_scene_paths_and_the_goal_sphere(procs) -> None:
    from std_msgs.msg import String

    probe = Probe()
    try:
        probe.listen(names.MARKERS, convert.MarkerArray)
        probe.listen(names.REWARD_PARAMS, String)
        probe.listen(names.MAZE_LAYOUT, String)
        procs.node("sim_bridge", task="maze", mode="realtime", seed=4)
        procs.node("language", task="maze")
        procs.node("planner", task="maze", use_sim_time=True)

        def received() -> list[mk.Marker]:
            return [
                mk.Marker(**d) for _, m in probe.messages(names.MARKERS) for d in convert.markers_from_msg(m)
            ]

        def layout() -> MazeLayout | None:
            got = probe.messages(names.MAZE_LAYOUT)
            return MazeLayout.from_dict(json.loads(got[-1][1].data)["layout"]) if got else None

        maze = wait_for(layout, 30, "the maze layout")
        wait_for(lambda: any(m.ns == mk.GRIPPER_PATH_NS for m in received()), 30, "the gripper path")
        walls = {m.id for m in received() if m.ns == mk.WALL_NS}
        assert walls == {
            r * maze.width + c for r in range(maze.height) for c in range(maze.width) if maze.grid[r, c]
        }
        assert {m.frame_id for m in received()} == {names.WORLD_FRAME}

        pub = probe.publisher(names.INSTRUCTION, String)
        wait_for(lambda: pub.get_subscription_count() >= 2, 30, "language and planner")
        pub.publish(String(data="go to the bottom right room"))
        params = json.loads(
            wait_for(lambda: probe.messages(names.REWARD_PARAMS), 20, "reward params")[-1][1].data
        )
        goal = wait_for(
            lambda: [m for m in received() if m.ns == mk.GOAL_NS and m.action == "add"],
            20,
            "the goal sphere",
            explain=procs.logs,
        )[-1]
        assert goal.kind == "sphere" and goal.frame_id == names.WORLD_FRAME
        assert goal.position == pytest.approx(tuple(params["goal"]), abs=1e-9)
        assert goal.scale == pytest.approx((2 * params["tolerance"],) * 3, abs=1e-9)
        wait_for(
            lambda: any(m.ns == mk.SUBGOAL_NS and m.action == "add" for m in received()),
            20,
            "the subgoal sphere",
            explain=procs.logs,
        )
        # the paths stay one marker each, updated in place, and grow while the gripper moves
        time.sleep(0.5)
        paths = [m for m in received() if m.ns == mk.GRIPPER_PATH_NS]
        assert {m.id for m in paths} == {0} and len(paths[-1].points) > len(paths[0].points)
    finally:
        probe.close()
