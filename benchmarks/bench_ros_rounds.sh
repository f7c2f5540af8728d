#!/usr/bin/env bash
# Alternating rounds of `lgr2 bench ros`, one per executor per round, appended to a JSONL file
# with the CPU model, the round and the commit: A/B figures measured side by side on one machine.
#
#   benchmarks/bench_ros_rounds.sh results/bench_ros_executor.jsonl   # ROUNDS=3 SECONDS_PER_MODE=10
#
# Each line is the bench's JSON plus "round", "cpu" (lscpu's model name, vCPUs) and "commit".
set -euo pipefail
out=${1:?usage: bench_ros_rounds.sh OUT.jsonl}
rounds=${ROUNDS:-3}
seconds=${SECONDS_PER_MODE:-10}
executors=${EXECUTORS:-"single_threaded events"}
lgr2=${LGR2:-.venv/bin/lgr2}
cpu="$(lscpu | sed -n 's/^Model name: *//p') ($(nproc) vCPU)"
commit=$(git rev-parse --short HEAD)
for round in $(seq 1 "$rounds"); do
  for executor in $executors; do
    line=$("$lgr2" bench ros --seconds "$seconds" --executor "$executor" | tail -n 1)
    ROUND=$round CPU=$cpu COMMIT=$commit LINE=$line python3 -c '
import json, os
d = json.loads(os.environ["LINE"])
d.update(round=int(os.environ["ROUND"]), cpu=os.environ["CPU"], commit=os.environ["COMMIT"])
print(json.dumps(d))' >> "$out"
    echo "round $round, $executor: done" >&2
  done
done
