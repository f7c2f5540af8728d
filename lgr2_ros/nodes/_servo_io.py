"""The servo command interface's parameters, read and checked alike by the controller and the bridge."""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.node import Node

from lgr2_ros.control.servo import check_interface


@dataclass(frozen=True)
class ServoTopics:
    twist: str  # geometry_msgs/TwistStamped, resolved
    gripper: str  # std_msgs/Float64MultiArray, resolved
    frame: str  # the twists' header.frame_id


def command_interface(node: Node) -> str:
    return check_interface(node.get_parameter("command_interface").value)


def servo_topics(node: Node) -> ServoTopics:
    """The twist and gripper topics and the twist frame; ValueError naming a bad parameter."""
    topics = []
    for name in ("servo_twist_topic", "gripper_command_topic"):
        value = node.get_parameter(name).value
        try:
            topics.append(node.resolve_topic_name(value))
        except RuntimeError as e:  # rcl's own reason, e.g. a character a topic name cannot hold
            raise ValueError(f"{name} {value!r} is not a topic name: {e}") from None
    frame = node.get_parameter("servo_frame").value
    if not frame or frame.startswith("/") or frame != frame.strip():
        raise ValueError(f"servo_frame {frame!r} is not a tf2 frame id (non-empty, no leading '/')")
    return ServoTopics(topics[0], topics[1], frame)
