"""``lgr2 bag-report BAG``: the evaluation summary recomputed from a bag alone, and a plot.

Episodes are the windows the evaluator announced on /lgr2/status (``episode_end`` with the
first and last tick stamps); the task, goal and tolerance are the ones its ``episode_start``
carries (the planner's acknowledged goal the live metrics used: taking /lgr2/reward_params
instead lost the first episode whenever that topic's first message was recorded after the
episode had started, as happens under load); success, time to success, path length and
jerk are recomputed from the recorded poses and commands with the same code the evaluator
ran live. An episode that a node's death ended (its ``episode_end`` names the ``fault``) is
drawn and listed but left out of the summary's counts and means (``faulted`` counts it); the
evaluator's ``fault`` events are the printed line's ``faults``. A respawned sim_bridge counts
its stamps from zero again, so an episode takes only the ticks of the bridge it started on.

The plot has, per episode, a top view (x [m], y [m]) and, where the goal's height matters
(every task but the maze: pick_place, bin, reach), a side view of the heights over time
(z [m] against t [s]) with the goal's z and its tolerance band; one legend names every mark.
A kitchen episode's goal is joint values, so its panels are the device angles over time instead:
the microwave hinge and the bottom knob [rad] with each goal's band (goal ± tolerance), and
below them the burner slide [mm] with its goal.
The summary's keys carry their units (``metrics.UNITS``, also in ``--help``).

With ``--html [OUT.html]`` it also writes one self-contained page of the bag (``page``): the
summary beside the one recorded live, the policy that ran, one row per episode, the figure,
and the colour camera's frames as one video per episode when the bag recorded them.

Exit status: 0 with the summary printed; 2 when the bag does not exist or cannot be read as a
rosbag2 bag, or an option is out of range (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader

from lgr2_msgs_py import names
from lgr2_ros.bagio.metrics import (
    UNITS,
    EpisodeData,
    episode_metrics,
    fault_from_values,
    round_episode,
    summarize,
)
from lgr2_ros.bagio.page import MAX_FPS, MIN_FPS, VIDEO_WIDTH, build_page, episode_videos
from lgr2_ros.bagio.recorder import typestore
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import MazeLayout
from lgr2_ros.world.tasks import BURNER_SLIDE_RANGE, KITCHEN_GOAL_JOINTS, MICROWAVE_RANGE
from lgr2_ros.world.tasks import spec as task_spec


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
    start_ns: int = 0  # the episode's window on the ticks' stamps, first and last tick
    end_ns: int = 0
    fault: str = ""  # the node(s) whose death ended it ("": none)


@dataclass
class BagContents:
    qos: dict[str, list[str]]  # topic -> durability of each offered profile
    counts: dict[str, int]
    episodes: list[BagEpisode]
    summary: dict
    types: dict[str, str] = field(default_factory=dict)  # topic -> message type
    custom: dict[str, str] = field(default_factory=dict)  # the metadata's custom data
    duration_ns: int = 0
    faults: list[dict] = field(default_factory=list)  # node deaths (metrics.fault_from_values)


# camera streams: no episode is computed from them, so read_bag leaves them serialized
# (``page.episode_videos`` decodes the colour frames one at a time)
CAMERA_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "sensor_msgs/msg/CompressedImage")


def read_bag(path: str | Path) -> BagContents:
    store = typestore()
    msgs: dict[str, list[tuple[int, object]]] = {}
    with Reader(path) as reader:
        qos = {
            c.topic: [q.durability.name.lower() for q in c.ext.offered_qos_profiles]
            for c in reader.connections
        }
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        custom = getattr(getattr(reader.storage, "metadata", None), "custom", None) or {}
        duration = reader.duration if reader.message_count else 0
        wanted = [c for c in reader.connections if c.msgtype not in CAMERA_TYPES]
        for conn, t, raw in reader.messages(connections=wanted) if wanted else ():
            msgs.setdefault(conn.topic, []).append((t, store.deserialize_cdr(raw, conn.msgtype)))
    episodes = _episodes(msgs)
    summary = summarize([e.metrics for e in episodes])
    faults = [fault_from_values(kv) for _, kv in _events(msgs, "evaluate", "fault")]
    # as live: every episode a death was charged to, one that died before its start included
    summary["faulted"] = len({f["episode"] for f in faults if f["episode"] is not None})
    return BagContents(
        qos, counts, episodes, summary, types, {str(k): str(v) for k, v in custom.items()}, duration, faults
    )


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


def _bridge_lives(msgs: dict) -> list[int]:
    """Bag times where a sim_bridge died (its ``fault`` events): a respawned bridge counts its
    stamps from the start again, so an episode's ticks are those of the bridge it started on."""
    return sorted(t for t, kv in _events(msgs, "evaluate", "fault") if kv.get("node") == "sim_bridge")


def _life(msgs: dict, topic: str, t_start: int, deaths: list[int]) -> list[tuple[int, object]]:
    """The messages of ``topic`` recorded during the bridge life the bag time ``t_start`` is in."""
    items = msgs.get(topic, [])
    if not deaths:
        return items
    lo = max((d for d in deaths if d <= t_start), default=None)
    hi = min((d for d in deaths if d > t_start), default=None)
    return [(t, m) for t, m in items if (lo is None or t > lo) and (hi is None or t <= hi)]


def _episodes(msgs: dict) -> list[BagEpisode]:
    starts = {kv["episode"]: (t, kv) for t, kv in _events(msgs, "evaluate", "episode_start")}
    deaths = _bridge_lives(msgs)
    out = []
    for t_end, kv in _events(msgs, "evaluate", "episode_end"):
        if kv["episode"] not in starts:
            continue
        t_start, start = starts[kv["episode"]]
        task = start["task"]
        goal = np.array([float(v) for v in start["goal"].split(",")])
        lo, hi = int(kv["start_ns"]), int(kv["end_ns"])
        spec = task_spec(task)
        data = EpisodeData(goal=goal, tolerance=float(start["tolerance"]), groups=spec.groups)
        objects = {
            _ns(m.header.stamp): np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
            for _, m in _life(msgs, names.OBJECT_POSE, t_start, deaths)
        }
        if task == "kitchen":  # the achieved goal: the goal joints' readings
            objects = _kitchen_goal_joints(_life(msgs, names.KITCHEN_DEVICES, t_start, deaths))
        ep = BagEpisode(int(kv["episode"]), task, data, start_ns=lo, end_ns=hi, fault=kv.get("fault", ""))
        seen: set[int] = set()
        for _, m in _life(msgs, names.EE_POSE, t_start, deaths):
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
        for _, m in _life(msgs, names.GRIPPER_CMD, t_start, deaths):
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
        bins = [m for _, m in _life(msgs, names.BIN_POSE, t_start, deaths) if lo <= _ns(m.header.stamp) <= hi]
        if bins:
            p = bins[0].pose.position
            ep.bin_pos = np.array([p.x, p.y, p.z])
        ep.metrics = episode_metrics(data, spec.control_dt, spec.action_scale)
        if ep.fault:
            ep.metrics["fault"] = ep.fault
        out.append(ep)
    return sorted(out, key=lambda e: e.index)


def _kitchen_goal_joints(items: list[tuple[int, object]]) -> dict[int, np.ndarray]:
    """Stamp -> the goal joints' readings [microwave, knob, slide] of each recorded device tick."""
    out = {}
    for _, m in items:
        named = dict(zip(m.name, m.position, strict=False))
        if all(j in named for j in KITCHEN_GOAL_JOINTS):
            out[_ns(m.header.stamp)] = np.array([named[j] for j in KITCHEN_GOAL_JOINTS], dtype=float)
    return out


# colours and labels of the report's legend, one entry per kind of mark
GRIPPER = "#d62728"
BLOCK = "#1f77b4"
GOAL = "#2ca02c"
BIN = "#2659bf"
TABLE = "#e8dcc8"
TABLE_EDGE = "#a08660"
WALL = "#555555"
# the kitchen's device angles: microwave hinge, bottom knob, burner slide
MICROWAVE = "#9467bd"
KNOB = "#ff7f0e"
SLIDE = "#8c564b"
PNG_DPI = 110
FLAT_TASKS = ("maze", "easy_maze")  # goals on the gripper's travel plane: no side view


def _shows_height(task: str) -> bool:
    """Tasks whose goal height matters (pick_place, bin, reach): they get a side view, z over time."""
    return task not in FLAT_TASKS


def _kitchen_handles() -> list:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [
        Line2D([], [], color=MICROWAVE, lw=1.5, label="microwave hinge [rad]"),
        Line2D([], [], color=KNOB, lw=1.5, label="bottom knob [rad]"),
        Line2D([], [], color=SLIDE, lw=1.5, label="burner slide [mm]"),
        Patch(color="0.5", alpha=0.3, label="goal ± tolerance (shaded in each device's colour)"),
        Line2D([], [], color="0.3", lw=1.0, ls=":", label="goal"),
        Line2D([], [], color="k", marker="*", ls="none", ms=8, label="first tick at the goal"),
    ]


def _legend_handles(eps: list[BagEpisode]) -> list:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if all(e.task == "kitchen" for e in eps):
        return _kitchen_handles()
    handles = [
        Line2D([], [], color=GRIPPER, lw=1.5, label="gripper path"),
        Line2D([], [], color=GRIPPER, marker="o", ls="none", ms=5, label="gripper start"),
    ]
    if any(len(e.object_track) for e in eps):
        handles += [
            Line2D([], [], color=BLOCK, lw=1.2, ls="--", label="block path"),
            Line2D([], [], color=BLOCK, marker="s", ls="none", ms=5, mfc="none", label="block start"),
        ]
    handles += [
        Patch(color=GOAL, alpha=0.35, label="goal g* ± tolerance"),
        Line2D([], [], color=GOAL, marker="x", ls="none", ms=6, mew=2, label="goal centre"),
        Line2D([], [], color="k", marker="*", ls="none", ms=8, label="first tick at the goal"),
    ]
    if any(e.bin_pos is not None for e in eps):
        handles.append(Patch(fill=False, edgecolor=BIN, lw=2, label="bin (dotted: rim height)"))
    if any(e.layout is not None for e in eps):
        handles.append(Patch(color=WALL, label="maze walls"))
    handles.append(
        Patch(facecolor=TABLE, edgecolor=TABLE_EDGE, label=f"table (top at z {ws.TABLE_TOP_Z:.2f} m)")
    )
    return handles


def _episode_arrays(ep: BagEpisode) -> tuple[np.ndarray, np.ndarray, np.ndarray, int | None]:
    """Times (s from the first tick), gripper and achieved positions in tick order, and the index
    of the first tick within tolerance of the goal (None when there is none)."""
    order = np.argsort(ep.data.stamps_ns, kind="stable")
    stamps = np.asarray(ep.data.stamps_ns, dtype=np.int64)[order]
    ee = np.asarray(ep.data.ee, dtype=float).reshape(-1, 3)[order]
    ach = np.asarray(ep.data.achieved, dtype=float).reshape(-1, 3)[order]
    t = (stamps - stamps[0]) * 1e-9 if len(stamps) else np.zeros(0)
    hit = np.flatnonzero(ep.data.error(ach) <= ep.data.tolerance) if len(ach) else []
    return t, ee, ach, (int(hit[0]) if len(hit) else None)


def _top_view(ax, ep: BagEpisode) -> None:
    from matplotlib.patches import Circle, Rectangle

    ax.add_patch(
        Rectangle(
            (ws.X_RANGE[0], ws.Y_RANGE[0]),
            ws.X_RANGE[1] - ws.X_RANGE[0],
            ws.Y_RANGE[1] - ws.Y_RANGE[0],
            color=TABLE,
            zorder=0,
        )
    )
    if ep.layout is not None:
        sx, sy = ep.layout.cell_size
        for r, c in zip(*np.nonzero(ep.layout.grid), strict=True):
            ax.add_patch(
                Rectangle(
                    (ws.MAZE_X_RANGE[0] + c * sx, ws.MAZE_Y_RANGE[0] + r * sy), sx, sy, color=WALL, zorder=1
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
                edgecolor=BIN,
                lw=2,
                zorder=2,
            )
        )
    g = ep.data.goal
    ax.add_patch(Circle((g[0], g[1]), ep.data.tolerance, color=GOAL, alpha=0.35, zorder=2))
    ax.plot(g[0], g[1], "x", color=GOAL, ms=6, mew=2, zorder=5)
    _, ee, ach, hit = _episode_arrays(ep)
    if len(ee):
        ax.plot(ee[:, 0], ee[:, 1], "-", color=GRIPPER, lw=1.5, zorder=3)
        ax.plot(ee[0, 0], ee[0, 1], "o", color=GRIPPER, ms=5, zorder=4)
    if ep.object_track:
        ax.plot(ach[:, 0], ach[:, 1], "--", color=BLOCK, lw=1.2, zorder=3)
        ax.plot(ach[0, 0], ach[0, 1], "s", color=BLOCK, mfc="none", ms=5, zorder=4)
    if hit is not None:
        ax.plot(ach[hit, 0], ach[hit, 1], "*", color="k", ms=8, zorder=6)
    if _shows_height(ep.task):
        ax.text(
            0.03,
            0.97,
            f"goal z = {g[2]:.3f} m",
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=7,
            bbox={"facecolor": "white", "alpha": 0.8, "lw": 0},
            zorder=7,
        )
    ax.set_xlim(ws.X_RANGE)
    ax.set_ylim(ws.Y_RANGE)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]", fontsize=7, labelpad=1)
    ax.set_ylabel("y [m]", fontsize=7, labelpad=1)
    ax.tick_params(labelsize=6)


def _side_view(ax, ep: BagEpisode) -> None:
    """Heights over time: gripper, block, the goal's z with its tolerance band, table and bin rim."""
    t, ee, ach, hit = _episode_arrays(ep)
    gz, tol = float(ep.data.goal[2]), ep.data.tolerance
    ax.axhspan(gz - tol, gz + tol, color=GOAL, alpha=0.25, lw=0, zorder=1)
    ax.axhline(gz, color=GOAL, lw=1.2, zorder=2, label="goal z")
    ax.axhline(ws.TABLE_TOP_Z, color=TABLE_EDGE, lw=1.5, zorder=1)
    if ep.bin_pos is not None:
        ax.axhline(ws.BIN_FLOOR_TOP_Z + ws.BIN_WALL_HEIGHT, color=BIN, lw=1, ls=":", zorder=1)
    few = len(t) <= 3  # a short episode still shows its ticks
    if len(t):
        ax.plot(t, ee[:, 2], "-", color=GRIPPER, lw=1.5, marker="." if few else None, zorder=3)
        ax.plot(t[0], ee[0, 2], "o", color=GRIPPER, ms=5, zorder=4)
    if ep.object_track:
        ax.plot(t, ach[:, 2], "--", color=BLOCK, lw=1.2, marker="." if few else None, zorder=3)
        ax.plot(t[0], ach[0, 2], "s", color=BLOCK, mfc="none", ms=5, zorder=4)
    if hit is not None:
        ax.plot(t[hit], ach[hit, 2], "*", color="k", ms=8, zorder=6)
    ax.set_ylim(ws.TABLE_TOP_Z - 0.02, ws.MAX_Z + 0.02)
    if len(t) and t[-1] > 0:
        ax.set_xlim(-0.03 * t[-1], t[-1] * 1.03)
    ax.set_xlabel("t [s]", fontsize=7, labelpad=1)
    ax.set_ylabel("z [m]", fontsize=7, labelpad=1)
    ax.tick_params(labelsize=6)
    ax.grid(alpha=0.3)


def _time_axis(ax, t: np.ndarray) -> None:
    if len(t) and t[-1] > 0:
        ax.set_xlim(-0.03 * t[-1], t[-1] * 1.03)
    ax.set_xlabel("t [s]", fontsize=7, labelpad=1)
    ax.tick_params(labelsize=6)
    ax.grid(alpha=0.3)


def _kitchen_angles(ax, ep: BagEpisode) -> None:
    """The microwave hinge and the bottom knob over time [rad], each with its goal ± tolerance."""
    t, _, ach, hit = _episode_arrays(ep)
    g, tol = ep.data.goal, ep.data.tolerance
    few = len(t) <= 3
    for i, colour in ((0, MICROWAVE), (1, KNOB)):
        ax.axhspan(g[i] - tol, g[i] + tol, color=colour, alpha=0.15, lw=0, zorder=1)
        ax.axhline(g[i], color=colour, lw=1.0, ls=":", zorder=2)
        if len(t):
            ax.plot(t, ach[:, i], "-", color=colour, lw=1.5, marker="." if few else None, zorder=3)
        if hit is not None:
            ax.plot(t[hit], ach[hit, i], "*", color="k", ms=8, zorder=6)
    ax.set_ylim(MICROWAVE_RANGE[0] - 0.1, MICROWAVE_RANGE[1] + 0.1)
    ax.set_ylabel("angle [rad]", fontsize=7, labelpad=1)
    _time_axis(ax, t)


def _kitchen_slide(ax, ep: BagEpisode) -> None:
    """The bottom burner's slide over time [mm] with its goal."""
    t, _, ach, hit = _episode_arrays(ep)
    mm = ach[:, 2] * 1e3
    goal = float(ep.data.goal[2]) * 1e3
    ax.axhline(goal, color=SLIDE, lw=1.0, ls=":", zorder=2)
    if len(t):
        ax.plot(t, mm, "-", color=SLIDE, lw=1.5, marker="." if len(t) <= 3 else None, zorder=3)
    if hit is not None:
        ax.plot(t[hit], mm[hit], "*", color="k", ms=8, zorder=6)
    lo = min(goal, BURNER_SLIDE_RANGE[0] * 1e3, *mm) - 1.0
    hi = max(goal, BURNER_SLIDE_RANGE[1] * 1e3, *mm) + 1.0
    ax.set_ylim(lo, hi)
    ax.set_ylabel("slide [mm]", fontsize=7, labelpad=1)
    _time_axis(ax, t)


def figure(contents: BagContents):
    """One panel per episode: the top view (table, maze walls or bin, goal, gripper and block
    paths), and below it, where the goal's height matters, the side view (z over time); the
    kitchen's device angles and its burner slide over time instead; one legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eps = contents.episodes[:16] or []
    n = max(1, len(eps))
    cols = min(4, n)
    rows = (n + cols - 1) // cols
    side = any(_shows_height(e.task) for e in eps)
    ratios = [3.0, 1.3] * rows if side else [3.0] * rows
    fig = plt.figure(figsize=(3.3 * cols, sum(ratios) * 1.05 + 1.4), dpi=PNG_DPI, layout="constrained")
    grid = fig.add_gridspec(len(ratios), cols, height_ratios=ratios)
    per = 2 if side else 1
    for i, ep in enumerate(eps):
        r, c = divmod(i, cols)
        ax = fig.add_subplot(grid[r * per, c])
        kitchen = ep.task == "kitchen"  # joint-value goals: the device angles over time
        (_kitchen_angles if kitchen else _top_view)(ax, ep)
        m = ep.metrics
        verdict = f"success at {m['time_to_success_s']:.2f} s" if m["success"] else "failed"
        if ep.fault:
            verdict = f"faulted ({ep.fault} died)"
        ax.set_title(f"{ep.task} #{ep.index}: {verdict}", fontsize=9)
        if side and _shows_height(ep.task):
            (_kitchen_slide if kitchen else _side_view)(fig.add_subplot(grid[r * per + 1, c]), ep)
    if not eps:
        ax = fig.add_subplot(grid[0, 0])
        ax.set_axis_off()
        ax.text(0.5, 0.5, "no complete episode in this bag", ha="center", va="center")
    s = contents.summary
    views = "top view (x, y) and side view (z over time)" if side else "top view (x, y)"
    if eps and all(e.task == "kitchen" for e in eps):
        views = "device angles over time"
    shown = f" (the first {len(eps)} shown)" if len(contents.episodes) > len(eps) else ""
    fig.suptitle(
        f"success rate {s['success_rate']:.2f} over {s['episodes']} episodes{shown}: {views}", fontsize=10
    )
    if eps:
        handles = _legend_handles(eps)
        ncol = max(2, min(len(handles), int(fig.get_figwidth() / 1.75)))
        fig.legend(handles=handles, loc="outside lower center", ncol=ncol, fontsize=7, frameon=False)
    return fig


def plot(contents: BagContents, out: str | Path) -> Path:
    """The report's PNG (``figure``) written to ``out``."""
    import matplotlib.pyplot as plt

    fig = figure(contents)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=PNG_DPI)
    plt.close(fig)
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "units of the summary's keys:\n" + "\n".join(f"  {k}: {u}" for k, u in UNITS.items())
    parser.add_argument("bag", help="rosbag2 directory (MCAP) written by the evaluate node")
    parser.add_argument("--png", default=None, help="top and side views (default: BAG/report.png)")
    parser.add_argument("--episodes", action="store_true", help="also print one JSON line per episode")
    parser.add_argument(
        "--html",
        nargs="?",
        const="",
        default=None,
        metavar="OUT.html",
        help="also write one self-contained HTML page of the bag: summary, policy, episodes, "
        "figure, camera videos (default file: BAG/report.html)",
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=None,
        help="with --html: video frames per second (default: the camera's rate from the frames' "
        f"stamps, {MIN_FPS:g} to {MAX_FPS:g})",
    )
    parser.add_argument(
        "--frame-every",
        type=int,
        default=1,
        help="with --html: keep every N-th camera frame (default: 1, every frame)",
    )
    parser.add_argument(
        "--video-width",
        type=int,
        default=VIDEO_WIDTH,
        help=f"with --html: wider frames are shrunk to this many pixels (default: {VIDEO_WIDTH})",
    )
    parser.add_argument(
        "--video-format",
        choices=("mp4", "webm"),
        default="mp4",
        help="with --html: H.264 in MP4 or VP9 in WebM (default: mp4)",
    )


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split()) or type(e).__name__
    return text.rstrip(".")


def _check(args: argparse.Namespace) -> None:
    prog = "lgr2 bag-report"
    if args.fps is not None and not args.fps > 0:
        raise SystemExit(f"{prog}: --fps must be above 0, got {args.fps:g}")
    if args.frame_every < 1:
        raise SystemExit(f"{prog}: --frame-every must be at least 1, got {args.frame_every}")
    if args.video_width < 16:
        raise SystemExit(f"{prog}: --video-width must be at least 16 pixels, got {args.video_width}")
    bag = Path(args.bag)
    if not bag.exists():
        raise SystemExit(f"{prog}: bag {args.bag} does not exist")
    if bag.is_dir() and not (bag / "metadata.yaml").is_file():
        raise SystemExit(f"{prog}: {args.bag} is not a rosbag2 bag (no metadata.yaml)")


def run(args: argparse.Namespace) -> int:
    _check(args)
    try:
        contents = read_bag(args.bag)
    except Exception as e:  # rosbags' reader and MCAP errors have no common base beyond this
        raise SystemExit(
            f"lgr2 bag-report: {args.bag} cannot be read as a rosbag2 bag ({_one_line(e)})"
        ) from None
    bag = Path(args.bag)
    folder = bag if bag.is_dir() else bag.parent  # a bag may be named by its .mcap file too
    png = plot(contents, args.png or folder / "report.png")
    extra: dict[str, str] = {"png": str(png)}
    if args.html is not None:
        try:
            videos = episode_videos(
                args.bag,
                contents,
                fps=args.fps,
                every=args.frame_every,
                width=args.video_width,
                fmt=args.video_format,
            )
        except Exception as e:  # a corrupt image message or chunk
            raise SystemExit(
                f"lgr2 bag-report: the camera frames of {args.bag} cannot be read ({_one_line(e)})"
            ) from None
        out = Path(args.html) if args.html else folder / "report.html"
        text = build_page(contents, args.bag, png.read_bytes(), videos)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
        extra["html"] = str(out)
    if args.episodes:
        for ep in contents.episodes:
            print(json.dumps({"episode": ep.index, **round_episode(ep.metrics)}))
    print(json.dumps({**contents.summary, "faults": contents.faults, **extra}))
    return 0
