"""The results page in a real browser: Debian's headless Chromium, driven by Selenium through
Debian's chromedriver (no browser download). The page must load with no console error, every
image decoded, every video's metadata loaded with a duration, and show something.

Chromium and chromedriver are installed by scripts/system_deps.sh; without them these tests fail.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from browser import CHROMIUM, assert_healthy, assert_self_contained, chromium, inspect

from lgr2_ros.analysis import figures, html
from lgr2_ros.analysis.media import encode_video
from lgr2_ros.analysis.report import ReportOptions, Rollout, build_report
from lgr2_ros.analysis.runs import load_runs

ROOT = Path(__file__).resolve().parent.parent
REPS = 200


def _tiny_results(root: Path) -> Path:
    """Two methods x two seeds on one task, with a success curve per run."""
    exp = root / "exp"
    exp.mkdir(parents=True)
    rows = ["task,algo,seed,steps,final_success,best_success,fresh_success"]
    curves = {("lgr2", 0): [0.1, 0.5, 0.9], ("lgr2", 1): [0.0, 0.6, 0.8]}
    curves |= {("l2r", 0): [0.0, 0.2, 0.5], ("l2r", 1): [0.1, 0.3, 0.6]}
    for (algo, seed), values in curves.items():
        rows.append(f"reach,{algo},{seed},300,{values[-1]},{max(values)},{values[-1] - 0.05:.2f}")
        run = exp / "reach" / algo / f"seed{seed}"
        run.mkdir(parents=True)
        lines = ["step,eval/success_rate"] + [f"{100 * (i + 1)},{v}" for i, v in enumerate(values)]
        (run / "metrics.csv").write_text("\n".join(lines) + "\n")
    (exp / "summary.csv").write_text("\n".join(rows) + "\n")
    return exp


def _frames(n: int = 3, h: int = 120, w: int = 160) -> list[np.ndarray]:
    out = []
    for i in range(n):
        frame = np.zeros((h, w, 3), np.uint8)
        frame[:, :, 0] = np.linspace(0, 255, w, dtype=np.uint8)[None, :]
        frame[h // 3 : 2 * h // 3, 20 + 40 * i : 60 + 40 * i] = (255, 255, 0)  # a block moving right
        out.append(frame)
    return out


def _png() -> bytes:
    fig = figures.figure(2.0, 1.5)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot([0, 1, 2], [0, 1, 0.5])
    return figures.png(fig)


def test_the_report_loads_in_chromium_with_every_image_and_video(tmp_path) -> None:
    runs = load_runs([_tiny_results(tmp_path)])
    mp4, mp4_mime = encode_video(_frames(), fps=10, fmt="mp4")
    webm, webm_mime = encode_video(_frames(h=61, w=81), fps=10, fmt="webm")  # odd sizes are padded
    assert mp4_mime == "video/mp4" and mp4[4:8] == b"ftyp"
    assert webm_mime == "video/webm" and webm[:4] == b"\x1a\x45\xdf\xa3"
    rollouts = [
        Rollout("reach/lgr2", "three frames", mp4, mp4_mime, 320, image=_png(), image_caption="top view"),
        Rollout("reach/l2r", "three frames", webm, webm_mime, 160),
    ]
    text = build_report(runs, rollouts, ReportOptions(reps=REPS, title="tiny <report>"))
    assert "<title>tiny &lt;report&gt;</title>" in text
    assert "P(lgr2 &gt; baseline)" in text and "IQM [CI]" in text
    assert_self_contained(text)
    page = tmp_path / "report.html"
    page.write_text(text, encoding="utf-8")

    broken = tmp_path / "broken.html"  # the checks catch a page that reaches out or lacks media
    broken.write_text(
        html.page("broken", [html.Markup('<img src="https://example.invalid/x.png" alt="x">')]),
        encoding="utf-8",
    )
    with chromium(tmp_path) as driver:
        state = inspect(driver, page)
        # the bag PNG, the success curves, and two performance profiles (final and fresh)
        assert_healthy(state, images=4, videos=2)
        assert [round(v["duration"], 1) for v in state["videos"]] == [0.3, 0.3]  # 3 frames at 10 fps
        bad = inspect(driver, broken, timeout=3.0)
    assert bad["errors"], "a blocked outside image is a console error"
    assert bad["images"][0]["width"] == 0


def _reach_bag(path: Path) -> Path:
    """A bag with one reach episode, written the way the evaluate node records one."""
    from lgr2_msgs_py import names
    from lgr2_ros.bagio.recorder import BagRecorder, typestore

    store, rec = typestore(), BagRecorder(path)
    ty = store.types
    for spec in names.TOPICS:
        if spec.name in (names.STATUS, names.EE_POSE, names.GRIPPER_CMD):
            rec.add_topic(spec.name, spec.type, spec.qos)
    clock = [0]

    def write(topic: str, msg, msgtype: str) -> None:
        clock[0] += 1_000_000
        rec.write(topic, clock[0], bytes(store.serialize_cdr(msg, msgtype)))

    def stamp(ns: int):
        return ty["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    def status(event: str, **values) -> None:
        kv = [ty["diagnostic_msgs/msg/KeyValue"](key=k, value=str(v)) for k, v in values.items()]
        kv.append(ty["diagnostic_msgs/msg/KeyValue"](key=names.STATUS_EVENT_KEY, value=event))
        st = ty["diagnostic_msgs/msg/DiagnosticStatus"](
            level=0, name="evaluate", message=event, hardware_id="", values=kv
        )
        header = ty["std_msgs/msg/Header"](stamp=stamp(0), frame_id="world")
        write(names.STATUS, ty["diagnostic_msgs/msg/DiagnosticArray"](header=header, status=[st]),
              "diagnostic_msgs/msg/DiagnosticArray")  # fmt: skip

    t0, dt, goal = 10**9, 40_000_000, (1.30, 0.75, 0.50)
    path_xyz = [(1.20, 0.70, 0.45), (1.25, 0.72, 0.48), (1.30, 0.75, 0.50)]
    status(
        "episode_start", episode=0, start_ns=t0, task="reach", goal=",".join(map(str, goal)), tolerance=0.05
    )
    for i, xyz in enumerate(path_xyz):
        header = ty["std_msgs/msg/Header"](stamp=stamp(t0 + i * dt), frame_id="world")
        pose = ty["geometry_msgs/msg/Pose"](
            position=ty["geometry_msgs/msg/Point"](x=xyz[0], y=xyz[1], z=xyz[2]),
            orientation=ty["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        write(names.EE_POSE, ty["geometry_msgs/msg/PoseStamped"](header=header, pose=pose),
              "geometry_msgs/msg/PoseStamped")  # fmt: skip
    end = t0 + (len(path_xyz) - 1) * dt
    status("episode_end", episode=0, start_ns=t0, end_ns=end, success=True)
    rec.close()
    return path


def test_lgr2_report_films_a_shipped_policy_and_shows_a_bag(tmp_path, capsys) -> None:
    from lgr2_ros.cli import main

    results = _tiny_results(tmp_path)
    bag = _reach_bag(tmp_path / "bag")
    out = tmp_path / "page" / "report.html"
    policy = ROOT / "policies" / "reach" / "sac"
    argv = ["report", "--results", str(results), "--out", str(out), "--reps", str(REPS)]
    argv += ["--policies", str(policy), "--bags", str(bag), "--frame-every", "5"]
    assert main(argv) == 0
    assert str(out) in capsys.readouterr().out
    text = out.read_text(encoding="utf-8")
    assert_self_contained(text)
    assert "reach, sac: episode seed 2000000" in text and "success rate 1.00 over 1 episode" in text
    assert text.count("<video") == 1 and "data:video/mp4;base64," in text
    with chromium(tmp_path) as driver:
        state = inspect(driver, out)
    assert_healthy(state, images=4, videos=1)  # the bag's top view, curves, two profiles
    assert state["videos"][0]["duration"] == pytest.approx(11 / 10, abs=0.05)  # 50 steps, every 5th + first


def test_lgr2_report_refuses_a_missing_results_folder(tmp_path, capsys) -> None:
    from lgr2_ros.cli import main

    assert main(["report", "--results", str(tmp_path / "nowhere"), "--out", str(tmp_path / "r.html")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "r.html").exists()


def test_chromium_is_installed_by_the_system_deps_script() -> None:
    script = (ROOT / "scripts" / "system_deps.sh").read_text()
    assert "chromium" in script and "chromium-driver" in script
    assert shutil.which("chromium") or Path(CHROMIUM).is_file()
