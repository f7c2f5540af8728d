"""Perception's error model measured from sim evaluation bags (``lgr2_ros.perception.replay``).

    python scripts/perception_error.py runs/perception/BAG [BAG ...] [--filter] \\
        [--json OUT.json] [--csv OUT.csv] [--markdown OUT.md]

One JSON line per bag on stdout: the block's (and the bin's) detection error by gripper distance
and while held, the error of the pose in force at each tick and its age, the camera frames without
a detection, the latency; with ``--filter`` also the block tracker's, replayed over the bag.
Exit status 2 when a path is not a rosbag2 directory.
"""

from __future__ import annotations

import sys

from lgr2_ros.perception.replay import main

if __name__ == "__main__":
    sys.exit(main())
