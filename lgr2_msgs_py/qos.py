"""rclpy QoS profiles of the contract's QosSpec values."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from lgr2_msgs_py.names import TOPIC_BY_NAME, QosSpec


def profile(spec: QosSpec) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE
        if spec.reliability == "reliable"
        else ReliabilityPolicy.BEST_EFFORT,
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL
            if spec.durability == "transient_local"
            else DurabilityPolicy.VOLATILE
        ),
    )


def for_topic(name: str) -> QoSProfile:
    """The QoS a topic of the contract is published and subscribed with."""
    return profile(TOPIC_BY_NAME[name].qos)
