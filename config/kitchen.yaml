# The kitchen task's parameters, read after lgr2.yaml (see there).
/**:
  ros__parameters:
    task: kitchen

# FrankaKitchen-v1's control period is 0.08 s: realtime ticks at 12.5 Hz, and a command still
# counts for two ticks' worth of time before the arm holds still.
sim_bridge:
  ros__parameters:
    rate_hz: 12.5
    cmd_timeout: 0.2
