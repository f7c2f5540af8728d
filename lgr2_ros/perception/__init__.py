"""Object and bin poses from RGB-D: colour segmentation, depth deprojection, camera extrinsics (no ROS)."""

from lgr2_ros.perception.segment import ColourRange, Detection, PerceptionCore

__all__ = ["ColourRange", "Detection", "PerceptionCore"]
