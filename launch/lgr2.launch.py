"""ros2 launch lgr2_ros lgr2.launch.py task:=pick_place mode:=realtime policy:=expert

The same graph ``lgr2 bringup`` starts, for machines with a full ROS 2 install (ros2 launch
is not available from the PyPI wheels). Hardware: pass ``sim:=false`` and run the arm driver
and realsense2_camera instead of sim_bridge; they must speak the topic contract of docs/ros.md
(``command_interface:=servo``: the controller also commands MoveIt Servo and a gripper
forward_command_controller, see docs/ros.md).
The arguments, their defaults and every node's parameters (the lockstep rule included) come
from lgr2_ros.graph.defaults, as bringup's do; ``evaluate:=N`` runs N episodes (recorded to
``bag:=DIR`` when given) and shuts the launch down when they are done. Every node gets the
shipped parameter files (share/lgr2_ros/config/lgr2.yaml, then <task>.yaml) and the launch
arguments' values over them, as ``lgr2 bringup`` does. Every node but evaluate respawns
(``respawn:=false`` turns it off, ``respawn_delay:=S``) and bringup's crash-loop rule (3 deaths
of one node within 30 s) shuts the launch down; the evaluate node hears of no death here (only
bringup tells it), so a death mid-episode shows as a slow or failed episode (docs/ros.md).
``lifecycle:=true`` starts sim_bridge and controller as launch_ros LifecycleNodes: each is
configured when its process starts (a respawn's too) and activated when configured.
"""

from __future__ import annotations

import time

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
from lgr2_ros.graph.supervisor import DeathCounter, RespawnPolicy, stop_message

ARGS = launch_arguments()


def _death_watch(node: str, policy: RespawnPolicy | None):
    """An ``on_exit`` for ``node``: launch calls it at every exit (before it respawns); a crash
    loop as ``lgr2 bringup`` counts it (or, with respawn off, any death) shuts the launch down."""
    counter = DeathCounter(policy.window_s if policy else 1.0)

    def on_exit(event, context) -> list | None:
        if context.is_shutdown:  # stopping anyway: not a death
            return None
        deaths = counter.add(node, time.monotonic())
        if policy is not None and deaths < policy.deaths:
            return None
        return [Shutdown(reason=stop_message(node, deaths, policy, event.returncode))]

    return on_exit


def _nodes(context: LaunchContext) -> list[Node]:
    choices = choices_from_strings({k: LaunchConfiguration(k).perform(context) for k in ARGS})
    files = [str(f) for f in shipped_files(choices.task)]
    actions = []
    policy = RespawnPolicy(choices.respawn_delay) if choices.respawn else None
    for node, params in graph_params(choices).items():
        if node == "evaluate":  # its summary line on the screen, and the graph down after it
            extra = {"output": "screen", "on_exit": [Shutdown(reason="evaluate finished")]}
        else:
            extra = {
                "respawn": choices.respawn,
                "respawn_delay": choices.respawn_delay,
                "on_exit": _death_watch(node, policy),
            }
        # an empty string is no parameter value for launch_ros; the node's default is empty
        values = [*files, {k: v for k, v in params.items() if v != ""}]
        if params.get("lifecycle"):
            actions += _managed(node, values, extra)
        else:
            actions.append(Node(package="lgr2_ros", executable=node, parameters=values, **extra))
    return actions


def _managed(node: str, parameters: list, extra: dict) -> list:
    """A LifecycleNode and the handlers that drive it to active: configure at each process start
    (the first and every respawn's), activate once configured (not after a deactivate)."""
    from launch.actions import EmitEvent, RegisterEventHandler
    from launch.event_handlers import OnProcessStart
    from launch.events import matches_action
    from launch_ros.actions import LifecycleNode
    from launch_ros.event_handlers import OnStateTransition
    from launch_ros.events.lifecycle import ChangeState
    from lifecycle_msgs.msg import Transition

    action = LifecycleNode(
        package="lgr2_ros", executable=node, name=node, namespace="", parameters=parameters, **extra
    )

    def change(transition_id: int) -> EmitEvent:
        return EmitEvent(
            event=ChangeState(lifecycle_node_matcher=matches_action(action), transition_id=transition_id)
        )

    configure = OnProcessStart(target_action=action, on_start=[change(Transition.TRANSITION_CONFIGURE)])
    activate = OnStateTransition(
        target_lifecycle_node=action,
        start_state="configuring",
        goal_state="inactive",
        entities=[change(Transition.TRANSITION_ACTIVATE)],
    )
    return [action, RegisterEventHandler(configure), RegisterEventHandler(activate)]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            *(DeclareLaunchArgument(k, default_value=v) for k, v in ARGS.items()),
            OpaqueFunction(function=_nodes),
        ]
    )
