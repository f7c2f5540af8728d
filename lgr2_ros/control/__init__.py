"""The controller's safety core (no ROS): command limits after the policy, watchdog, NaN guard."""

from lgr2_ros.control.limits import CommandLimiter, LimitConfig, Watchdog

__all__ = ["CommandLimiter", "LimitConfig", "Watchdog"]
