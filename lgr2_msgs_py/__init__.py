"""The lgr2 topic contract on standard ROS 2 interfaces.

``names`` (topic/service names, command labels, QoS specs) and ``data`` (plain dataclasses)
import no ROS code, so pure cores and the bag tools use them without rclpy. ``qos`` and
``convert`` turn them into rclpy QoS profiles and standard messages; only the nodes use those.
"""
