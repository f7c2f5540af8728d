"""The bag report on bags written here (no ROS graph): episodes survive the topics' arrival order."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lgr2_msgs_py import names
from lgr2_ros.bagio.recorder import BagRecorder, typestore
from lgr2_ros.bagio.report import read_bag

T0 = 1_000_000_000
DT = 40_000_000
GOAL = (0.10, 0.20, 0.30)


class _Bag:
    """A bag written message by message with rosbags' own CDR, in the order a test chooses."""

    def __init__(self, path) -> None:
        self.store = typestore()
        self.rec = BagRecorder(path)
        self.clock = 0
        for spec in names.TOPICS:
            if spec.name in (names.STATUS, names.EE_POSE, names.GRIPPER_CMD, names.REWARD_PARAMS):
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

    def ee(self, stamp_ns: int, xyz) -> None:
        ty = self.store.types
        pose = ty["geometry_msgs/msg/Pose"](
            position=ty["geometry_msgs/msg/Point"](x=xyz[0], y=xyz[1], z=xyz[2]),
            orientation=ty["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        msg = ty["geometry_msgs/msg/PoseStamped"](header=self._header(stamp_ns), pose=pose)
        self._write(names.EE_POSE, msg, "geometry_msgs/msg/PoseStamped")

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


def _episode(bag: _Bag, index: int, start: int, path, reward_params_late: bool) -> int:
    if not reward_params_late:
        bag.reward_params(GOAL)
    bag.status(
        "episode_start",
        episode=index,
        start_ns=start,
        task="reach",
        goal=",".join(f"{v:.6f}" for v in GOAL),
        tolerance=0.05,
    )
    if reward_params_late:
        bag.reward_params(GOAL)
    for i, xyz in enumerate(path):
        bag.ee(start + i * DT, xyz)
        bag.command(start + i * DT, (0.1 * i, 0.0, 0.0, 0.0))
    end = start + (len(path) - 1) * DT
    bag.status("episode_end", episode=index, start_ns=start, end_ns=end, success=True)
    return end


@pytest.mark.parametrize("late", [False, True])
def test_every_announced_episode_is_replayed_whatever_order_its_topics_arrived_in(tmp_path, late) -> None:
    bag = _Bag(tmp_path / "bag")
    far, near = (0.5, 0.5, 0.5), (0.11, 0.2, 0.3)
    end = _episode(bag, 0, T0, [far, far, near], reward_params_late=late)
    _episode(bag, 1, end + DT, [far, near], reward_params_late=late)
    bag.rec.close()

    contents = read_bag(tmp_path / "bag")
    assert [e.index for e in contents.episodes] == [0, 1]
    assert [e.metrics["time_to_success_s"] for e in contents.episodes] == pytest.approx([0.08, 0.04])
    assert contents.summary["episodes"] == 2 and contents.summary["success_rate"] == 1.0
    assert contents.episodes[0].data.goal == pytest.approx(GOAL)
    assert contents.episodes[0].metrics["ticks"] == 3
