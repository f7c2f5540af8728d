"""Perception's error model measured against the ground truth recorded in an evaluation bag.

An evaluation bag of a sim run holds the ground-truth poses of every tick beside what the
perception node published, so its errors can be measured after the fact (no ROS):

* ``detection``: every perceived pose against the ground truth of its own stamp (the image's),
  as bias (mean error, per axis), noise (standard deviation, per axis) and the error norm's
  median and 95th percentile, binned by the gripper-to-object distance at that stamp (the
  gripper hides the block when close), and for the ticks where the block is held (fingers
  closed on it within ``GRASP_RADIUS`` of the gripper, by the ground truth);
* ``in_force``: at every tick, the newest perceived pose recorded before the tick's gripper pose
  (what a consumer joining the latest perceived pose to its tick used), against the ground truth
  of that tick, with its age (tick stamp minus the pose's stamp); errors of lateness included.
  With ``sync`` ``stamp`` (consumers with ``perception_sync: stamp``) the newest pose stamped at
  or before the tick instead: a camera tick's own frame's pose;
* ``frames``: of the camera frames (the camera_info stamps), the fraction without a detection,
  overall, while held and by distance, and the losses (``LOST_FRAMES`` or more frames in a row
  without one) with the gripper-to-object distance where each began;
* ``latency``: from a tick to the perceived pose of that tick, in wall time at the recorder
  (first record of the tick's gripper pose to the record of the pose) and in ticks (how many
  newer ticks had been recorded by then).

Each measure takes the stream to measure as an argument, so ``perception.replay`` measures the
block tracker run offline over the same bag the same way.
"""

from __future__ import annotations

import csv
import io
import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lgr2_msgs_py import names
from lgr2_ros.world import workspace as ws

DISTANCE_BINS_M = (0.0, 0.02, 0.05, 0.10, 0.20, np.inf)  # gripper to object, ground truth
GRASP_RADIUS = 0.03  # m: the block is held when the fingers are closed on it this close
HELD_OPENING = (2 * ws.BLOCK_HALF - 0.008, 2 * ws.BLOCK_HALF + 0.004)  # m, both fingers: closed on it
LOST_FRAMES = 3  # camera frames in a row without a detection that count as a loss
STALE_S = 0.2  # an estimate older than this (5 ticks at 25 Hz) is stale
TICK_NS = round(ws.CONTROL_DT * 1e9)
OBJECTS = ("object", "bin")


@dataclass
class Stream:
    """One topic in recorded order: recorder time, header stamp and value of each message."""

    record_ns: np.ndarray  # (N,) int64
    stamp_ns: np.ndarray  # (N,) int64
    values: np.ndarray  # (N, k)

    @staticmethod
    def of(rows: list[tuple[int, int, np.ndarray]], k: int) -> Stream:
        rows = sorted(rows, key=lambda r: r[0])
        return Stream(
            np.array([r[0] for r in rows], dtype=np.int64),
            np.array([r[1] for r in rows], dtype=np.int64),
            np.array([r[2] for r in rows], dtype=float).reshape(-1, k),
        )

    def __len__(self) -> int:
        return len(self.stamp_ns)

    def first_by_stamp(self) -> dict[int, int]:
        """stamp -> index of its first record (a re-sent tick is the same tick)."""
        out: dict[int, int] = {}
        for i, s in enumerate(self.stamp_ns.tolist()):
            out.setdefault(s, i)
        return out


def empty_stream(k: int) -> Stream:
    return Stream.of([], k)


@dataclass
class PerceptionLog:
    """What a bag holds of perception and its ground truth."""

    ee: Stream
    fingers: Stream
    truth: dict[str, Stream]
    perceived: dict[str, Stream]  # what the consumers subscribe to
    detections: dict[str, Stream]  # the raw detections
    camera_stamps: np.ndarray  # stamps of the camera frames, unique, sorted
    windows: list[tuple[int, int, int]]  # (episode, first tick stamp, last tick stamp)
    resets_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # /lgr2/episode


def read_log(path: str | Path) -> PerceptionLog:
    """The perception-related streams and episode windows of an evaluation bag."""
    from rosbags.rosbag2 import Reader

    from lgr2_ros.bagio.recorder import typestore

    store = typestore()
    poses = {
        names.EE_POSE,
        names.OBJECT_POSE,
        names.BIN_POSE,
        names.PERCEIVED_OBJECT_POSE,
        names.PERCEIVED_BIN_POSE,
        names.PERCEIVED_OBJECT_DETECTION,
    }
    wanted = poses | {names.GRIPPER_STATE, names.CAMERA_INFO, names.STATUS, names.EPISODE}
    rows: dict[str, list] = {t: [] for t in wanted}
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, t, raw in reader.messages(connections=conns) if conns else ():
            m = store.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == names.STATUS:
                rows[conn.topic] += [(t, s) for s in m.status]
                continue
            if conn.topic == names.EPISODE:
                rows[conn.topic].append(t)
                continue
            stamp = int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)
            if conn.topic in poses:
                p = m.pose.position
                rows[conn.topic].append((t, stamp, np.array([p.x, p.y, p.z])))
            elif conn.topic == names.GRIPPER_STATE:
                if len(m.position) == 2:
                    rows[conn.topic].append((t, stamp, np.array(m.position, dtype=float)))
            else:
                rows[conn.topic].append((t, stamp, np.zeros(0)))
    windows = []
    for _, st in rows[names.STATUS]:
        kv = {v.key: v.value for v in st.values}
        if st.name == "evaluate" and kv.get(names.STATUS_EVENT_KEY) == "episode_end":
            windows.append((int(kv["episode"]), int(kv["start_ns"]), int(kv["end_ns"])))
    raw_object = rows[names.PERCEIVED_OBJECT_DETECTION] or rows[names.PERCEIVED_OBJECT_POSE]
    return PerceptionLog(
        ee=Stream.of(rows[names.EE_POSE], 3),
        fingers=Stream.of(rows[names.GRIPPER_STATE], 2),
        truth={"object": Stream.of(rows[names.OBJECT_POSE], 3), "bin": Stream.of(rows[names.BIN_POSE], 3)},
        perceived={
            "object": Stream.of(rows[names.PERCEIVED_OBJECT_POSE], 3),
            "bin": Stream.of(rows[names.PERCEIVED_BIN_POSE], 3),
        },
        detections={"object": Stream.of(raw_object, 3), "bin": Stream.of(rows[names.PERCEIVED_BIN_POSE], 3)},
        camera_stamps=np.unique(np.array([r[1] for r in rows[names.CAMERA_INFO]], dtype=np.int64)),
        windows=sorted(windows),
        resets_ns=np.array(sorted(rows[names.EPISODE]), dtype=np.int64),
    )


# -- the measurement ----------------------------------------------------------------------------
def _in_windows(stamps: np.ndarray, windows: list[tuple[int, int, int]]) -> np.ndarray:
    keep = np.zeros(len(stamps), dtype=bool)
    for _, lo, hi in windows:
        keep |= (stamps >= lo) & (stamps <= hi)
    return keep


def by_stamp(stream: Stream) -> dict[int, np.ndarray]:
    return {s: stream.values[i] for s, i in stream.first_by_stamp().items()}


def _held(fingers: np.ndarray | None, distance: float) -> bool:
    if fingers is None:
        return False
    lo, hi = HELD_OPENING
    return lo <= float(np.sum(fingers)) <= hi and distance <= GRASP_RADIUS


def _bin_label(lo: float, hi: float) -> str:
    return f">= {lo * 100:g} cm" if np.isinf(hi) else f"{lo * 100:g}-{hi * 100:g} cm"


def error_stats(err: np.ndarray) -> dict:
    """Bias and noise per axis and the norm's median and p95 of (N, 3) errors, in mm."""
    err = np.asarray(err, dtype=float).reshape(-1, 3) * 1e3
    if not len(err):
        return {"n": 0}
    norm = np.linalg.norm(err, axis=1)
    out: dict = {"n": len(err)}
    for i, axis in enumerate("xyz"):
        out[f"bias_{axis}_mm"] = round(float(np.mean(err[:, i])), 2)
        out[f"sd_{axis}_mm"] = round(float(np.std(err[:, i])), 2)
    out["norm_median_mm"] = round(float(np.median(norm)), 2)
    out["norm_p95_mm"] = round(float(np.percentile(norm, 95)), 2)
    return out


def _binned(err: np.ndarray, dist: np.ndarray, held: np.ndarray) -> dict:
    out = {"all": error_stats(err)}
    for lo, hi in itertools.pairwise(DISTANCE_BINS_M):
        sel = (dist >= lo) & (dist < hi)
        out[_bin_label(lo, hi)] = error_stats(err[sel])
    out["held"] = error_stats(err[held])
    out["not held"] = error_stats(err[~held])
    return out


@dataclass
class _Ticks:
    stamps: np.ndarray
    record_ns: np.ndarray  # first record of the tick's gripper pose
    ee: np.ndarray
    truth: np.ndarray
    dist: np.ndarray
    held: np.ndarray
    episode_start: np.ndarray  # the first tick stamp of each tick's episode


def _ticks(log: PerceptionLog, name: str) -> _Ticks:
    first = log.ee.first_by_stamp()
    truth = by_stamp(log.truth[name])
    fingers = by_stamp(log.fingers)
    stamps = np.array(sorted(s for s in first if s in truth), dtype=np.int64)
    stamps = stamps[_in_windows(stamps, log.windows)]
    ee = np.array([log.ee.values[first[s]] for s in stamps]).reshape(-1, 3)
    tr = np.array([truth[s] for s in stamps]).reshape(-1, 3)
    dist = np.linalg.norm(ee - tr, axis=1)
    held = np.array([_held(fingers.get(s), d) for s, d in zip(stamps.tolist(), dist, strict=True)], bool)
    rec = np.array([log.ee.record_ns[first[s]] for s in stamps], dtype=np.int64)
    start = np.zeros(len(stamps), dtype=np.int64)
    for _, lo, hi in log.windows:
        start[(stamps >= lo) & (stamps <= hi)] = lo
    return _Ticks(stamps, rec, ee, tr, dist, held, start)


def detection_errors(log: PerceptionLog, name: str, stream: Stream | None = None) -> dict:
    """Each pose of ``stream`` (default: the raw detections) against the truth of its stamp."""
    stream = log.detections[name] if stream is None else stream
    ticks = _ticks(log, name)
    index = {s: i for i, s in enumerate(ticks.stamps.tolist())}
    rows = [(index[s], v) for s, v in zip(stream.stamp_ns.tolist(), stream.values, strict=True) if s in index]
    if not rows:
        return {"all": {"n": 0}}
    idx = np.array([r[0] for r in rows])
    err = np.array([r[1] for r in rows]) - ticks.truth[idx]
    return _binned(err, ticks.dist[idx], ticks.held[idx])


SYNCS = ("latest", "stamp")


def in_force_errors(
    log: PerceptionLog, name: str, stream: Stream | None = None, sync: str = "latest"
) -> dict:
    """At every tick, the newest pose of ``stream`` (default: the perceived topic) recorded
    before the tick's gripper pose (``sync`` ``stamp``: stamped at or before the tick), against
    the tick's truth; with its age. Ticks whose newest pose is of an earlier episode (before this
    episode's first detection) are counted, not measured."""
    if sync not in SYNCS:
        raise ValueError(f"sync must be one of {SYNCS}, got {sync!r}")
    stream = log.perceived[name] if stream is None else stream
    ticks = _ticks(log, name)
    if not len(stream) or not len(ticks.stamps):
        return {"ticks": len(ticks.stamps), "without_estimate": len(ticks.stamps)}
    if sync == "stamp":
        order = np.argsort(stream.stamp_ns, kind="stable")
        k = np.searchsorted(stream.stamp_ns[order], ticks.stamps, side="right") - 1
        j = np.where(k >= 0, order[np.maximum(k, 0)], -1)
    else:
        j = np.searchsorted(stream.record_ns, ticks.record_ns, side="left") - 1
    found = j >= 0
    # of this episode: stamped in it and recorded after the reset that began it
    has = found & (stream.stamp_ns[np.maximum(j, 0)] >= ticks.episode_start)
    if len(log.resets_ns) and sync == "latest":
        r = np.searchsorted(log.resets_ns, ticks.record_ns, side="right") - 1
        reset_ns = np.where(r >= 0, log.resets_ns[np.maximum(r, 0)], np.iinfo(np.int64).min)
        has &= stream.record_ns[np.maximum(j, 0)] > reset_ns
    err = stream.values[j[has]] - ticks.truth[has]
    age_s = (ticks.stamps[has] - stream.stamp_ns[j[has]]) * 1e-9
    out = _binned(err, ticks.dist[has], ticks.held[has])
    out["ticks"] = len(ticks.stamps)
    out["without_estimate"] = int(np.sum(~found))
    out["from_previous_episode"] = int(np.sum(found & ~has))
    out["age"] = _age_stats(age_s, ticks.held[has])
    return out


def _age_stats(age_s: np.ndarray, held: np.ndarray) -> dict:
    out = {}
    for label, sel in (("all", np.ones(len(age_s), bool)), ("held", held), ("not held", ~held)):
        a = age_s[sel]
        out[label] = (
            {
                "n": len(a),
                "median_ms": round(float(np.median(a)) * 1e3, 1),
                "p95_ms": round(float(np.percentile(a, 95)) * 1e3, 1),
                "stale_fraction": round(float(np.mean(a > STALE_S)), 3),
            }
            if len(a)
            else {"n": 0}
        )
    return out


def frame_coverage(log: PerceptionLog, name: str) -> dict:
    """Camera frames without a detection of ``name`` (all, held, by distance) and the losses."""
    ticks = _ticks(log, name)
    index = {s: i for i, s in enumerate(ticks.stamps.tolist())}
    frames = [s for s in log.camera_stamps.tolist() if s in index]
    seen = set(log.detections[name].stamp_ns.tolist())
    if not frames:
        return {"frames": 0}
    idx = np.array([index[s] for s in frames])
    miss = np.array([s not in seen for s in frames])
    dist, held = ticks.dist[idx], ticks.held[idx]

    def frac(sel: np.ndarray) -> dict:
        return {"frames": int(sel.sum()), "missed": round(float(miss[sel].mean()), 3) if sel.any() else None}

    out: dict = {"all": frac(np.ones(len(idx), bool)), "held": frac(held), "not held": frac(~held)}
    for lo, hi in itertools.pairwise(DISTANCE_BINS_M):
        out[_bin_label(lo, hi)] = frac((dist >= lo) & (dist < hi))
    episode = [_episode_of(s, log.windows) for s in frames]
    starts = []  # losses: LOST_FRAMES or more missed frames in a row, within one episode
    run = 0
    for i in range(len(frames)):
        if i > 0 and episode[i] != episode[i - 1]:
            run = 0
        run = run + 1 if miss[i] else 0
        if run == LOST_FRAMES:
            starts.append(i - LOST_FRAMES + 1)
    at = dist[starts] * 1e3 if starts else np.zeros(0)
    out["losses"] = {
        "count": len(starts),
        "held_at_start": int(np.sum(held[starts])) if starts else 0,
        "distance_at_start_mm": (
            {
                "median": round(float(np.median(at)), 1),
                "min": round(float(at.min()), 1),
                "max": round(float(at.max()), 1),
            }
            if starts
            else None
        ),
    }
    return out


def _episode_of(stamp: int, windows: list[tuple[int, int, int]]) -> int:
    for index, lo, hi in windows:
        if lo <= stamp <= hi:
            return index
    return -1


def latency(log: PerceptionLog, name: str, stream: Stream | None = None) -> dict:
    """From a tick to the perceived pose of that tick: wall ms at the recorder and ticks."""
    stream = log.detections[name] if stream is None else stream
    first = log.ee.first_by_stamp()
    ee_stamps = log.ee.stamp_ns
    wall, ticks = [], []
    keep = _in_windows(stream.stamp_ns, log.windows)
    for rec, s in zip(stream.record_ns[keep].tolist(), stream.stamp_ns[keep].tolist(), strict=True):
        if s not in first:
            continue
        wall.append((rec - int(log.ee.record_ns[first[s]])) * 1e-6)
        seen = ee_stamps[: np.searchsorted(log.ee.record_ns, rec, side="right")]
        ticks.append((int(seen.max()) - s) / TICK_NS if len(seen) else 0.0)
    if not wall:
        return {"n": 0}
    w, t = np.array(wall), np.array(ticks)
    return {
        "n": len(w),
        "wall_median_ms": round(float(np.median(w)), 1),
        "wall_p95_ms": round(float(np.percentile(w, 95)), 1),
        "ticks_median": round(float(np.median(t)), 2),
        "ticks_p95": round(float(np.percentile(t, 95)), 2),
        "ticks_max": round(float(t.max()), 2),
    }


def measure(log: PerceptionLog, name: str = "object", sync: str = "latest") -> dict:
    """Every part of the error model of ``name`` ("object" or "bin"); ``sync``: how the
    consumers joined perceived poses to their ticks (``in_force_errors``)."""
    if name not in OBJECTS:
        raise ValueError(f"name must be one of {OBJECTS}, got {name!r}")
    out = {
        "detection": detection_errors(log, name),
        "in_force": in_force_errors(log, name, sync=sync),
        "sync": sync,
        "frames": frame_coverage(log, name),
        "latency": latency(log, name),
        "filtered": filtered(log, name),
    }
    if out["filtered"]:  # the raw detections in force, as a node without the filter would give them
        out["in_force_raw"] = in_force_errors(log, name, log.detections[name], sync=sync)
    return out


def filtered(log: PerceptionLog, name: str) -> bool:
    """Whether the perceived pose was filtered live (it is not the raw detections' stream)."""
    p, d = log.perceived[name], log.detections[name]
    return not (np.array_equal(p.stamp_ns, d.stamp_ns) and np.array_equal(p.values, d.values))


# -- output -------------------------------------------------------------------------------------
CSV_FIELDS = (
    "run",
    "object",
    "measure",
    "subset",
    "n",
    "bias_x_mm",
    "bias_y_mm",
    "bias_z_mm",
    "sd_x_mm",
    "sd_y_mm",
    "sd_z_mm",
    "norm_median_mm",
    "norm_p95_mm",
)


def csv_rows(run: str, name: str, model: dict) -> list[dict]:
    """One CSV row per (measure, subset) of the error tables of ``measure``'s result."""
    out = []
    for part in ("detection", "in_force", "in_force_raw"):
        for subset, stats in model.get(part, {}).items():
            if isinstance(stats, dict) and "n" in stats and subset not in ("age",):
                out.append({"run": run, "object": name, "measure": part, "subset": subset, **stats})
    return out


def to_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_FIELDS, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _row(stats: dict, keys: tuple[str, ...]) -> list[str]:
    return [str(stats.get(k, "")) if stats.get(k) is not None else "" for k in keys]


def markdown(models: list[dict]) -> str:
    """The tables of docs/perception.md: detection error by distance, in-force error and age,
    frames and latency, and the filter's error before and after, one row per bag and subset."""
    err = ("n", "bias_x_mm", "bias_y_mm", "bias_z_mm", "sd_x_mm", "sd_y_mm", "sd_z_mm")
    err += ("norm_median_mm", "norm_p95_mm")
    head = "| run | object | subset | n | bias x / y / z mm | sd x / y / z mm | median mm | p95 mm |"
    lines = ["Detection error (each detection against the truth of its stamp):", "", head]
    lines.append("|" + "---|" * 8)

    def cells(stats: dict) -> str:
        v = _row(stats, err)
        return f"{v[0]} | {v[1]} / {v[2]} / {v[3]} | {v[4]} / {v[5]} / {v[6]} | {v[7]} | {v[8]}"

    for m in models:
        for name in OBJECTS:
            for subset, stats in m.get(name, {}).get("detection", {}).items():
                if stats.get("n"):
                    lines.append(f"| {m['run']} | {name} | {subset} | {cells(stats)} |")
    lines += [
        "",
        "In force at each tick (the newest pose recorded before the tick's gripper pose; its age is the",
        "tick's stamp less the pose's, so 0 for a filtered pose forecast for this very tick):",
        "",
    ]
    lines.append("| run | object | subset | n | median mm | p95 mm | age median / p95 ms | stale (> 0.2 s) |")
    lines.append("|" + "---|" * 8)
    for m in models:
        rows = [(n, "in_force", n) for n in OBJECTS]
        rows += [("object", "in_force_raw", "object (raw)"), ("object_filtered", "in_force", "replayed")]
        for name, part, label in rows:
            f = m.get(name, {}).get(part, {})
            for subset in ("all", "held", "not held"):
                stats, age = f.get(subset, {}), f.get("age", {}).get(subset, {})
                if stats.get("n"):
                    a = f"{age.get('median_ms', '')} / {age.get('p95_ms', '')}" if age else ""
                    lines.append(
                        f"| {m['run']} | {label} | {subset} | {stats['n']} | {stats['norm_median_mm']} | "
                        f"{stats['norm_p95_mm']} | {a} | {age.get('stale_fraction', '')} |"
                    )
    lines += ["", "Camera frames without a detection, losses, latency:", ""]
    lines.append(
        "| run | object | frames | missed: all / held / not held | losses (held) | distance at loss "
        "median [min, max] mm | latency wall median / p95 ms | ticks median / p95 / max |"
    )
    lines.append("|" + "---|" * 8)
    for m in models:
        for name in OBJECTS:
            if name not in m:
                continue
            fr, la = m[name]["frames"], m[name]["latency"]
            if "all" not in fr:
                continue
            miss = " / ".join(str(fr[k]["missed"]) for k in ("all", "held", "not held"))
            lo = fr["losses"]
            d = lo["distance_at_start_mm"]
            dd = f"{d['median']} [{d['min']}, {d['max']}]" if d else ""
            losses = f"{lo['count']} ({lo['held_at_start']})"
            lines.append(
                f"| {m['run']} | {name} | {fr['all']['frames']} | {miss} | {losses} | {dd} | "
                f"{la.get('wall_median_ms', '')} / {la.get('wall_p95_ms', '')} | "
                f"{la.get('ticks_median', '')} / {la.get('ticks_p95', '')} / {la.get('ticks_max', '')} |"
            )
    return "\n".join(lines) + "\n"
