"""The perception node's block tracker through real DDS: a lockstep sim_bridge with its camera, the
perception node, and a probe that answers every tick with zero motion (so the bridge steps)."""

from __future__ import annotations

import numpy as np
import pytest
from ros_helpers import Probe, wait_for

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_topic

LEAD_NS = 40_000_000  # filter_lead 0.04 s: each tick's estimate is for the next tick


@pytest.fixture(scope="module")
def probe():
    """A probe that answers every tick with zero motion, at most 25 a second (a loaded machine
    drops none of the per-tick messages then): the lockstep bridge steps once per answer."""
    from geometry_msgs.msg import PoseStamped

    p = Probe()
    pub = p.publisher(names.GRIPPER_CMD, convert.JointState)
    pending: list[int] = []

    def tick(msg: PoseStamped) -> None:
        pending.append(convert.stamp_ns(msg.header.stamp))

    def answer() -> None:
        if pending:
            pub.publish(convert.command_to_msg(data.Command(pending[-1], np.zeros(4))))
            pending.clear()

    p.node.create_subscription(PoseStamped, names.EE_POSE, tick, for_topic(names.EE_POSE))
    p.node.create_timer(0.04, answer)
    yield p
    p.close()


def _stamps(probe: Probe, topic: str) -> list[int]:
    return [convert.stamp_ns(m.header.stamp) for _, m in probe.messages(topic)]


def _start(procs, filter_: str) -> None:
    procs.node(
        "sim_bridge",
        task="pick_place",
        mode="lockstep",
        camera_rate_hz=12.5,  # a frame every other tick
        width=320,
        height=240,
        use_sim_time=False,
    )
    procs.node("perception", task="pick_place", filter=filter_, use_sim_time=False)


def test_the_kalman_filter_publishes_every_tick_with_its_covariance(probe, procs) -> None:
    from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped

    for topic, ty in (
        (names.PERCEIVED_OBJECT_POSE, PoseStamped),
        (names.PERCEIVED_OBJECT_POSE_COV, PoseWithCovarianceStamped),
        (names.PERCEIVED_OBJECT_DETECTION, PoseStamped),
        (names.OBJECT_POSE, PoseStamped),
    ):
        probe.listen(topic, ty)
        probe.clear(topic)
    _start(procs, "kalman")
    wait_for(lambda: len(set(_stamps(probe, names.PERCEIVED_OBJECT_POSE))) >= 40, 90, "40 ticks' estimates")
    detections = _stamps(probe, names.PERCEIVED_OBJECT_DETECTION)
    filtered = set(_stamps(probe, names.PERCEIVED_OBJECT_POSE))
    assert detections and all(t % LEAD_NS == 0 for t in detections)  # the image's (a tick's) stamp
    # an estimate for (nearly) every tick of the last 30, each for the tick after it (the probe
    # may miss ticks of its own under load: the ticks are the 40 ms grid of sim time)
    last = max(filtered) - LEAD_NS
    since = [last - i * LEAD_NS for i in range(30)]
    covered = [t for t in since if t + LEAD_NS in filtered]
    assert len(covered) >= 27, sorted(t // LEAD_NS for t in filtered)[-40:]
    assert len(filtered) >= 1.5 * len(set(detections))  # between camera frames too
    truth = {convert.stamp_ns(m.header.stamp): m.pose.position for _, m in probe.messages(names.OBJECT_POSE)}
    compared = 0
    for _, m in probe.messages(names.PERCEIVED_OBJECT_POSE_COV)[-20:]:
        cov = np.array(m.pose.covariance).reshape(6, 6)
        np.testing.assert_allclose(cov, cov.T)
        assert np.all(np.linalg.eigvalsh(cov[:3, :3]) > 0) and np.all(np.diag(cov)[:3] < 1e-3)
        assert np.all(np.diag(cov)[3:] == 1e6)  # orientation: not estimated
        t = truth.get(convert.stamp_ns(m.header.stamp) - LEAD_NS)
        if t is not None:  # the block at rest, the gripper far: within the detections' error
            p = m.pose.pose.position
            assert np.linalg.norm([p.x - t.x, p.y - t.y, p.z - t.z]) < 0.015
            compared += 1
    assert compared >= 5


def test_without_the_filter_the_raw_detections_are_the_perceived_pose(probe, procs) -> None:
    from geometry_msgs.msg import PoseStamped

    for topic in (names.PERCEIVED_OBJECT_POSE, names.PERCEIVED_OBJECT_DETECTION):
        probe.listen(topic, PoseStamped)
        probe.clear(topic)
    _start(procs, "none")
    wait_for(lambda: len(probe.messages(names.PERCEIVED_OBJECT_POSE)) >= 10, 90, "10 perceived poses")
    wait_for(
        lambda: (
            set(_stamps(probe, names.PERCEIVED_OBJECT_POSE)[:10])
            <= set(_stamps(probe, names.PERCEIVED_OBJECT_DETECTION))
        ),
        10,
        "the same poses on the detection topic",
    )
    assert probe.node.count_publishers(names.PERCEIVED_OBJECT_POSE_COV) == 0
