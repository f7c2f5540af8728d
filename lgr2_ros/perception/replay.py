"""The block tracker run offline over evaluation bags, and the error-model command line.

``replay`` feeds ``perception.tracker`` the raw detections and gripper states of a bag in the
order they were recorded, giving the stream a perception node with ``filter: kalman`` would
have published; ``bagio.perception_error`` measures it like the live streams. ``main`` is
``scripts/perception_error.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lgr2_ros.bagio.perception_error import (
    OBJECTS,
    SYNCS,
    PerceptionLog,
    Stream,
    by_stamp,
    csv_rows,
    detection_errors,
    in_force_errors,
    markdown,
    measure,
    read_log,
    to_csv,
)
from lgr2_ros.perception.tracker import BlockTracker, TrackerConfig
from lgr2_ros.world import workspace as ws


def replay(
    log: PerceptionLog, config: TrackerConfig | None = None, lead_s: float = ws.CONTROL_DT
) -> tuple[Stream, dict[str, int]]:
    """The block estimates a filtering perception node publishes, from the bag's raw detections
    and gripper states in recorded order: one per tick (predicted ``lead_s`` ahead) and one per
    detection, each stamped at the record time of what caused it; reset on every /lgr2/episode.
    Also what became of the detections (``BlockTracker.counts``)."""
    tracker = BlockTracker(config)
    fingers = by_stamp(log.fingers)
    det = log.detections["object"]
    # (record time, order at equal times, stamp, position, fingers): 0 reset, 1 tick, 2 detection
    events: list[tuple[int, int, int, np.ndarray | None, np.ndarray | None]] = [
        (int(t), 0, 0, None, None) for t in log.resets_ns.tolist()
    ]
    for s, i in log.ee.first_by_stamp().items():
        if s in fingers:
            events.append((int(log.ee.record_ns[i]), 1, s, log.ee.values[i], fingers[s]))
    for r, s, v in zip(det.record_ns.tolist(), det.stamp_ns.tolist(), det.values, strict=True):
        events.append((r, 2, s, v, None))
    rows: list[tuple[int, int, np.ndarray]] = []
    for rec, kind, stamp, position, opening in sorted(events, key=lambda e: (e[0], e[1])):
        if kind == 0:
            tracker.reset()
            continue
        if kind == 1 and position is not None and opening is not None:
            tracker.tick(stamp, position, opening)
        elif position is not None:
            tracker.measure(stamp, position)
        est = tracker.estimate(lead_s)
        if est is not None:
            rows.append((rec + 1, est.stamp_ns, est.position))
    return Stream.of(rows, 3), tracker.counts


def bag_model(
    path: str | Path,
    filtered: bool = False,
    lead_s: float = ws.CONTROL_DT,
    run: str | None = None,
    sync: str = "latest",
) -> dict:
    """The error model of one bag: the block's (and the bin's, when it has one), and with
    ``filtered`` the block's through the filter replayed offline (``object_filtered``); ``sync``:
    the consumers' ``perception_sync`` in the run."""
    log = read_log(path)
    out: dict = {"run": run or Path(path).name, "bag": str(path), "object": measure(log, "object", sync)}
    if len(log.truth["bin"]):
        out["bin"] = measure(log, "bin", sync)
    if filtered:
        stream, counts = replay(log, lead_s=lead_s)
        out["object_filtered"] = {
            "detection": detection_errors(log, "object", stream),
            "in_force": in_force_errors(log, "object", stream),
            "lead_s": lead_s,
            "detections": counts,
        }
    return out


def main(argv: list[str] | None = None) -> int:
    """``scripts/perception_error.py BAG [BAG ...]``: the error model of each bag as JSON lines."""
    import argparse
    import json
    import sys

    ap = argparse.ArgumentParser(
        prog="perception_error",
        description="perception's error model against the ground truth of sim evaluation bags",
    )
    ap.add_argument("bags", nargs="+", type=Path, help="rosbag2 directories written by the evaluate node")
    ap.add_argument("--filter", action="store_true", help="also replay the block tracker over each bag")
    ap.add_argument(
        "--lead",
        type=float,
        default=ws.CONTROL_DT,
        help="with --filter: forecast (s) of each tick's estimate",
    )
    ap.add_argument(
        "--sync",
        choices=SYNCS,
        default="latest",
        help="the consumers' perception_sync in the runs: the pose in force at a tick is the newest "
        "recorded before it (latest) or the newest stamped at or before it (stamp)",
    )
    ap.add_argument("--json", type=Path, help="write the models as one JSON list")
    ap.add_argument("--csv", type=Path, help="write the error tables as CSV")
    ap.add_argument("--markdown", type=Path, help="write the tables of docs/perception.md")
    a = ap.parse_args(argv)
    if not 0 <= a.lead <= 1:
        print(f"perception_error: --lead must be in [0, 1] s, got {a.lead}", file=sys.stderr)
        return 2
    models = []
    for bag in a.bags:
        if not (bag / "metadata.yaml").is_file():
            print(f"perception_error: {bag} is not a rosbag2 directory (no metadata.yaml)", file=sys.stderr)
            return 2
        m = bag_model(bag, a.filter, a.lead, sync=a.sync)
        models.append(m)
        print(json.dumps(m))
    if a.json:
        a.json.write_text(json.dumps(models, indent=1) + "\n")
    if a.csv:
        rows = [
            r
            for m in models
            for name in (*OBJECTS, "object_filtered")
            for r in csv_rows(m["run"], name, m.get(name, {}))
        ]
        a.csv.write_text(to_csv(rows))
    if a.markdown:
        a.markdown.write_text(markdown(models))
    return 0
