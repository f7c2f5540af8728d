"""Bags written here with rosbags' own CDR, message by message, the way the evaluate node records them."""

from __future__ import annotations

import json

import numpy as np

from lgr2_msgs_py import names
from lgr2_ros.bagio.recorder import BagRecorder, typestore

T0 = 1_000_000_000
DT = 40_000_000


class Bag:
    """A bag written message by message with rosbags' own CDR, in the order a test chooses."""

    def __init__(self, path, images: bool = False) -> None:
        self.store = typestore()
        self.rec = BagRecorder(path)
        self.clock = 0
        topics = {names.STATUS, names.EE_POSE, names.OBJECT_POSE, names.GRIPPER_CMD, names.REWARD_PARAMS}
        topics.add(names.KITCHEN_DEVICES)
        if images:
            topics |= {names.COLOR_IMAGE, names.DEPTH_IMAGE}
        for spec in names.TOPICS:
            if spec.name in topics:
                self.rec.add_topic(spec.name, spec.type, spec.qos)

    def _t(self, stamp_ns: int):
        sec, nanosec = divmod(stamp_ns, 10**9)
        return self.store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)

    def _header(self, stamp_ns: int, frame: str = "world"):
        return self.store.types["std_msgs/msg/Header"](stamp=self._t(stamp_ns), frame_id=frame)

    def _write(self, topic: str, msg, msgtype: str) -> None:
        self.clock += 1_000_000
        self.rec.write(topic, self.clock, bytes(self.store.serialize_cdr(msg, msgtype)))

    def status(self, event: str, **values) -> None:
        ty = self.store.types
        kv = [ty["diagnostic_msgs/msg/KeyValue"](key=k, value=str(v)) for k, v in values.items()]
        kv.append(ty["diagnostic_msgs/msg/KeyValue"](key=names.STATUS_EVENT_KEY, value=event))
        st = ty["diagnostic_msgs/msg/DiagnosticStatus"](
            level=0, name="evaluate", message=event, hardware_id="", values=kv
        )
        arr = ty["diagnostic_msgs/msg/DiagnosticArray"](header=self._header(0), status=[st])
        self._write(names.STATUS, arr, "diagnostic_msgs/msg/DiagnosticArray")

    def ee(self, stamp_ns: int, xyz, topic: str = names.EE_POSE) -> None:
        ty = self.store.types
        pose = ty["geometry_msgs/msg/Pose"](
            position=ty["geometry_msgs/msg/Point"](x=xyz[0], y=xyz[1], z=xyz[2]),
            orientation=ty["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        msg = ty["geometry_msgs/msg/PoseStamped"](header=self._header(stamp_ns), pose=pose)
        self._write(topic, msg, "geometry_msgs/msg/PoseStamped")

    def devices(self, stamp_ns: int, angles: dict[str, float]) -> None:
        """The kitchen's device joints: ``angles`` by name, every other device at 0."""
        q = np.array([angles.get(n, 0.0) for n in names.KITCHEN_DEVICE_JOINTS], dtype=np.float64)
        msg = self.store.types["sensor_msgs/msg/JointState"](
            header=self._header(stamp_ns, ""),
            name=list(names.KITCHEN_DEVICE_JOINTS),
            position=q,
            velocity=np.zeros_like(q),
            effort=np.zeros(0),
        )
        self._write(names.KITCHEN_DEVICES, msg, "sensor_msgs/msg/JointState")

    def command(self, stamp_ns: int, action) -> None:
        msg = self.store.types["sensor_msgs/msg/JointState"](
            header=self._header(stamp_ns, "ee"),
            name=["dx", "dy", "dz", "grip"],
            position=np.asarray(action, dtype=np.float64),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        self._write(names.GRIPPER_CMD, msg, "sensor_msgs/msg/JointState")

    def reward_params(self, goal) -> None:
        body = json.dumps({"task": "reach", "goal": list(goal), "tolerance": 0.05})
        msg = self.store.types["std_msgs/msg/String"](data=body)
        self._write(names.REWARD_PARAMS, msg, "std_msgs/msg/String")

    def image(
        self, stamp_ns: int, pixels: np.ndarray, encoding: str = "rgb8", topic: str = names.COLOR_IMAGE
    ):
        """An image as a camera driver publishes it (rows of ``step`` bytes, here without padding)."""
        px = np.ascontiguousarray(pixels)
        h, w = px.shape[:2]
        msg = self.store.types["sensor_msgs/msg/Image"](
            header=self._header(stamp_ns, names.OPTICAL_FRAME),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=px.nbytes // h,
            data=np.frombuffer(px.tobytes(), dtype=np.uint8),
        )
        self._write(topic, msg, "sensor_msgs/msg/Image")
