# Parameters of the lgr2 graph's nodes, common to every task (ros2 param file format).
#
# Read by `lgr2 bringup` (--params-file FILE, default this file and config/<task>.yaml) and by
# launch/lgr2.launch.py (Node(parameters=[this, <task>.yaml, the launch arguments' values])).
# The graph-level choices (task, mode, seed, policy, poses, backend, cameras, rt_priority,
# watchdog_timeout, episodes, bag, command_interface) are set by bringup's options and the
# launch arguments, which override this file (command_interface only when given: a file may then
# set it, under sim_bridge and controller alike). Every name and range: `ros2 param describe
# /<node> <name>` or lgr2_ros/graph/defaults.py. Values here are the nodes' own defaults.
sim_bridge:
  ros__parameters:
    rate_hz: 25.0
    cmd_timeout: 0.1
    lockstep_resend: 0.5
    stats_period: 1.0
    # TF (docs/ros.md, Frames): world -> base_frame latched, base_frame -> tool_frame each tick
    base_frame: base_link
    tool_frame: tool0
    # with command_interface servo (bringup --command-interface servo): the standard arm command
    servo_twist_topic: /servo_node/delta_twist_cmds
    gripper_command_topic: /gripper_controller/commands
    servo_frame: base_link

perception:
  ros__parameters:
    min_pixels: 12
    # the camera pose: tf (then /lgr2/camera_pose, then extrinsics), topic or param
    extrinsics_source: tf
    measure_error: true
    report_every: 10
    # the block pose: none (raw detections) or kalman (tracked every tick, carried while held;
    # docs/perception.md)
    filter: none
    filter_lead: 0.04
    # best_effort (a RealSense driver's images) or reliable; latest or stamp (a pose for every
    # frame); bringup --mode lockstep --perception sets reliable and, with perceived poses, stamp
    image_reliability: best_effort
    perception_sync: latest

planner:
  ros__parameters:
    k: 0
    # the gripper pose: topic (/lgr2/ee_pose) or tf (world -> tool_frame)
    pose_source: topic
    tool_frame: tool0
    # perceived poses: latest (the newest) or stamp (a camera tick waits for its own frame's pose;
    # bringup --mode lockstep --perception --poses perceived sets it and camera_rate_hz)
    perception_sync: latest
    camera_rate_hz: 0.0
    # the paper's hardware trick: every velocity in the observation this value (m/s); set it
    # for the controller too, whose observation is the same
    use_fixed_velocity: false
    fixed_velocity: 0.0

controller:
  ros__parameters:
    pose_source: topic
    tool_frame: tool0
    perception_sync: latest
    camera_rate_hz: 0.0
    max_speed: 1.0
    max_accel: 25.0
    watchdog_period: 0.02
    use_fixed_velocity: false
    fixed_velocity: 0.0
    # with command_interface servo: MoveIt Servo's twist input, the gripper controller's input
    servo_twist_topic: /servo_node/delta_twist_cmds
    gripper_command_topic: /gripper_controller/commands
    servo_frame: base_link

evaluate:
  ros__parameters:
    max_ticks: 0
    graph_timeout: 60.0
    ack_timeout: 30.0
    episode_timeout: 120.0
    record_images: true
