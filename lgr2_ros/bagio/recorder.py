"""A rosbag2 MCAP writer for CDR bytes received from DDS (rclpy's raw subscriptions).

rosbags' CDR bytes are identical to rclpy's, so a node can hand over what DDS delivered
without deserializing it. ``close`` is idempotent and is called from the node's SIGINT
path: an interrupted evaluation still leaves a bag that rosbags (and ros2 bag) read.
"""

from __future__ import annotations

from pathlib import Path

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from lgr2_msgs_py.names import QosSpec

_INFINITE = QosTime(0x7FFFFFFF, 0xFFFFFFFF)


def typestore():
    return get_typestore(Stores.ROS2_JAZZY)


def rosbags_qos(spec: QosSpec) -> Qos:
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=spec.depth,
        reliability=QosReliability.RELIABLE if spec.reliability == "reliable" else QosReliability.BEST_EFFORT,
        durability=(
            QosDurability.TRANSIENT_LOCAL if spec.durability == "transient_local" else QosDurability.VOLATILE
        ),
        deadline=_INFINITE,
        lifespan=_INFINITE,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INFINITE,
        avoid_ros_namespace_conventions=False,
    )


class BagRecorder:
    """One bag directory; topics are declared once, then messages appended in arrival order."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._store = typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self.count = 0
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, qos: QosSpec) -> None:
        if topic not in self._connections:
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self._store, offered_qos_profiles=[rosbags_qos(qos)]
            )

    def write(self, topic: str, timestamp_ns: int, cdr: bytes) -> None:
        if self.closed:
            return
        self._writer.write(self._connections[topic], int(timestamp_ns), cdr)
        self.count += 1

    def set_custom_data(self, key: str, value: str) -> None:
        self._writer.set_custom_data(key, value)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._writer.close()
