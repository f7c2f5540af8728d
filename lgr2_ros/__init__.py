"""lgr2_ros: LGR2 (language-guided reward relabeling for hierarchical RL) on ROS 2 Jazzy."""

import os

# MuJoCo picks its OpenGL backend when first imported; EGL renders offscreen on a CPU.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
