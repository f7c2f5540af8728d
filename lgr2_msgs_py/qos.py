"""rclpy QoS profiles of the contract's QosSpec values."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from lgr2_msgs_py.names import IMAGE_RELIABILITIES, IMAGES, IMAGES_WRITER, TOPIC_BY_NAME, QosSpec

# The contract's depths (5-10 for the per-tick streams) are what a consumer needs. A reliable
# KEEP_LAST writer forgets samples beyond its own depth even when a lagging reader has not
# acknowledged them, so our writers keep WRITER_DEPTH samples of every reliable volatile
# stream and the recorder (evaluate) reads them RECORDER_DEPTH deep: a bag on a loaded
# machine then holds every tick. Latched and best-effort topics keep their depth (a latched
# writer replays its whole history to late joiners; a best-effort one never resends).
WRITER_DEPTH = 200
RECORDER_DEPTH = 1000
# tf2_ros' listeners read both TF topics 100 deep: several static broadcasters (arm, camera,
# calibration) each latch one message, and a depth-1 reader keeps only the last of those it is
# handed at once. Our nodes' TF readers do the same.
TF_LISTENER_DEPTH = 100


def profile(spec: QosSpec, depth: int | None = None) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth if depth is None else depth,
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
    """The QoS a topic of the contract is subscribed (and, by foreign nodes, published) with."""
    return profile(TOPIC_BY_NAME[name].qos)


def _buffered(spec: QosSpec) -> bool:
    return spec.reliability == "reliable" and spec.durability == "volatile"


def for_publisher(name: str) -> QoSProfile:
    """The contract's QoS with a writer history of at least WRITER_DEPTH (see above); camera
    topics are written reliable (IMAGES_WRITER), which readers of either reliability match."""
    spec = TOPIC_BY_NAME[name].qos
    if spec == IMAGES:
        return profile(IMAGES_WRITER)
    return profile(spec, max(spec.depth, WRITER_DEPTH) if _buffered(spec) else None)


def for_image_reader(name: str, reliability: str) -> QoSProfile:
    """A camera topic read ``best_effort`` (a RealSense driver's stream) or ``reliable`` (every
    frame of the sim bridge's reliable writer)."""
    if reliability not in IMAGE_RELIABILITIES:
        raise ValueError(
            f"image_reliability must be one of {', '.join(IMAGE_RELIABILITIES)}, got {reliability!r}"
        )
    spec = TOPIC_BY_NAME[name].qos
    return profile(QosSpec(reliability, spec.durability, spec.depth))


def for_recorder(spec: QosSpec) -> QoSProfile:
    """The contract's QoS with a reader history of at least RECORDER_DEPTH (see above)."""
    return profile(spec, max(spec.depth, RECORDER_DEPTH) if _buffered(spec) else None)


def for_tf_listener(name: str) -> QoSProfile:
    """/tf or /tf_static as tf2_ros' listeners read them (the contract's QoS, TF_LISTENER_DEPTH deep)."""
    spec = TOPIC_BY_NAME[name].qos
    return profile(spec, max(spec.depth, TF_LISTENER_DEPTH))
