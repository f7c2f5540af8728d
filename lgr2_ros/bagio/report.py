"""``lgr2 bag-report BAG``: the evaluation summary recomputed from a bag alone, and a top view.

Episodes are the windows the evaluator announced on /lgr2/status (``episode_end`` with the
first and last tick stamps); the task, goal and tolerance are the ones its ``episode_start``
carries (the planner's acknowledged goal the live metrics used: taking /lgr2/reward_params
instead lost the first episode whenever that topic's first message was recorded after the
episode had started, as happens under load); success, time to success, path length and
jerk are recomputed from the recorded poses and commands with the same code the evaluator
ran live.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader

from lgr2_msgs_py import names
from lgr2_ros.bagio.metrics import EpisodeData, episode_metrics, summarize
from lgr2_ros.bagio.recorder import typestore
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import MazeLayout


def _ns(t) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


@dataclass
class BagEpisode:
    index: int
    task: str
    data: EpisodeData
    object_track: list[np.ndarray] = field(default_factory=list)
    layout: MazeLayout | None = None
    bin_pos: np.ndarray | None = None
    metrics: dict = field(default_factory=dict)


@dataclass
class BagContents:
    qos: dict[str, list[str]]  # topic -> durability of each offered profile
    counts: dict[str, int]
    episodes: list[BagEpisode]
    summary: dict


def read_bag(path: str | Path) -> BagContents:
    store = typestore()
    msgs: dict[str, list[tuple[int, object]]] = {}
    with Reader(path) as reader:
        qos = {
            c.topic: [q.durability.name.lower() for q in c.ext.offered_qos_profiles]
            for c in reader.connections
        }
        counts = {c.topic: c.msgcount for c in reader.connections}
        for conn, t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append((t, store.deserialize_cdr(raw, conn.msgtype)))
    episodes = _episodes(msgs)
    return BagContents(qos, counts, episodes, summarize([e.metrics for e in episodes]))


def _events(msgs: dict, node: str, event: str) -> list[tuple[int, dict[str, str]]]:
    out = []
    for t, arr in msgs.get(names.STATUS, []):
        for st in arr.status:
            kv = {v.key: v.value for v in st.values}
            if st.name == node and kv.get(names.STATUS_EVENT_KEY) == event:
                out.append((t, kv))
    return out


def _latest_before(items: list[tuple[int, object]], t: int):
    best = None
    for ti, m in items:
        if ti <= t:
            best = m
    return best


def _episodes(msgs: dict) -> list[BagEpisode]:
    starts = {kv["episode"]: kv for _, kv in _events(msgs, "evaluate", "episode_start")}
    out = []
    for t_end, kv in _events(msgs, "evaluate", "episode_end"):
        if kv["episode"] not in starts:
            continue
        start = starts[kv["episode"]]
        task = start["task"]
        goal = np.array([float(v) for v in start["goal"].split(",")])
        lo, hi = int(kv["start_ns"]), int(kv["end_ns"])
        data = EpisodeData(goal=goal, tolerance=float(start["tolerance"]))
        objects = {
            _ns(m.header.stamp): np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
            for _, m in msgs.get(names.OBJECT_POSE, [])
        }
        ep = BagEpisode(int(kv["episode"]), task, data)
        seen: set[int] = set()
        for _, m in msgs.get(names.EE_POSE, []):
            s = _ns(m.header.stamp)
            if lo <= s <= hi and s not in seen:  # a re-sent tick is the same tick
                seen.add(s)
                ee = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
                if task in ("maze", "reach"):
                    data.add_tick(s, ee, ee)
                elif s in objects:
                    data.add_tick(s, ee, objects[s])
                    ep.object_track.append(objects[s])
        answered: set[int] = set()
        for _, m in msgs.get(names.GRIPPER_CMD, []):
            s = _ns(m.header.stamp)
            if (
                lo <= s < hi
                and len(m.position) == 4
                and s not in answered
                and m.header.frame_id != names.WATCHDOG_FRAME
            ):
                answered.add(s)
                data.add_command(s, np.array(m.position, dtype=float))
        layout_msg = _latest_before(msgs.get(names.MAZE_LAYOUT, []), t_end)
        if task == "maze" and layout_msg is not None:
            ep.layout = MazeLayout.from_dict(json.loads(layout_msg.data)["layout"])
        bins = [m for _, m in msgs.get(names.BIN_POSE, []) if lo <= _ns(m.header.stamp) <= hi]
        if bins:
            p = bins[0].pose.position
            ep.bin_pos = np.array([p.x, p.y, p.z])
        ep.metrics = episode_metrics(data)
        out.append(ep)
    return sorted(out, key=lambda e: e.index)


def plot(contents: BagContents, out: str | Path) -> Path:
    """One top-view panel per episode: table, maze walls or bin, goal, gripper and block paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    eps = contents.episodes[:16] or []
    n = max(1, len(eps))
    cols = min(4, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.6 * rows), squeeze=False)
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, ep in zip(axes.flat, eps, strict=False):
        ax.set_axis_on()
        ax.add_patch(
            Rectangle(
                (ws.X_RANGE[0], ws.Y_RANGE[0]),
                ws.X_RANGE[1] - ws.X_RANGE[0],
                ws.Y_RANGE[1] - ws.Y_RANGE[0],
                color="#e8dcc8",
                zorder=0,
            )
        )
        if ep.layout is not None:
            sx, sy = ep.layout.cell_size
            for r, c in zip(*np.nonzero(ep.layout.grid), strict=True):
                ax.add_patch(
                    Rectangle(
                        (ws.MAZE_X_RANGE[0] + c * sx, ws.MAZE_Y_RANGE[0] + r * sy),
                        sx,
                        sy,
                        color="#555555",
                        zorder=1,
                    )
                )
        if ep.bin_pos is not None:
            h = ws.BIN_INNER_HALF + ws.BIN_WALL
            ax.add_patch(
                Rectangle(
                    (ep.bin_pos[0] - h, ep.bin_pos[1] - h),
                    2 * h,
                    2 * h,
                    fill=False,
                    edgecolor="#2659bf",
                    lw=2,
                    zorder=2,
                )
            )
        g = ep.data.goal
        ax.add_patch(Circle((g[0], g[1]), ep.data.tolerance, color="#2ca02c", alpha=0.35, zorder=2))
        ee = np.asarray(ep.data.ee).reshape(-1, 3)
        if len(ee):
            ax.plot(ee[:, 0], ee[:, 1], "-", color="#d62728", lw=1.5, zorder=3, label="gripper")
            ax.plot(ee[0, 0], ee[0, 1], "o", color="#d62728", ms=4, zorder=4)
        if ep.object_track:
            ob = np.asarray(ep.object_track)
            ax.plot(ob[:, 0], ob[:, 1], "--", color="#1f77b4", lw=1.2, zorder=3, label="block")
        m = ep.metrics
        verdict = f"success {m['time_to_success_s']:.2f} s" if m["success"] else "failed"
        ax.set_title(f"{ep.task} #{ep.index}: {verdict}", fontsize=9)
        ax.set_xlim(ws.X_RANGE)
        ax.set_ylim(ws.Y_RANGE)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
    if not eps:
        axes.flat[0].text(0.5, 0.5, "no complete episode in this bag", ha="center", va="center")
    fig.suptitle(
        f"success rate {contents.summary['success_rate']:.2f} over {contents.summary['episodes']} "
        "episodes (top view, x right, y up)",
        fontsize=10,
    )
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="rosbag2 directory (MCAP) written by the evaluate node")
    parser.add_argument("--png", default=None, help="top-view plot (default: BAG/report.png)")
    parser.add_argument("--episodes", action="store_true", help="also print one JSON line per episode")


def run(args: argparse.Namespace) -> int:
    contents = read_bag(args.bag)
    png = plot(contents, args.png or Path(args.bag) / "report.png")
    if args.episodes:
        for ep in contents.episodes:
            print(json.dumps({"episode": ep.index, **ep.metrics}))
    print(json.dumps({**contents.summary, "png": str(png)}))
    return 0
