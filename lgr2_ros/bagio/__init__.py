"""rosbag2 (MCAP, format version 9) recording and reading through rosbags, no ROS needed.

``recorder`` writes serialized messages as a node receives them, with each topic's offered
QoS recorded so that ``ros2 bag play`` replays latched topics latched; ``metrics`` computes
the evaluation summary; ``report`` recomputes it from a bag alone and draws the top and side views;
``page`` makes the bag's self-contained HTML page, with the camera's frames as videos.
"""
