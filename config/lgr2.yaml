# Parameters of the lgr2 graph's nodes, common to every task (ros2 param file format).
#
# Read by `lgr2 bringup` (--params-file FILE, default this file and config/<task>.yaml) and by
# launch/lgr2.launch.py (Node(parameters=[this, <task>.yaml, the launch arguments' values])).
# The graph-level choices (task, mode, seed, policy, poses, backend, cameras, rt_priority,
# watchdog_timeout, episodes, bag) are set by bringup's options and the launch arguments, which
# override this file. Every name and range: `ros2 param describe /<node> <name>` or
# lgr2_ros/graph/defaults.py. Values here are the nodes' own defaults.
sim_bridge:
  ros__parameters:
    rate_hz: 25.0
    cmd_timeout: 0.1
    lockstep_resend: 0.5
    stats_period: 1.0

perception:
  ros__parameters:
    min_pixels: 12
    measure_error: true
    report_every: 10

planner:
  ros__parameters:
    k: 0

controller:
  ros__parameters:
    max_speed: 1.0
    max_accel: 25.0
    watchdog_period: 0.02
    use_fixed_velocity: false
    fixed_velocity: 0.0

evaluate:
  ros__parameters:
    max_ticks: 0
    graph_timeout: 60.0
    ack_timeout: 30.0
    episode_timeout: 120.0
    record_images: true
