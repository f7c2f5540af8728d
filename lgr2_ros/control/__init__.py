"""The controller's safety core (no ROS): the watchdog, the Servo command; the limits are in
``lgr2_ros.envs.limits``, shared with training and evaluation."""

from lgr2_ros.control.watchdog import Watchdog

__all__ = ["Watchdog"]
