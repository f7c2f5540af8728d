"""Pure cores of the ROS graph (no rclpy): state ticks, observations, planner, bridge, episodes."""
