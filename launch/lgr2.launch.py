"""ros2 launch lgr2_ros lgr2.launch.py task:=pick_place mode:=realtime policy:=expert

The same graph ``lgr2 bringup`` starts, for machines with a full ROS 2 install (ros2 launch
is not available from the PyPI wheels). Hardware: pass ``sim:=false`` and run the arm driver
and realsense2_camera instead of sim_bridge; they must speak the topic contract in the README.
"""

from __future__ import annotations

try:
    from launch.actions import DeclareLaunchArgument
    from launch.conditions import IfCondition
    from launch.substitutions import LaunchConfiguration, PythonExpression
    from launch_ros.actions import Node

    from launch import LaunchDescription
except ImportError as exc:  # this file is only meaningful under ros2 launch
    raise SystemExit(
        f"lgr2.launch.py needs a ROS 2 install with launch_ros ({exc}); use 'lgr2 bringup'"
    ) from exc

ARGS = {
    "task": "pick_place",
    "mode": "realtime",
    "policy": "expert",
    "backend": "rules",
    "poses": "ground_truth",
    "seed": "0",
    "camera_rate_hz": "0.0",
    "sim": "true",
    "perception": "false",
    "rt_priority": "0",
}


def generate_launch_description() -> LaunchDescription:
    c = {k: LaunchConfiguration(k) for k in ARGS}
    sim_time = {"use_sim_time": c["sim"]}
    lockstep = PythonExpression(["'", c["mode"], "' == 'lockstep'"])
    watchdog = PythonExpression(["0.0 if ", lockstep, " else 0.1"])
    subgoal_sync = PythonExpression(["'stamp' if ", lockstep, " else 'latest'"])
    return LaunchDescription(
        [
            *(DeclareLaunchArgument(k, default_value=v) for k, v in ARGS.items()),
            Node(
                package="lgr2_ros",
                executable="sim_bridge",
                condition=IfCondition(c["sim"]),
                parameters=[
                    {
                        "task": c["task"],
                        "mode": c["mode"],
                        "seed": c["seed"],
                        "camera_rate_hz": c["camera_rate_hz"],
                        "rt_priority": c["rt_priority"],
                    }
                ],
            ),
            Node(
                package="lgr2_ros",
                executable="perception",
                condition=IfCondition(c["perception"]),
                parameters=[{"task": c["task"], **sim_time}],
            ),
            Node(
                package="lgr2_ros",
                executable="language",
                parameters=[{"task": c["task"], "backend": c["backend"]}],
            ),
            Node(
                package="lgr2_ros",
                executable="planner",
                parameters=[{"task": c["task"], "policy": c["policy"], "poses": c["poses"], **sim_time}],
            ),
            Node(
                package="lgr2_ros",
                executable="controller",
                parameters=[
                    {
                        "task": c["task"],
                        "policy": c["policy"],
                        "poses": c["poses"],
                        "watchdog_timeout": watchdog,
                        "subgoal_sync": subgoal_sync,
                        "rt_priority": c["rt_priority"],
                        **sim_time,
                    }
                ],
            ),
        ]
    )
