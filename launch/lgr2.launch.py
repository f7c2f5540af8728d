"""ros2 launch lgr2_ros lgr2.launch.py task:=pick_place mode:=realtime policy:=expert

The same graph ``lgr2 bringup`` starts, for machines with a full ROS 2 install (ros2 launch
is not available from the PyPI wheels). Hardware: pass ``sim:=false`` and run the arm driver
and realsense2_camera instead of sim_bridge; they must speak the topic contract of docs/ros.md.
The arguments, their defaults and every node's parameters (the lockstep rule included) come
from lgr2_ros.graph.defaults, as bringup's do; ``evaluate:=N`` runs N episodes (recorded to
``bag:=DIR`` when given) and shuts the launch down when they are done. Every node gets the
shipped parameter files (share/lgr2_ros/config/lgr2.yaml, then <task>.yaml) and the launch
arguments' values over them, as ``lgr2 bringup`` does.
"""

from __future__ import annotations

try:
    from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
    from launch.launch_context import LaunchContext
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    from launch import LaunchDescription
except ImportError as exc:  # this file is only meaningful under ros2 launch
    raise SystemExit(
        f"lgr2.launch.py needs a ROS 2 install with launch_ros ({exc}); use 'lgr2 bringup'"
    ) from exc

from lgr2_ros.graph.defaults import choices_from_strings, graph_params, launch_arguments
from lgr2_ros.graph.params_files import shipped_files

ARGS = launch_arguments()


def _nodes(context: LaunchContext) -> list[Node]:
    choices = choices_from_strings({k: LaunchConfiguration(k).perform(context) for k in ARGS})
    files = [str(f) for f in shipped_files(choices.task)]
    actions = []
    for node, params in graph_params(choices).items():
        extra = {}
        if node == "evaluate":  # its summary line on the screen, and the graph down after it
            extra = {"output": "screen", "on_exit": [Shutdown(reason="evaluate finished")]}
        actions.append(
            Node(
                package="lgr2_ros",
                executable=node,
                # an empty string is no parameter value for launch_ros; the node's default is empty
                parameters=[*files, {k: v for k, v in params.items() if v != ""}],
                **extra,
            )
        )
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            *(DeclareLaunchArgument(k, default_value=v) for k, v in ARGS.items()),
            OpaqueFunction(function=_nodes),
        ]
    )
