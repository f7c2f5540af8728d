"""``lgr2 bag-report BAG --html``: one evaluation bag as one self-contained HTML page.

The page is built like ``lgr2 report``'s (``analysis.html``: CSS inline, images and videos as
``data:`` URIs, no script, a Content-Security-Policy that lets it load nothing else). It holds:

* the summary recomputed from the bag beside the one the evaluate node computed live (the bag
  metadata's custom data ``lgr2_summary``), and the policy that ran (``lgr2_policy``);
* one row per episode: goal, tolerance, success, time to success, ticks, final distance, path
  length, command jerk, and the camera frames of the episode;
* the bag report's figure (``report.figure``: top views, side views where the height matters);
* with colour images in the bag (``/camera/camera/color/image_raw``, rgb8, bgr8, rgba8, bgra8 or
  mono8), one video per episode of the frames whose header stamps lie between the episode's
  first and last tick, played at the camera's rate (frames wider than ``VIDEO_WIDTH`` are
  shrunk); the frames are decoded one message at a time, with a progress bar. A bag whose frames
  fall in no episode gets one video of them all, a bag without images a page without a video;
* every topic with its type, message count and durability.

This module reads the bag's images itself and takes the rest (``report.BagContents``) from its
caller, so that it imports nothing of ``report``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lgr2_msgs_py import names
from lgr2_ros.analysis import html
from lgr2_ros.analysis.media import encode_video, fit_width
from lgr2_ros.bagio.metrics import JERK_KEY, JERK_KEY_OLD, UNITS, round_episode

VIDEO_WIDTH = 320  # camera frames wider than this are shrunk to it (pixels)
MIN_FPS, MAX_FPS = 1.0, 30.0  # the videos' frame rate, taken from the camera's, stays within these
DEFAULT_FPS = 10.0  # for a video of one frame (no rate to measure)
SHOWN_WIDTH = 320  # a video narrower than this is shown at twice its size, pixelated
CAMERA_TOPIC = names.COLOR_IMAGE
POLICY_KEY = "lgr2_policy"
SUMMARY_KEY = "lgr2_summary"
CHANNELS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}


def image_rgb(msg) -> np.ndarray | None:
    """A sensor_msgs/Image (as rosbags deserializes it) as H x W x 3 RGB uint8; None for an
    encoding that is not 8-bit colour or grey, or a message whose data is too short."""
    enc = str(msg.encoding).lower()
    ch = CHANNELS.get(enc)
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    buf = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    if ch is None or h == 0 or w == 0 or step < w * ch or buf.size < h * step:
        return None
    px = buf[: h * step].reshape(h, step)[:, : w * ch].reshape(h, w, ch)
    if enc.startswith("bgr"):
        px = px[..., [2, 1, 0]]
    elif ch == 1:
        px = np.repeat(px, 3, axis=2)
    return np.ascontiguousarray(px[..., :3])


@dataclass
class Video:
    """The camera's frames of one episode (``episode`` None: of the whole bag), encoded."""

    episode: int | None
    data: bytes
    mime: str
    frames: int
    fps: float
    size: tuple[int, int]  # width, height of the encoded frames
    source_size: tuple[int, int]  # width, height as recorded
    camera_hz: float | None  # the rate of the kept frames' stamps; None for one frame


@dataclass
class Camera:
    """What the bag holds of the colour camera, and the videos made of it."""

    topic: str
    messages: int = 0
    videos: list[Video] = field(default_factory=list)
    outside: int = 0  # decoded frames stamped in no episode (when some episode has frames)
    skipped: dict[str, int] = field(default_factory=dict)  # encoding -> messages not decoded
    every: int = 1
    fps_given: float | None = None


def _episode_of(stamp: int, windows: list[tuple[int, int, int]]) -> int | None:
    for index, lo, hi in windows:
        if lo <= stamp <= hi:
            return index
    return None


@dataclass
class Frames:
    """The decoded frames of a camera topic, grouped by episode."""

    groups: dict[int | None, dict[int, np.ndarray]]  # episode (None: in none) -> stamp -> frame
    skipped: dict[str, int]  # encoding -> messages not decoded
    recorded: dict[tuple[int, int], tuple[int, int]]  # shown (w, h) -> recorded (w, h)
    messages: int


def read_frames(
    path: str | Path,
    windows: list[tuple[int, int, int]],
    topic: str = CAMERA_TOPIC,
    width: int = VIDEO_WIDTH,
    progress: bool = True,
) -> Frames:
    """The colour frames of ``topic``, decoded and shrunk to at most ``width`` pixels, grouped by
    the episode (index, first and last tick stamp in ``windows``) their header stamp lies in,
    each group keyed by stamp (a re-sent frame is kept once). One message is decoded at a time."""
    from rosbags.rosbag2 import Reader
    from tqdm import tqdm

    from lgr2_ros.bagio.recorder import typestore

    store = typestore()
    out = Frames({}, {}, {}, 0)
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic == topic and c.msgtype == "sensor_msgs/msg/Image"]
        total = sum(c.msgcount for c in conns)
        if not conns or not total:
            return out
        bar = tqdm(total=total, desc="decoding frames", unit="frame", disable=not progress)
        try:
            for conn, _, raw in reader.messages(connections=conns):
                out.messages += 1
                bar.update(1)
                msg = store.deserialize_cdr(raw, conn.msgtype)
                frame = image_rgb(msg)
                if frame is None:
                    out.skipped[str(msg.encoding)] = out.skipped.get(str(msg.encoding), 0) + 1
                    continue
                stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
                group = out.groups.setdefault(_episode_of(stamp, windows), {})
                if stamp not in group:
                    small = fit_width(frame, width)
                    out.recorded.setdefault(
                        (small.shape[1], small.shape[0]), (frame.shape[1], frame.shape[0])
                    )
                    group[stamp] = small
        finally:
            bar.close()
    return out


def _rate_hz(stamps: list[int]) -> float | None:
    steps = np.diff(np.asarray(stamps, dtype=np.int64))
    steps = steps[steps > 0]
    return float(1e9 / np.median(steps)) if len(steps) else None


def _encode(
    episode: int | None, frames: dict[int, np.ndarray], fps: float | None, every: int, fmt: str
) -> Video | None:
    stamps = sorted(frames)
    first = frames[stamps[0]].shape
    stamps = [s for s in stamps if frames[s].shape == first][::every]  # a video has one frame size
    if not stamps:
        return None
    rate = _rate_hz(stamps)
    play = fps if fps is not None else float(np.clip(rate, MIN_FPS, MAX_FPS)) if rate else DEFAULT_FPS
    data, mime = encode_video([frames[s] for s in stamps], play, fmt)
    h, w = first[:2]
    return Video(episode, data, mime, len(stamps), play, (w, h), (w, h), rate)


def episode_videos(
    path: str | Path,
    contents: Any,
    fps: float | None = None,
    every: int = 1,
    width: int = VIDEO_WIDTH,
    fmt: str = "mp4",
    topic: str = CAMERA_TOPIC,
    progress: bool = True,
) -> Camera:
    """One video per episode of ``contents`` (a ``report.BagContents``) from the bag's colour
    frames: every ``every``-th frame, at ``fps`` or else the camera's rate (``MIN_FPS`` to
    ``MAX_FPS``). Frames in no episode make one video when no episode has any."""
    camera = Camera(topic, int(contents.counts.get(topic, 0)), every=every, fps_given=fps)
    if not camera.messages:
        return camera
    windows = [(e.index, e.start_ns, e.end_ns) for e in contents.episodes]
    frames = read_frames(path, windows, topic, width, progress)
    camera.skipped = frames.skipped
    groups = frames.groups
    outside = groups.pop(None, {})
    if groups:
        camera.outside = len(outside)
    elif outside:
        groups = {None: outside}
    for episode in sorted(groups, key=lambda k: -1 if k is None else k):
        video = _encode(episode, groups[episode], fps, every, fmt)
        if video is not None:
            video.source_size = frames.recorded.get(video.size, video.size)
            camera.videos.append(video)
    return camera


# -- the page ---------------------------------------------------------------------------------
def _cell(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        text = str(value)  # the values shown are rounded (metrics.DECIMALS): 1.0, 0.94, 435.33
        return text if len(text) <= 10 else f"{value:.6g}"
    return str(value)


def _custom_json(custom: dict[str, str], key: str) -> tuple[dict | None, str | None]:
    """The custom data ``key`` as a JSON object, or why not."""
    if key not in custom:
        return None, f"the bag's metadata has no custom data {key}"
    try:
        value = json.loads(custom[key])
    except ValueError as e:
        return None, f"the bag's custom data {key} is not JSON ({e})"
    if not isinstance(value, dict):
        return None, f"the bag's custom data {key} is not a JSON object"
    return value, None


def _note(text: object) -> html.Markup:
    return html.tag("p", text, class_="note")


def _verdict(metrics: dict) -> str:
    if metrics.get("success"):
        return f"success at {metrics['time_to_success_s']:.2f} s"
    return "failure"


def _summary_section(contents: Any) -> list:
    s = contents.summary
    live, why = _custom_json(contents.custom, SUMMARY_KEY)
    keys = [k for k in s if k != JERK_KEY_OLD]  # the older name of the jerk: the same value
    headers = ["", "from the bag"] + (["recorded live"] if live is not None else []) + ["unit"]
    rows = []
    for k in keys:
        row = [k, _cell(s[k])]
        if live is not None:
            value = live.get(k)
            row.append(_cell(live.get(JERK_KEY_OLD) if value is None and k == JERK_KEY else value))
        rows.append([*row, UNITS.get(k, "")])
    out: list = [
        html.tag("h2", "Summary", id="summary"),
        html.tag(
            "p",
            html.join(
                [
                    html.tag("strong", f"success rate {s['success_rate']:.2f}"),
                    f" over {s['episodes']} episode{'s' if s['episodes'] != 1 else ''}"
                    f" ({s['successes']} successful)",
                ]
            ),
        ),
        html.table(headers, rows, numeric=[False, True] + ([True] if live is not None else [])),
    ]
    if live is None:
        out.append(_note(f"Recomputed from the recorded poses and commands only: {why}."))
    else:
        out.append(
            _note(
                "From the bag: recomputed from the recorded poses and commands with the code the "
                f"evaluate node ran live. Recorded live: the node's summary (custom data {SUMMARY_KEY})."
            )
        )
    return out


def _policy_section(contents: Any) -> list:
    out: list = [html.tag("h2", "Policy", id="policy")]
    policy, why = _custom_json(contents.custom, POLICY_KEY)
    if policy is None:
        tasks = sorted({e.task for e in contents.episodes})
        return [*out, _note(f"{why}; the episodes' task: {', '.join(tasks) or 'none'}.")]
    rows = [[k, html.tag("code", _cell(v))] for k, v in policy.items()]
    return [*out, html.table(["", "value"], rows), _note(f"From the bag's custom data {POLICY_KEY}.")]


def _episode_section(contents: Any, camera: Camera) -> list:
    frames = {v.episode: v.frames for v in camera.videos}
    headers = ["episode", "task", "goal x, y, z [m]", "tolerance [m]", "result", "time to success [s]"]
    headers += ["ticks", "final distance [m]", "path length [m]", "command jerk RMS [m/s^3]"]
    if camera.messages:
        headers.append("camera frames")
    rows = []
    for e in contents.episodes:
        m = round_episode(e.metrics)
        row = [
            e.index,
            e.task,
            ", ".join(f"{v:.3f}" for v in e.data.goal),
            _cell(e.data.tolerance),
            f"faulted: {e.fault} died" if e.fault else "success" if m["success"] else "failure",
            _cell(m["time_to_success_s"]),
            m["ticks"],
            _cell(m.get("final_distance_m")),
            _cell(m["path_length_m"]),
            _cell(m.get(JERK_KEY)),
        ]
        if camera.messages:
            row.append(frames.get(e.index, 0))
        rows.append(row)
    out: list = [html.tag("h2", "Episodes", id="episodes")]
    if not rows:
        return [*out, _note("No complete episode in this bag (no episode_start and episode_end pair).")]
    numeric = [True, False, True, True, False, True, True, True, True, True, True]
    classes = [None if e.metrics["success"] else "ref" for e in contents.episodes]
    out.append(html.table(headers, rows, numeric=numeric, row_classes=classes))
    if any(classes):
        out.append(_note("Failed episodes are highlighted."))
    return out


def _figure_section(png: bytes, contents: Any) -> list:
    shown = min(len(contents.episodes), 16)
    caption = (
        f"Per episode ({shown} shown): the top view (x, y) of the gripper's and the block's paths "
        "and the goal with its tolerance, and below it, where the goal's height matters, the "
        "heights over time (z against t) with the goal's z and its band; a star marks the first "
        "tick at the goal."
    )
    title = "Top and side views"
    if contents.episodes and all(e.task == "kitchen" for e in contents.episodes):
        title = "Device angles"
        caption = (
            f"Per episode ({shown} shown): the microwave hinge and the bottom knob [rad] over time, "
            "each with its goal and the band goal ± tolerance, and below them the burner slide [mm] "
            "with its goal; a star marks the first tick at the goal."
        )
    return [
        html.tag("h2", title, id="views"),
        html.image(png, title.lower() + " of the episodes", caption),
    ]


def _video_caption(v: Video, camera: Camera) -> str:
    w, h = v.size
    size = (
        f"{w} x {h}"
        if v.source_size == v.size
        else f"{w} x {h}, shrunk from {v.source_size[0]} x {v.source_size[1]}"
    )
    where = "between the episode's first and last tick" if v.episode is not None else "of the whole bag"
    kept = f" (one in {camera.every})" if camera.every > 1 else ""
    rate = f"{v.camera_hz:.3g} Hz" if v.camera_hz is not None else None
    if camera.fps_given is not None:
        speed = f"at {v.fps:g} fps (--fps)" + (f"; recorded at {rate}" if rate else "")
    elif rate is None:
        speed = f"at {v.fps:g} fps"
    elif abs(v.fps - v.camera_hz) < 1e-6:
        speed = f"at {v.fps:.3g} fps, the rate they were stamped at"
    else:
        speed = (
            f"at {v.fps:g} fps (stamped at {rate}; the rate is kept within {MIN_FPS:g} to {MAX_FPS:g} fps)"
        )
    return (
        f"{v.frames} frame{'s' if v.frames != 1 else ''}{kept} of {camera.topic} ({size}) {where}, {speed}."
    )


def _camera_section(contents: Any, camera: Camera) -> list:
    out: list = [html.tag("h2", "Camera", id="camera")]
    notes = []
    if not camera.messages:
        return [*out, _note(f"The bag recorded no colour image ({camera.topic}): no video.")]
    if camera.skipped:
        kinds = ", ".join(f"{n} in {enc or 'no encoding'}" for enc, n in sorted(camera.skipped.items()))
        notes.append(f"Not decoded (not 8-bit colour or grey): {kinds}.")
    if camera.outside:
        notes.append(f"{camera.outside} frame(s) stamped outside every episode are not shown.")
    if not camera.videos:
        return [*out, *map(_note, [f"No frame of {camera.topic} could be shown.", *notes])]
    verdicts = {e.index: f"{e.task} #{e.index}: {_verdict(e.metrics)}" for e in contents.episodes}
    cards = []
    for v in camera.videos:
        title = verdicts.get(v.episode, f"episode {v.episode}") if v.episode is not None else "the whole bag"
        shown = v.size[0] * 2 if v.size[0] < SHOWN_WIDTH else v.size[0]
        figure = html.tag(
            "figure",
            html.join(
                [html.video(v.data, v.mime, title, shown), html.tag("figcaption", _video_caption(v, camera))]
            ),
            style=f"max-width: {max(shown, 240)}px",
        )
        cards.append(html.tag("div", html.join([html.tag("h3", title), figure]), class_="card"))
    return [*out, html.tag("div", html.join(cards), class_="cards"), *map(_note, notes)]


def _topics_section(contents: Any) -> list:
    rows = [
        [
            t,
            html.tag("code", contents.types.get(t, "?")),
            contents.counts[t],
            ", ".join(contents.qos.get(t, [])),
        ]
        for t in sorted(contents.counts)
    ]
    return [
        html.tag("h2", "Topics", id="topics"),
        html.table(["topic", "type", "messages", "durability"], rows, numeric=[False, False, True, False]),
    ]


def _nav(sections: Iterable[tuple[str, str]]) -> html.Markup:
    items = [html.tag("li", html.tag("a", text, href=f"#{anchor}")) for anchor, text in sections]
    return html.tag("nav", html.tag("ul", html.join(items)))


def build_page(contents: Any, bag: str | Path, png: bytes, camera: Camera | None = None) -> str:
    """The page of ``contents`` (a ``report.BagContents`` read from ``bag``) as one HTML string;
    ``png`` is the bag report's figure, ``camera`` what ``episode_videos`` made of the images."""
    camera = camera or Camera(CAMERA_TOPIC)
    name = Path(bag).name or str(bag)
    messages = sum(contents.counts.values())
    head = [
        html.tag("h1", f"Evaluation bag {name}"),
        html.tag(
            "p",
            html.join(
                [
                    html.tag("code", str(bag)),
                    f": {messages} messages on {len(contents.counts)} topics over "
                    f"{contents.duration_ns * 1e-9:.1f} s of recording; read by lgr2 bag-report.",
                ]
            ),
            class_="meta",
        ),
    ]
    sections = [("summary", "Summary"), ("policy", "Policy"), ("episodes", "Episodes")]
    sections += [("views", "Top and side views"), ("camera", "Camera"), ("topics", "Topics")]
    body = [*head, _nav(sections)]
    body += _summary_section(contents)
    body += _policy_section(contents)
    body += _episode_section(contents, camera)
    body += _figure_section(png, contents)
    body += _camera_section(contents, camera)
    body += _topics_section(contents)
    return html.page(f"Evaluation bag {name}", body)
