"""``lgr2 report --results DIR... --out report.html``: one self-contained HTML page of results.

The page (no network needed: images and videos are ``data:`` URIs, CSS inline, no script)
holds, per task, the IQM [95 % CI] of final and fresh-episode success of every method with
the success curves and their bootstrap bands, the performance profiles, and the probability
that the reference method (``--reference``, LGR2) improves on each baseline; with
``--policies``, an episode of each policy filmed by the task's camera (MP4/H.264 or WebM/VP9),
and with ``--bags``, the bag report's top view beside the policy of the bag's task (name the
policy with ``POLICY=BAG`` when a task has several). Statistics: lgr2_ros.analysis.stats.

Exit status: 0 with the page written; 2 when a results path, policy folder or bag cannot be
read (one line on stderr).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

from lgr2_ros.analysis import stats
from lgr2_ros.analysis.media import FORMATS, encode_video
from lgr2_ros.analysis.report import REFERENCE, ReportOptions, Rollout, build_report
from lgr2_ros.analysis.runs import ResultsError, load_runs
from lgr2_ros.rl.core.seeds import HELD_OUT_SEED


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--results",
        nargs="+",
        required=True,
        metavar="DIR",
        help="folders with summary.csv, their parent (e.g. results/), or run folders with metrics.csv",
    )
    parser.add_argument("--out", default="report.html", help="HTML file to write")
    parser.add_argument(
        "--policies",
        nargs="*",
        default=[],
        metavar="FOLDER",
        help="policy folders to film, e.g. policies/*/*",
    )
    parser.add_argument(
        "--bags",
        nargs="*",
        default=[],
        metavar="[POLICY=]BAG",
        help="evaluation bags: top view beside the policy of the bag's task (or the POLICY named)",
    )
    parser.add_argument("--methods", default=None, help="comma-separated methods to keep (default: all)")
    parser.add_argument("--reference", default=REFERENCE, help="method compared with each baseline")
    parser.add_argument("--reps", type=int, default=stats.DEFAULT_REPS, help="bootstrap resamples")
    parser.add_argument("--seed", type=int, default=stats.DEFAULT_SEED, help="bootstrap seed")
    parser.add_argument("--title", default="LGR2 results", help="the page's title")
    parser.add_argument(
        "--video-format", choices=sorted(FORMATS), default="mp4", help="H.264 in MP4 or VP9 in WebM"
    )
    parser.add_argument("--width", type=int, default=160, help="video width in pixels")
    parser.add_argument("--height", type=int, default=120, help="video height in pixels")
    parser.add_argument("--fps", type=float, default=10.0, help="video frames per second")
    parser.add_argument("--frame-every", type=int, default=2, help="film every N-th control step")
    parser.add_argument(
        "--episode-seed", type=int, default=HELD_OUT_SEED, help="reset seed of the filmed episode"
    )


def render_rollout(
    folder: str | Path,
    width: int = 160,
    height: int = 120,
    fps: float = 10.0,
    frame_every: int = 2,
    seed: int = HELD_OUT_SEED,
    fmt: str = "mp4",
) -> tuple[Rollout, str]:
    """One episode of the policy in ``folder`` filmed by its task's camera; also the task."""
    from tqdm import tqdm

    from lgr2_ros.envs import horizon
    from lgr2_ros.envs import make as make_env
    from lgr2_ros.rl.algos.registry import load_policy
    from lgr2_ros.rl.core.policy_io import read_metadata

    meta = read_metadata(folder)
    task = meta["task"]
    env = make_env(task, render_mode="rgb_array", width=width, height=height)
    try:
        policy = load_policy(folder, env=env, task=task)
        obs, _ = env.reset(seed=seed)
        policy.reset()
        frames = [env.render()]
        info: dict = {}
        steps = 0
        for steps in tqdm(range(1, horizon(env) + 1), desc=f"filming {folder}", unit="step", leave=False):
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            if steps % frame_every == 0 or terminated or truncated:
                frames.append(env.render())
            if terminated or truncated:
                break
    finally:
        env.close()
    data, mime = encode_video(frames, fps, fmt)
    verdict = "success" if float(info.get("is_success", 0.0)) > 0 else "no success"
    caption = (
        f"{task}, {meta.get('algorithm', '?')}: episode seed {seed}, {steps} steps, {verdict} at the "
        f"last step; {len(frames)} frames at {fps:g} fps, every {frame_every} step(s)"
    )
    return Rollout(title=str(folder), caption=caption, video=data, video_mime=mime, width=width * 2), task


def bag_top_view(bag: str | Path) -> tuple[bytes, str, str]:
    """The bag report's figure as PNG bytes, the bag's task and a caption."""
    from lgr2_ros.bagio.report import plot, read_bag

    contents = read_bag(bag)
    with tempfile.TemporaryDirectory() as tmp:
        png = plot(contents, Path(tmp) / "top.png").read_bytes()
    tasks = sorted({e.task for e in contents.episodes})
    s = contents.summary
    rate = s.get("success_rate", math.nan)
    caption = f"bag {bag}: success rate {rate:.2f} over {s.get('episodes', 0)} episode(s)"
    return png, (tasks[0] if tasks else ""), caption


def _split_bag(spec: str) -> tuple[str | None, str]:
    policy, sep, bag = spec.partition("=")
    return (policy.rstrip("/"), bag) if sep else (None, spec)


def _check(args: argparse.Namespace) -> str | None:
    if args.reps < 1:
        return f"--reps must be at least 1, got {args.reps}"
    if min(args.width, args.height) < 16:
        return f"--width and --height must be at least 16 pixels, got {args.width}x{args.height}"
    if not args.fps > 0:
        return f"--fps must be above 0, got {args.fps}"
    if args.frame_every < 1:
        return f"--frame-every must be at least 1, got {args.frame_every}"
    return None


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    problem = _check(args)
    if problem:
        print(f"lgr2 report: {problem}", file=sys.stderr)
        return 2

    try:
        runs = load_runs(args.results)
    except (ResultsError, OSError, ValueError) as e:
        print(f"lgr2 report: {e}", file=sys.stderr)
        return 2
    if args.methods:
        keep = {m.strip() for m in args.methods.split(",") if m.strip()}
        runs = [r for r in runs if r.method in keep]
        if not runs:
            print(f"lgr2 report: no run of {', '.join(sorted(keep))} under the results", file=sys.stderr)
            return 2

    from lgr2_ros.rl.core.policy_io import PolicyLoadError

    rollouts: list[Rollout] = []
    tasks: list[str] = []
    folders: list[Path] = []
    for folder in tqdm(args.policies, desc="policies", unit="policy"):
        try:
            rollout, task = render_rollout(
                folder,
                args.width,
                args.height,
                args.fps,
                args.frame_every,
                args.episode_seed,
                args.video_format,
            )
        except (PolicyLoadError, OSError, ValueError) as e:
            print(f"lgr2 report: {folder}: {e}", file=sys.stderr)
            return 2
        rollouts.append(rollout)
        tasks.append(task)
        folders.append(Path(folder).resolve())
    for spec in tqdm(args.bags, desc="bags", unit="bag"):
        policy, bag = _split_bag(spec)
        if not Path(bag).exists():
            print(f"lgr2 report: bag {bag} does not exist", file=sys.stderr)
            return 2
        try:
            png, task, caption = bag_top_view(bag)
        except Exception as e:  # rosbags' reader errors have no common base beyond this
            print(f"lgr2 report: bag {bag} cannot be read ({e})", file=sys.stderr)
            return 2
        if policy is not None:
            index = next((i for i, f in enumerate(folders) if f == Path(policy).resolve()), None)
        else:
            index = next((i for i, t in enumerate(tasks) if t == task and rollouts[i].image is None), None)
        if index is None:
            rollouts.append(Rollout(title=f"bag {bag}", image=png, image_caption=caption))
        else:
            rollouts[index].image, rollouts[index].image_caption = png, caption

    options = ReportOptions(
        reference=args.reference, reps=args.reps, seed=args.seed, title=args.title, sources=list(args.results)
    )
    page = build_report(runs, rollouts, options, progress=lambda it, desc: tqdm(it, desc=desc, leave=False))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page, encoding="utf-8")
    print(f"{out} ({out.stat().st_size / 1e6:.2f} MB)")
    return 0
