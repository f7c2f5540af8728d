"""The standard arm command through real DDS: MoveIt Servo twists and a gripper forward command.

A Servo-like subscriber (the probe) checks what the controller sends; the probe as the controller
checks what a lockstep sim_bridge obeys; and an evaluation through the servo path equals one
through /lgr2/gripper_cmd on the same seeds.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest
from ros_helpers import ROOT, Probe, statuses, wait_for
from test_ros_graph import _adversarial_policy, _publish_tick, _state_pubs

from lgr2_msgs_py import convert, data, names
from lgr2_ros.control.servo import action_of_twist
from lgr2_ros.world import workspace as ws

DT_NS = round(ws.CONTROL_DT * 1e9)


@pytest.fixture(scope="module")
def probe():
    p = Probe()
    yield p
    p.close()


def _stamp(m) -> int:
    return convert.stamp_ns(m.header.stamp)


def test_servo_twists_are_the_clamped_command_and_a_stale_state_gives_a_zero_twist(
    tmp_path, probe, procs
) -> None:
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    _adversarial_policy(tmp_path / "policy")  # 40x the action range: the clamp works on every tick
    for topic, kind in (
        (names.SERVO_TWIST, TwistStamped),
        (names.GRIPPER_COMMANDS, Float64MultiArray),
        (names.GRIPPER_CMD, JointState),
    ):
        probe.listen(topic, kind)
        probe.clear(topic)
    max_speed, max_accel, timeout = 0.3, 5.0, 0.1
    procs.node(
        "controller",
        task="pick_place",
        policy=str(tmp_path / "policy"),
        command_interface="servo",
        max_speed=max_speed,
        max_accel=max_accel,
        watchdog_timeout=timeout,
    )
    pubs = _state_pubs(probe)
    wait_for(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), 30, "the controller")
    wait_for(lambda: probe.node.count_publishers(names.SERVO_TWIST) > 0, 10, "the twist publisher")
    rng = np.random.default_rng(3)
    last = 0.0
    for i in range(40):  # 25 Hz: the state stays fresh
        _publish_tick(
            pubs,
            3_000_000_000 + i * DT_NS,
            rng.uniform([1.05, 0.4, 0.42], [1.55, 1.1, 0.66]),
            rng.uniform([1.05, 0.4, 0.42], [1.55, 1.1, 0.45]),
            rng.uniform([1.05, 0.4, 0.42], [1.55, 1.1, 0.66]),
        )
        last = time.monotonic()
        time.sleep(ws.CONTROL_DT)
    stop_t = wait_for(
        lambda: next(
            (
                t
                for t, m in probe.messages(names.SERVO_TWIST)
                if t > last and _stamp(m) == names.WATCHDOG_STAMP_NS
            ),
            None,
        ),
        5,
        "a watchdog twist",
    )
    # within 0.15 s of the state going stale (timeout after the last tick); margin for 2 loaded cores
    assert stop_t - (last + timeout) < 0.15, stop_t - last
    records = {
        _stamp(m): np.array(m.position)
        for _, m in probe.messages(names.GRIPPER_CMD)
        if m.header.frame_id != names.WATCHDOG_FRAME
    }
    twists = [m for _, m in probe.messages(names.SERVO_TWIST) if _stamp(m) in records]
    assert len(twists) >= 30, len(twists)
    speeds = []
    for m in twists:
        t = convert.twist_from_msg(m)
        action = records[t.stamp_ns]
        assert t.frame_id == names.BASE_FRAME and np.all(t.angular == 0.0)
        # m/s = the clamped offset (action x 0.05 m) per control period (0.04 s), to float precision
        np.testing.assert_allclose(
            t.linear, action[:3] * ws.ACTION_SCALE / ws.CONTROL_DT, rtol=1e-12, atol=1e-15
        )
        np.testing.assert_array_equal(action_of_twist(t.linear, action[3])[:3], action[:3])  # clamped: exact
        speeds.append(float(np.linalg.norm(t.linear)))
    assert max(speeds) <= max_speed + 1e-9 and max(speeds) > 0.9 * max_speed  # the clamp was engaged
    # one gripper value per answer, sent with it: the answers' grips in the order they went out
    grips = [float(m.data[0]) for _, m in probe.messages(names.GRIPPER_COMMANDS)]
    answered = [float(m.position[3]) for _, m in probe.messages(names.GRIPPER_CMD) if _stamp(m) in records]
    assert len(grips) >= 30 and grips == answered[len(answered) - len(grips) :]
    stops = [convert.twist_from_msg(m) for t, m in probe.messages(names.SERVO_TWIST) if t >= stop_t]
    assert stops and all(s.frame_id == names.BASE_FRAME and np.all(s.linear == 0.0) for s in stops)


def test_a_lockstep_bridge_steps_on_a_twist_with_its_gripper_value_never_on_a_watchdog_stop(
    probe, procs
) -> None:
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from std_msgs.msg import Float64MultiArray

    import lgr2_ros.envs as lgr2_envs

    probe.listen(names.EE_POSE, PoseStamped)
    probe.listen(names.STATUS, convert.DiagnosticArray)
    probe.clear(names.EE_POSE)
    procs.node(
        "sim_bridge", task="pick_place", mode="lockstep", command_interface="servo", lockstep_resend=0.2
    )
    twist_pub = probe.publisher(names.SERVO_TWIST, TwistStamped)
    grip_pub = probe.publisher(names.GRIPPER_COMMANDS, Float64MultiArray)
    wait_for(
        lambda: twist_pub.get_subscription_count() > 0 and grip_pub.get_subscription_count() > 0,
        30,
        "the bridge's servo subscriptions",
    )
    lgr2_readers = {i.node_name for i in probe.node.get_subscriptions_info_by_topic(names.GRIPPER_CMD)}
    assert "sim_bridge" not in lgr2_readers  # it obeys the servo topics only

    def ticks() -> dict[int, np.ndarray]:
        return {_stamp(m): convert.pose_from_msg(m).position for _, m in probe.messages(names.EE_POSE)}

    first = min(wait_for(ticks, 30, "the first tick"))
    local = lgr2_envs.make("pick_place", width=16, height=16).unwrapped
    try:
        local.reset(seed=0)  # the bridge's first reset uses its seed parameter, 0
        np.testing.assert_allclose(ticks()[first], local.grip_pos, atol=1e-12)

        def twist(stamp: int, linear, frame: str = names.BASE_FRAME) -> None:
            twist_pub.publish(convert.twist_to_msg(data.Twist(stamp, np.asarray(linear, float), frame)))

        twist(names.WATCHDOG_STAMP_NS, [1.25, 0.0, 0.0])  # a watchdog stop (here not even zero)
        twist(first, [0.0, 1.0, 0.0], frame="tool_flange")  # a frame the sim does not obey
        wait_for(lambda: statuses(probe, "sim_bridge", "bad_command"), 10, "the refused frame")
        linear = np.array([0.3, -0.2, 0.5])
        twist(first, linear)  # the answer's twist overtakes its gripper value
        wait_for(
            lambda: statuses(probe, "sim_bridge", "waiting"), 10, "the bridge waiting for a gripper value"
        )
        assert set(ticks()) == {first}  # re-sent, never stepped
        grip_pub.publish(convert.gripper_command_to_msg(-0.5))
        second = first + DT_NS
        wait_for(lambda: second in ticks(), 10, "the step")
        local.step(action_of_twist(linear, -0.5))
        np.testing.assert_allclose(ticks()[second], local.grip_pos, atol=1e-9)
        grip_pub.publish(convert.gripper_command_to_msg(1.0))  # the usual order: gripper, then twist
        twist(second, -linear)
        wait_for(lambda: second + DT_NS in ticks(), 10, "the second step")
        local.step(action_of_twist(-linear, 1.0))
        np.testing.assert_allclose(ticks()[second + DT_NS], local.grip_pos, atol=1e-9)
    finally:
        local.close()


def _evaluate(tmp_path, *extra: str) -> dict:
    policy = str(ROOT / "policies" / "pick_place" / "lgr2")
    cmd = [sys.executable, "-m", "lgr2_ros.cli", "bringup", "--task", "pick_place", "--mode", "lockstep"]
    cmd += [
        "--policy",
        policy,
        "--evaluate",
        "3",
        "--seed",
        "11",
        *extra,
        "--log-dir",
        str(tmp_path / "logs"),
    ]
    r = subprocess.run(
        cmd,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=240,
    )
    logs = "".join(p.read_text()[-2000:] for p in (tmp_path / "logs").glob("*.log"))
    assert r.returncode == 0, r.stderr + logs
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_lockstep_evaluation_through_the_servo_path_equals_the_lgr2_path(tmp_path) -> None:
    from lgr2_ros.bagio.report import read_bag

    runs = {}
    for interface in ("lgr2", "servo"):
        bag = tmp_path / interface / "bag"
        summary = _evaluate(tmp_path / interface, "--command-interface", interface, "--bag", str(bag))
        runs[interface] = (summary, read_bag(bag))
    (lgr2, lgr2_bag), (servo, servo_bag) = runs["lgr2"], runs["servo"]
    assert lgr2["episodes"] == 3 and lgr2["success_rate"] > 0
    different = {k for k in lgr2 if k != "bag" and lgr2[k] != servo[k]}
    assert not different, {k: (lgr2[k], servo[k]) for k in different}
    # not just the rounded summary: every tick of every episode (sim time may start a few ticks
    # apart: count from each episode's first tick; an unclamped action may come back 2 ulps off)
    for a, b in zip(lgr2_bag.episodes, servo_bag.episodes, strict=True):
        ticks_a, ticks_b = (np.array(e.data.stamps_ns) - e.data.stamps_ns[0] for e in (a, b))
        assert len(a.data.ee) > 10 and np.array_equal(ticks_a, ticks_b)
        np.testing.assert_allclose(np.array(a.data.ee), np.array(b.data.ee), rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.array(a.data.achieved), np.array(b.data.achieved), rtol=0, atol=1e-9)
    assert lgr2_bag.counts.get(names.SERVO_TWIST, 0) == 0 and servo_bag.counts[names.SERVO_TWIST] > 0
    assert "obeys the servo command" in (tmp_path / "servo" / "logs" / "sim_bridge.log").read_text()
