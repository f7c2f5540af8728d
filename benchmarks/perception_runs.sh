#!/usr/bin/env bash
# One evaluation of the shipped pick_place policy through the lockstep graph with the perception
# node up, bag recorded (without images) to runs/perception/NAME; appends one JSON line (the
# summary, the wall time, the CPU and the load) to results/perception/runs.jsonl.
# Usage: benchmarks/perception_runs.sh NAME POSES CAMERA_HZ [FILTER] [EPISODES] [TASK] [POLICY] [SEED]
#        [WIDTH] [HEIGHT]
#   POSES ground_truth | perceived; FILTER none | kalman (empty: the node's default);
#   defaults: 20 episodes, pick_place, policies/pick_place/lgr2, seed 0 (episode i: seed + i),
#   640 x 480 images. The line records the perception settings the lockstep rule gave the nodes
#   (image_reliability, perception_sync: lgr2_ros.graph.defaults.perception_sync).
# CONTROLLER_LIMITS="MAX_SPEED MAX_ACCEL" (environment) sets the controller's limits (default: the
# graph's, 1 m/s and 25 m/s^2; "10 1000" leaves every action of the policy as it is);
# FIXED_VELOCITY=V gives planner and controller use_fixed_velocity with V (the paper's trick).
# Run one at a time: the graph is CPU-bound (rendering) and lockstep perception lags by as many
# ticks as the machine is slow.
set -euo pipefail
as_double() { [[ $1 == *.* ]] && echo "$1" || echo "$1.0"; } # the parameters are doubles
cd "$(dirname "$0")/.."
# a domain of its own: another graph on the default domain would answer this one's episodes
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((1 + $$ % 99))}
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
name=$1
poses=$2
hz=$3
filter=${4:-}
episodes=${5:-20}
task=${6:-pick_place}
policy=${7:-policies/$task/lgr2}
seed=${8:-0}
width=${9:-640}
height=${10:-480}
run=runs/perception/$name
mkdir -p runs/perception results/perception
rm -rf "$run" "$run.logs"
params=runs/perception/$name.params.yaml
{
  echo "evaluate:"
  echo "  ros__parameters:"
  echo "    record_images: false"
  if [[ -n ${CONTROLLER_LIMITS:-}${FIXED_VELOCITY:-} ]]; then
    echo "controller:"
    echo "  ros__parameters:"
  fi
  if [[ -n ${CONTROLLER_LIMITS:-} ]]; then
    read -r max_speed max_accel <<< "$CONTROLLER_LIMITS"
    echo "    max_speed: $(as_double "$max_speed")"
    echo "    max_accel: $(as_double "$max_accel")"
  fi
  if [[ -n ${FIXED_VELOCITY:-} ]]; then
    fixed=$(as_double "$FIXED_VELOCITY")
    echo "    use_fixed_velocity: true"
    echo "    fixed_velocity: $fixed"
    echo "planner:"
    echo "  ros__parameters:"
    echo "    use_fixed_velocity: true"
    echo "    fixed_velocity: $fixed"
  fi
  if [[ -n $filter ]]; then
    echo "perception:"
    echo "  ros__parameters:"
    echo "    filter: $filter"
  fi
} > "$params"
load=$(cut -d' ' -f1 /proc/loadavg)
start=$(date +%s.%N)
line=$(.venv/bin/lgr2 bringup --task "$task" --mode lockstep --perception --poses "$poses" \
  --camera-rate "$hz" --evaluate "$episodes" --bag "$run" --policy "$policy" --seed "$seed" \
  --width "$width" --height "$height" \
  --params-file config/lgr2.yaml --params-file "config/$task.yaml" --params-file "$params" \
  --log-dir "$run.logs" | tail -n 1)
wall=$(echo "$(date +%s.%N) - $start" | bc)
cpu=$(lscpu | sed -n 's/^Model name: *//p' | head -n 1)
settings=$(.venv/bin/python -c "
import json
from lgr2_ros.graph.defaults import GraphChoices, graph_params
g = graph_params(GraphChoices(task='$task', mode='lockstep', perception=True, poses='$poses', camera_rate_hz=$hz))
print(json.dumps({'image_reliability': g['perception'].get('image_reliability', 'best_effort'),
                  'perception_sync': g['controller'].get('perception_sync', 'latest')})[1:-1])")
echo "{\"name\": \"$name\", \"task\": \"$task\", \"poses\": \"$poses\", \"camera_rate_hz\": $hz," \
  "\"width\": $width, \"height\": $height, $settings," \
  "\"filter\": \"${filter:-default}\", \"controller_limits\": \"${CONTROLLER_LIMITS:-default}\", \"fixed_velocity\": \"${FIXED_VELOCITY:-none}\", \"seed\": $seed, \"wall_s\": $wall, \"load_at_start\": $load," \
  "\"cpu\": \"$cpu\", \"summary\": $line}" >> results/perception/runs.jsonl
tail -n 1 results/perception/runs.jsonl
