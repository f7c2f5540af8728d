"""The graph through real DDS between real processes: episodes, limits, watchdog, rejection, SIGINT."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from ros_helpers import ROOT, Probe, Processes, node_cmd, statuses, wait_for

from lgr2_msgs_py import convert, data, names


@pytest.fixture(scope="module")
def probe():
    p = Probe()
    yield p
    p.close()


def _bringup(tmp_path, *extra: str, timeout: float = 90) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lgr2_ros.cli", "bringup", *extra, "--log-dir", str(tmp_path / "logs")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_lockstep_episode_reaches_the_goal_and_the_bag_replays_the_summary(tmp_path) -> None:
    from lgr2_ros.bagio.report import read_bag

    bag = tmp_path / "bag"
    r = _bringup(
        tmp_path,
        "--task",
        "pick_place",
        "--mode",
        "lockstep",
        "--evaluate",
        "2",
        "--bag",
        str(bag),
        "--seed",
        "3",
    )
    assert r.returncode == 0, r.stderr + "".join(p.read_text() for p in (tmp_path / "logs").glob("*.log"))
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["success_rate"] == 1.0 and summary["episodes"] == 2
    contents = read_bag(bag)
    assert contents.summary["episodes"] == summary["episodes"]
    assert contents.summary["success_rate"] == summary["success_rate"]
    # every episode was scored with its commands: the evaluator waited to be matched to the controller
    assert [len(e.data.commands) >= 3 for e in contents.episodes] == [True, True]
    for key in ("time_to_success_s", "path_length_m", "command_jerk_rms"):
        bag_value, node_value = contents.summary[key], summary[key]
        assert bag_value is not None and node_value is not None, (key, bag_value, node_value)
        assert math.isclose(bag_value, node_value, rel_tol=1e-9), (key, bag_value, node_value)
    assert contents.qos[names.REWARD_PARAMS] == ["transient_local"]
    assert contents.qos[names.GOAL] == ["transient_local"]
    assert contents.qos[names.EE_POSE] == ["volatile"]
    assert contents.counts[names.GRIPPER_CMD] > 0 and contents.counts[names.CLOCK] > 0
    # which policy ran: in the summary line, the bag's summary.json and the bag's metadata
    ran = {"policy": "expert", "algorithm": "expert", "policy_sha256": None}
    assert {k: summary[k] for k in ran} == ran
    assert {k: json.loads((bag / "summary.json").read_text())[k] for k in ran} == ran
    custom = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert json.loads(custom["lgr2_policy"]) == {"task": "pick_place", **ran}


def test_lockstep_is_deterministic(tmp_path) -> None:
    runs = []
    for i in range(2):
        r = _bringup(
            tmp_path / str(i), "--task", "maze", "--mode", "lockstep", "--evaluate", "2", "--seed", "5"
        )
        assert r.returncode == 0, r.stderr
        runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
        # a node that died mid-episode is respawned and its episode left out of the means
        assert runs[-1]["faulted"] == 0, r.stderr
    assert runs[0]["success_rate"] == runs[1]["success_rate"] == 1.0
    assert runs[0]["path_length_m"] == runs[1]["path_length_m"]
    assert runs[0]["time_to_success_s"] == runs[1]["time_to_success_s"]


def _adversarial_policy(folder) -> None:
    """A real exported flat policy whose outputs are 40x the action range (a broken export)."""
    import torch

    from lgr2_ros.rl.core.networks import TanhGaussianActor
    from lgr2_ros.rl.core.policy_io import write_policy_folder

    torch.manual_seed(0)
    actor = TanhGaussianActor(20 + 3, 4, 16, 2)
    meta = {
        "task": "pick_place",
        "algorithm": "adversarial",
        "kind": "flat",
        "obs_dim": 20,
        "goal_dim": 3,
        "act_dim": 4,
        "network": {"hidden": 16, "layers": 2, "activation": "relu"},
        "normalizer": {
            "obs_mean": [0.0] * 20,
            "obs_std": [0.01] * 20,
            "goal_mean": [0.0] * 3,
            "goal_std": [0.01] * 3,
            "clip": 5.0,
            "clip_obs": 200.0,
        },
        "action_scale": [40.0] * 4,
        "action_bias": [0.0] * 4,
    }
    write_policy_folder(folder, meta, {"actor": actor.state_dict()})


def _publish_tick(pubs, stamp: int, ee, block, subgoal) -> None:
    pubs["fingers"].publish(convert.gripper_state_to_msg(data.GripperState(stamp, np.array([0.02, 0.02]))))
    pubs["object"].publish(convert.pose_to_msg(data.Pose(stamp, np.asarray(block, float))))
    pubs["ee"].publish(convert.pose_to_msg(data.Pose(stamp, np.asarray(ee, float))))
    pubs["subgoal"].publish(convert.point_to_msg(data.Point(stamp, np.asarray(subgoal, float))))


def _state_pubs(probe):
    from geometry_msgs.msg import PointStamped, PoseStamped
    from sensor_msgs.msg import JointState

    return {
        "ee": probe.publisher(names.EE_POSE, PoseStamped),
        "object": probe.publisher(names.OBJECT_POSE, PoseStamped),
        "fingers": probe.publisher(names.GRIPPER_STATE, JointState),
        "subgoal": probe.publisher(names.SUBGOAL, PointStamped),
    }


def _commands(probe) -> list[tuple[float, data.Command]]:
    return [(t, convert.command_from_msg(m)) for t, m in probe.messages(names.GRIPPER_CMD)]


def test_clamp_holds_under_adversarial_policy_outputs(tmp_path, probe, procs) -> None:
    from sensor_msgs.msg import JointState

    _adversarial_policy(tmp_path / "policy")
    probe.listen(names.GRIPPER_CMD, JointState)
    probe.listen(names.STATUS, convert.DiagnosticArray)
    max_speed, max_accel = 0.3, 5.0
    procs.node(
        "controller",
        task="pick_place",
        policy=str(tmp_path / "policy"),
        max_speed=max_speed,
        max_accel=max_accel,
        watchdog_timeout=0.0,
    )
    pubs = _state_pubs(probe)
    wait_for(lambda: pubs["ee"].get_subscription_count() > 0, 30, "the controller")
    rng = np.random.default_rng(1)
    stamps = []
    for i in range(60):
        stamp = 1_000_000_000 + i * 40_000_000
        stamps.append(stamp)
        ee = rng.uniform([1.05, 0.4, 0.42], [1.55, 1.1, 0.66])
        _publish_tick(
            pubs,
            stamp,
            ee,
            rng.uniform([1.05, 0.4, 0.42], [1.55, 1.1, 0.45]),
            rng.uniform([1.05, 0.4, 0.42], [1.55, 1.1, 0.66]),
        )
        time.sleep(0.04)  # the control period: a loaded machine's controller keeps up (depth-5 queues)
    # and a NaN state: zero motion
    nan_stamp = stamps[-1] + 40_000_000
    _publish_tick(pubs, nan_stamp, [math.nan, 0.7, 0.5], [1.3, 0.7, 0.42], [1.3, 0.7, 0.5])
    wait_for(lambda: any(c.stamp_ns == nan_stamp for _, c in _commands(probe)), 20, "all commands")
    cmds = sorted((c for _, c in _commands(probe) if c.stamp_ns in set(stamps)), key=lambda c: c.stamp_ns)
    assert len(cmds) >= 50
    v = np.array([c.action[:3] for c in cmds]) * 0.05 / 0.04
    assert np.all(np.linalg.norm(v, axis=1) <= max_speed + 1e-9)
    assert np.all(np.linalg.norm(np.diff(v, axis=0), axis=1) <= max_accel * 0.04 + 1e-9)
    assert np.all(np.abs([c.action[3] for c in cmds]) <= 1.0)
    assert np.max(np.linalg.norm(v, axis=1)) > 0.9 * max_speed  # the clamp was really engaged
    nan_cmd = next(c for _, c in _commands(probe) if c.stamp_ns == nan_stamp)
    assert np.all(nan_cmd.action[:3] == 0.0)
    assert statuses(probe, "controller", "guard")


def test_a_maze_tick_before_its_layout_waits_for_it_and_the_controller_lives_on(probe, procs) -> None:
    """Under load DDS can match the controller to the ticks before the latched layout reaches it:
    the tick waits (lockstep re-sends it), the process stays up, the layout's arrival answers."""
    from geometry_msgs.msg import PointStamped, PoseStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from lgr2_ros.world.maze_layout import MazeLayout

    probe.listen(names.GRIPPER_CMD, JointState)
    probe.listen(names.STATUS, convert.DiagnosticArray)
    probe.clear(names.GRIPPER_CMD)
    probe.clear(names.STATUS)
    p = procs.node("controller", task="maze", watchdog_timeout=0.0)
    ee = probe.publisher(names.EE_POSE, PoseStamped)
    subgoal = probe.publisher(names.SUBGOAL, PointStamped)
    wait_for(
        lambda: ee.get_subscription_count() > 0 and subgoal.get_subscription_count() > 0, 30, "the controller"
    )

    def tick(stamp: int) -> None:
        ee.publish(convert.pose_to_msg(data.Pose(stamp, np.array([1.1, 0.5, 0.42]))))
        subgoal.publish(convert.point_to_msg(data.Point(stamp, np.array([1.3, 0.7, 0.42]))))

    tick(3_000_000_000)
    wait_for(lambda: statuses(probe, "controller", "waiting"), 20, "the controller to wait for the layout")
    assert p.poll() is None and not _commands(probe)
    layout = MazeLayout.random(np.random.default_rng(0))
    layout_pub = probe.publisher(names.MAZE_LAYOUT, String)
    layout_pub.publish(String(data=data.dump_json("maze_layout", {"layout": layout.to_dict()})))
    time.sleep(0.5)
    tick(3_000_000_000)  # the lockstep bridge's re-send of the pending tick
    cmd = wait_for(lambda: _commands(probe), 20, "a command once the layout is known")[0][1]
    assert cmd.stamp_ns == 3_000_000_000 and np.any(cmd.action[:3] != 0)
    assert p.poll() is None


def test_a_best_effort_arm_driver_is_reported_as_qos_incompatible(probe, procs) -> None:
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    probe.listen(names.STATUS, convert.DiagnosticArray)
    procs.node("controller", task="reach", watchdog_timeout=0.0)
    driver = probe.node.create_publisher(
        PoseStamped, names.EE_POSE, QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    # the audit runs every 5 s; one report per endpoint, naming the topic and the policy
    report = wait_for(lambda: statuses(probe, "controller", "qos_incompatible"), 20, "the QoS report")
    assert names.EE_POSE in report[0].message and "best effort publisher" in report[0].message.lower()
    time.sleep(6.0)
    assert len(statuses(probe, "controller", "qos_incompatible")) == 1
    probe.node.destroy_publisher(driver)


def test_rt_priority_puts_every_thread_under_sched_fifo_or_says_why_not(procs) -> None:
    import os

    p = procs.node("controller", task="reach", rt_priority=5, watchdog_timeout=0.0)
    wait_for(lambda: "rt_priority" in procs.log("controller"), 30, "the rt_priority report")
    if "refused" in procs.log("controller"):  # no CAP_SYS_NICE here: reported, and still running
        assert p.poll() is None
        return
    threads = os.listdir(f"/proc/{p.pid}/task")
    assert len(threads) > 1  # the middleware's threads too, not just the executor's
    assert all(os.sched_getscheduler(int(t)) == os.SCHED_FIFO for t in threads)
    assert os.sched_getparam(p.pid).sched_priority == 5


@pytest.mark.parametrize("task", ["pick_place", "maze"])  # the instruction names each task's own goal
def test_bench_ros_prints_ticks_and_latency_percentiles(task: str) -> None:
    cmd = [sys.executable, "-m", "lgr2_ros.cli", "bench", "ros", "--seconds", "4", "--rt-priority", "0"]
    out = subprocess.run(
        [*cmd, "--task", task],
        capture_output=True,
        text=True,
        timeout=240,
        check=True,
    ).stdout
    d = json.loads(out.strip().splitlines()[-1])
    assert d["task"] == task
    assert d["lockstep_ticks_per_s"] > 25  # faster than real time, whatever the machine's load
    assert 0 < d["latency_ms_p50"] <= d["latency_ms_p99"] <= d["latency_ms_max"]
    # The median command answers inside its 40 ms tick; the tail is the machine's (a CI box
    # under load showed a 187 ms maximum), so it is reported, not bounded.
    assert d["latency_ms_p50"] < 40
    assert d["latency_samples"] >= 25 and d["latency_rt_priority"] == 0
    assert d["gym_through_ros_steps_per_s"] > 0
    # the floor under the graph, measured in the same run: a bare rclpy round trip
    assert 0 < d["pingpong_ms_p50"] <= d["pingpong_ms_p99"] and d["pingpong_samples"] >= 25
    assert (
        0 < d["pingpong_events_ms_p50"] <= d["pingpong_events_ms_p99"] and d["pingpong_events_samples"] >= 25
    )
    assert d["executor"] == "events"  # the nodes' default
    assert d["latency_p50_over_pingpong"] > 0 and d["lockstep_tick_over_pingpong_p50"] > 0


def test_watchdog_stops_motion_within_its_timeout(probe, procs) -> None:
    from sensor_msgs.msg import JointState

    probe.listen(names.GRIPPER_CMD, JointState)
    probe.clear(names.GRIPPER_CMD)
    procs.node("controller", task="reach", watchdog_timeout=0.1)
    pubs = _state_pubs(probe)
    wait_for(lambda: pubs["ee"].get_subscription_count() > 0, 30, "the controller")
    last = 0.0
    for i in range(40):  # 25 Hz toward a far subgoal: the expert moves
        _publish_tick(
            pubs, 2_000_000_000 + i * 40_000_000, [1.1, 0.5, 0.5], [1.3, 0.7, 0.42], [1.5, 1.0, 0.6]
        )
        last = time.monotonic()
        time.sleep(0.04)
    moving = [c for t, c in _commands(probe) if t < last and np.any(c.action[:3] != 0)]
    assert moving, "the controller never moved"
    stop_t = wait_for(
        lambda: next((t for t, c in _commands(probe) if t > last and np.all(c.action[:3] == 0)), None),
        3,
        "a zero-motion command",
    )
    # 0.1 s timeout + 0.02 s watchdog period; the rest is margin for 2 loaded cores
    assert stop_t - last < 0.1 + 0.02 + 0.2, stop_t - last
    time.sleep(0.3)
    after = [c for t, c in _commands(probe) if t > stop_t]
    assert after and all(np.all(c.action[:3] == 0) for c in after)


def test_lockstep_resends_a_missed_camera_frame_with_its_tick(probe, procs) -> None:
    """A perception node that starts after the first frame still gets it: in lockstep nothing
    steps until someone answers, so a frame sent only once would deadlock a perceived-pose graph."""
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import Image

    probe.listen(names.EE_POSE, PoseStamped)
    probe.clear(names.EE_POSE)
    procs.node("sim_bridge", task="pick_place", mode="lockstep", camera_rate_hz=5.0, width=64, height=48)
    first = wait_for(lambda: probe.messages(names.EE_POSE), 30, "the first tick")[0][1]
    probe.listen(names.COLOR_IMAGE, Image)  # subscribes after the first frame went out
    probe.clear(names.COLOR_IMAGE)
    frame = wait_for(lambda: probe.messages(names.COLOR_IMAGE), 10, "a re-sent camera frame")[0][1]
    assert (frame.header.stamp.sec, frame.header.stamp.nanosec) == (
        first.header.stamp.sec,
        first.header.stamp.nanosec,
    )
    assert (frame.width, frame.height) == (64, 48)


def test_rejected_instruction_reports_and_nothing_moves(probe, procs) -> None:
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import String

    probe.listen(names.STATUS, convert.DiagnosticArray)
    probe.listen(names.EE_POSE, PoseStamped)
    probe.listen(names.SUBGOAL, convert.PointStamped)
    for node, extra in (
        ("sim_bridge", {"mode": "realtime"}),
        ("language", {}),
        ("planner", {"use_sim_time": True}),
        ("controller", {"use_sim_time": True}),
    ):
        procs.node(node, task="pick_place", **extra)
    pub = probe.publisher(names.INSTRUCTION, String)
    wait_for(lambda: pub.get_subscription_count() >= 2, 30, "language and planner")
    wait_for(lambda: len(probe.messages(names.EE_POSE)) > 5, 30, "state ticks")
    pub.publish(String(data="hold the block at x 3.0, y 0.8, z 0.5"))
    rejected = wait_for(lambda: statuses(probe, "language", "rejected"), 20, "the rejection")
    assert "outside the table" in rejected[0].message
    t0 = time.monotonic()
    time.sleep(1.0)
    poses = [convert.pose_from_msg(m).position for t, m in probe.messages(names.EE_POSE) if t > t0 - 0.1]
    assert len(poses) > 10
    assert np.max(np.ptp(np.array(poses), axis=0)) < 1e-4
    assert not probe.messages(names.SUBGOAL)


def test_reward_params_of_another_task_are_refused_on_status_and_the_nodes_live_on(
    tmp_path, probe, procs
) -> None:
    import hashlib

    from std_msgs.msg import String

    from lgr2_ros.language import translate

    probe.listen(names.STATUS, convert.DiagnosticArray)
    policy = ROOT / "policies" / "pick_place" / "lgr2"
    summary = tmp_path / "summary.json"
    planner = procs.node("planner", task="pick_place")
    ev = procs.start(
        "evaluate",
        node_cmd("evaluate", task="pick_place", policy=str(policy), episodes=1, summary=str(summary)),
        stdout=subprocess.PIPE,
    )
    pub = probe.publisher(names.REWARD_PARAMS, String)
    wait_for(lambda: pub.get_subscription_count() >= 2, 30, "planner and evaluate")
    maze = translate("maze", "go to the bottom right room")
    pub.publish(String(data=maze.to_json()))
    mismatch = "reward params were made for task 'maze', not 'pick_place'"
    for node in ("planner", "evaluate"):
        (refused,) = wait_for(lambda n=node: statuses(probe, n, "bad_input"), 20, f"{node} refusing")
        assert mismatch in refused.message and refused.level == 1
        assert refused.values["instruction"] == "go to the bottom right room"
    time.sleep(0.5)
    assert planner.poll() is None and ev.poll() is None
    good = translate("pick_place", "hold the block at x 1.3, y 0.75, z 0.6")
    pub.publish(String(data=good.to_json()))
    wait_for(lambda: statuses(probe, "planner", "goal"), 20, "the planner taking a pick_place goal")
    ev.send_signal(signal.SIGINT)
    out, _ = ev.communicate(timeout=20)
    line = json.loads(out.decode().strip().splitlines()[-1])
    sha = hashlib.sha256((policy / "metadata.json").read_bytes()).hexdigest()
    ran = {"policy": str(policy), "algorithm": "lgr2", "policy_sha256": sha}
    assert {k: line[k] for k in ran} == ran
    assert {k: json.loads(summary.read_text())[k] for k in ran} == ran


def test_sigint_to_the_evaluator_leaves_a_readable_bag(tmp_path, procs) -> None:
    from rosbags.rosbag2 import Reader

    bag = tmp_path / "bag"
    for node, extra in (
        ("sim_bridge", {"mode": "lockstep", "start_paused": True}),
        ("language", {}),
        ("planner", {"use_sim_time": True}),
        ("controller", {"use_sim_time": True, "watchdog_timeout": 0.0, "subgoal_sync": "stamp"}),
    ):
        procs.node(node, task="bin", **extra)
    ev = procs.start(
        "evaluate",
        node_cmd("evaluate", task="bin", episodes=1000, bag=str(bag), use_sim_time=True),
        stdout=subprocess.PIPE,
    )
    wait_for(lambda: procs.log("evaluate").count("episode_end") >= 2, 60, "two finished episodes")
    time.sleep(0.5)  # and SIGINT in the middle of the next one
    ev.send_signal(signal.SIGINT)
    out, _ = ev.communicate(timeout=20)
    assert ev.returncode == 0
    summary = json.loads(out.decode().strip().splitlines()[-1])
    assert summary["interrupted"] is True
    with Reader(bag) as reader:
        n = sum(1 for _ in reader.messages())
        assert n == reader.message_count > 0
        topics = {c.topic for c in reader.connections if c.msgcount}
    assert {names.EE_POSE, names.GRIPPER_CMD, names.STATUS, names.REWARD_PARAMS} <= topics


def test_the_evaluator_waits_to_be_matched_to_a_controller_before_scoring(procs) -> None:
    for node, extra in (
        ("sim_bridge", {"mode": "lockstep", "start_paused": True}),
        ("language", {}),
        ("planner", {"use_sim_time": True}),
    ):
        procs.node(node, task="pick_place", **extra)
    ev = procs.start(
        "evaluate",
        node_cmd("evaluate", task="pick_place", episodes=1, graph_timeout=8.0, use_sim_time=True),
        stdout=subprocess.PIPE,
    )
    out, _ = ev.communicate(timeout=60)
    assert ev.returncode == 1
    assert f"graph still lacks a publisher of {names.GRIPPER_CMD}" in procs.log("evaluate")
    assert json.loads(out.decode().strip().splitlines()[-1])["episodes"] == 0


def test_train_fine_tunes_through_the_graph_and_evaluate_runs_there(tmp_path) -> None:
    """In-process for 300 steps, then the same run continued through a lockstep sim_bridge."""
    run = tmp_path / "run"
    base = [sys.executable, "-m", "lgr2_ros.cli"]
    train = [*base, "train", "--task", "reach", "--algo", "sac", "--no-progress", "--no-tensorboard"]
    train += ["--set", "warmup_steps=100", "--set", "eval_every_steps=100", "--set", "eval_episodes=2"]
    subprocess.run([*train, "--steps", "300", "--out", str(run)], check=True, timeout=120)
    line = subprocess.run(
        [*train, "--steps", "500", "--out", str(run), "--through-ros", "--export", str(tmp_path / "policy")],
        check=True,
        timeout=180,
        capture_output=True,
        text=True,
    ).stdout
    assert json.loads(line.strip().splitlines()[-1])["steps"] == 500
    rows = (run / "metrics.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 5  # header + one evaluation every 100 steps, in-process then graph
    assert (run / "ros_logs" / "sim_bridge.log").exists()
    ev = subprocess.run(
        [*base, "evaluate", "--policy", str(tmp_path / "policy"), "--episodes", "2", "--through-ros"],
        check=True,
        timeout=120,
        capture_output=True,
        text=True,
    ).stdout
    result = json.loads(ev.strip().splitlines()[-1])
    assert result["episodes"] == 2 and 0.0 <= result["success_rate"] <= 1.0


EXECUTABLES = {
    "sim_bridge": {"task": "maze", "mode": "lockstep", "seed": 4},
    "perception": {"task": "pick_place", "use_sim_time": False},
    "language": {"task": "maze", "backend": "rules", "executor": "single_threaded"},  # rclpy's default
    "planner": {"task": "bin", "k": 4},
    "controller": {"task": "maze", "max_speed": 0.5},
    "evaluate": {"task": "maze", "episodes": 0},
}


def test_every_executable_takes_ros_args_and_exits_cleanly_on_sigint(tmp_path) -> None:
    ps = Processes(tmp_path)
    try:
        for node, params in EXECUTABLES.items():
            ps.node(node, **params)
        time.sleep(6.0)
        alive = {n: p.poll() for n, p in ps.procs}
        codes = ps.stop_all(grace=10.0)
    finally:
        ps.stop_all()
    logs = {n: ps.log(n)[-500:] for n, _ in ps.procs}
    # evaluate with 0 episodes finishes by itself with 0; everything else must still be running
    assert all(c is None for n, c in alive.items() if n != "evaluate"), (alive, logs)
    assert codes == dict.fromkeys(EXECUTABLES, 0), (codes, logs)


def test_gym_adapter_through_the_graph_matches_the_in_process_env(procs) -> None:
    import lgr2_ros.envs as lgr2_envs
    from lgr2_ros.nodes.gym_env import RosGraphEnv

    procs.node("sim_bridge", task="pick_place", mode="lockstep")
    ros_env = RosGraphEnv("pick_place", timeout=30.0)
    local = lgr2_envs.make("pick_place", width=16, height=16).unwrapped
    try:
        obs, _ = ros_env.reset(seed=7)
        ref, _ = local.reset(seed=7)
        np.testing.assert_allclose(obs["observation"][:11], ref["observation"][:11], atol=1e-9)
        np.testing.assert_array_equal(obs["desired_goal"], ref["desired_goal"])
        rng = np.random.default_rng(0)
        for _ in range(15):
            a = rng.uniform(-1, 1, 4)
            obs, reward, *_ = ros_env.step(a)
            ref, ref_reward, *_ = local.step(a)
            np.testing.assert_allclose(obs["observation"][:11], ref["observation"][:11], atol=1e-9)
            assert reward == ref_reward
    finally:
        ros_env.close()
        local.close()


# -- parameters over DDS: the standard services on every node, descriptors, live limits ------------
def _call(probe, srv_type, service: str, request, timeout: float = 20.0):
    client = probe.node.create_client(srv_type, service)
    try:
        assert client.wait_for_service(timeout_sec=timeout), f"no {service}"
        future = client.call_async(request)
        wait_for(future.done, timeout, service)
        return future.result()
    finally:
        probe.node.destroy_client(client)


def _get(probe, node: str, name: str):
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    (value,) = _call(
        probe, GetParameters, f"/{node}/get_parameters", GetParameters.Request(names=[name])
    ).values
    return parameter_value_to_python(value)


def _set(probe, node: str, name: str, value):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    (result,) = _call(probe, SetParameters, f"/{node}/set_parameters", req).results
    return result


def test_every_node_serves_its_described_parameters(probe, procs) -> None:
    from rcl_interfaces.srv import DescribeParameters, ListParameters

    from lgr2_ros.graph.defaults import NODE_DEFAULTS, PARAM_INFO

    procs.node("sim_bridge", task="pick_place", mode="realtime", start_paused=True)
    for node in ("perception", "language", "planner", "controller"):
        procs.node(node, task="pick_place", use_sim_time=True)
    procs.node("evaluate", task="pick_place", episodes=1000, graph_timeout=120.0, use_sim_time=True)
    for node, row in NODE_DEFAULTS.items():
        listed = _call(
            probe, ListParameters, f"/{node}/list_parameters", ListParameters.Request(), timeout=60
        ).result.names
        assert set(row) <= set(listed), node
        assert _get(probe, node, "task") == "pick_place"
        described = _call(
            probe,
            DescribeParameters,
            f"/{node}/describe_parameters",
            DescribeParameters.Request(names=list(row)),
        ).descriptors
        for d in described:
            info = PARAM_INFO[node][d.name]
            assert d.description == info.description and d.read_only == info.read_only, (node, d.name)
        refused = _set(probe, node, "task", "maze")  # needs a restart: read-only
        assert not refused.successful and "read-only" in refused.reason
        assert _get(probe, node, "task") == "pick_place"
    # a live parameter is set; one out of its range is refused with the reason, the old value kept
    for node, name, good, bad in (
        ("sim_bridge", "cmd_timeout", 0.2, 99.0),
        ("perception", "report_every", 5, 0),
        ("controller", "max_accel", 10.0, -1.0),
    ):
        assert _set(probe, node, name, good).successful, (node, name)
        assert _get(probe, node, name) == good
        refused = _set(probe, node, name, bad)
        assert not refused.successful and "out of range" in refused.reason, refused.reason
        assert _get(probe, node, name) == good
        wrong_type = _set(probe, node, name, "fast")
        assert not wrong_type.successful and "type" in wrong_type.reason


def test_a_live_max_speed_is_obeyed_at_the_next_tick(tmp_path, probe, procs) -> None:
    _adversarial_policy(tmp_path / "policy")
    probe.listen(names.GRIPPER_CMD, convert.JointState)
    probe.clear(names.GRIPPER_CMD)
    procs.node("controller", task="pick_place", policy=str(tmp_path / "policy"), watchdog_timeout=0.0)
    pubs = _state_pubs(probe)
    wait_for(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), 30, "all four inputs")
    rng = np.random.default_rng(2)

    def tick(i: int) -> float:
        stamp = 2_000_000_000 + i * 40_000_000
        state = [rng.uniform([1.05, 0.4, 0.42], [1.55, 1.1, hi]) for hi in (0.66, 0.45, 0.66)]
        for _ in range(10):  # a tick lost to discovery is sent again (the same answer comes back)
            _publish_tick(pubs, stamp, *state)
            try:
                cmd = wait_for(
                    lambda: [c for _, c in _commands(probe) if c.stamp_ns == stamp], 2, f"tick {i}"
                )[0]
            except AssertionError:
                continue
            return float(np.linalg.norm(cmd.action[:3])) * 0.05 / 0.04
        raise AssertionError(f"no command for tick {i}")

    fast = [tick(i) for i in range(10)]
    assert max(fast) > 0.9  # the default 1.0 m/s clamp is engaged
    assert _set(probe, "controller", "max_speed", 0.2).successful
    slow = [tick(i) for i in range(10, 20)]
    assert max(slow) <= 0.2 + 1e-9 and slow[0] <= 0.2 + 1e-9  # from the first tick after the set on
    assert max(slow) > 0.18
    refused = _set(probe, "controller", "max_speed", 50.0)
    assert not refused.successful and "out of range" in refused.reason
    assert _get(probe, "controller", "max_speed") == 0.2
    assert max(tick(i) for i in range(20, 25)) <= 0.2 + 1e-9


def test_an_instruction_over_the_size_limit_is_rejected_with_the_reason(probe, procs) -> None:
    from std_msgs.msg import String

    probe.listen(names.STATUS, convert.DiagnosticArray)
    probe.listen(names.REWARD_PARAMS, String)
    probe.clear(names.STATUS)
    probe.clear(names.REWARD_PARAMS)
    procs.node("language", task="pick_place")
    pub = probe.publisher(names.INSTRUCTION, String)
    wait_for(lambda: pub.get_subscription_count() >= 1, 30, "the language node")
    pub.publish(String(data="pick up the block and hold it at x 1.35, y 0.80, z 0.55 " + "x" * 1_000_000))
    rejected = wait_for(lambda: statuses(probe, "language", "rejected"), 20, "the rejection")
    assert f"the limit is {names.MAX_INSTRUCTION_BYTES}" in rejected[0].message
    assert rejected[0].values["reason"] == "InstructionTooLong"
    assert len(rejected[0].values["instruction"]) < 100  # not echoed in full
    # nothing translated (a latched message of an earlier test's language node may still arrive)
    assert all(len(json.loads(m.data)["instruction"]) < 4096 for _, m in probe.messages(names.REWARD_PARAMS))
    pub.publish(String(data="pick up the block and hold it at x 1.35, y 0.80, z 0.55"))
    wait_for(lambda: statuses(probe, "language", "accepted"), 20, "a short instruction accepted")
