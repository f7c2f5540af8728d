"""The block detector's error and frame cost at several camera resolutions, in process (no ROS).

The scripted pick_place expert runs episodes (approach, grasp, carry: the views the policy sees);
at every tick each resolution renders the same state from the same camera and the detector
(``PerceptionCore``) finds the block, compared with the ground truth of that tick and binned by
the gripper-to-block distance (``perception_error.DISTANCE_BINS_M``). Also the bytes of one colour
plus depth frame and the render and detection time per frame.

    python benchmarks/perception_resolution.py --episodes 10 --json results/perception/resolution.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

import lgr2_ros.envs as lgr2_envs
from lgr2_ros.bagio.perception_error import DISTANCE_BINS_M, _bin_label, error_stats
from lgr2_ros.envs.camera import RealSenseCamera
from lgr2_ros.envs.experts import make_expert
from lgr2_ros.perception import PerceptionCore
from lgr2_ros.world.tasks import spec

RESOLUTIONS = ((640, 480), (424, 240), (320, 240))


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run(episodes: int, seed: int, resolutions: tuple[tuple[int, int], ...]) -> dict:
    env = lgr2_envs.make("pick_place").unwrapped
    cams = {f"{w}x{h}": RealSenseCamera(env.model, "realsense", w, h) for w, h in resolutions}
    core = PerceptionCore()
    expert = make_expert(env)
    rows: dict[str, list[tuple[np.ndarray, float] | None]] = {k: [] for k in cams}
    dist: list[float] = []
    cost = {k: {"render_s": 0.0, "detect_s": 0.0, "bytes": 0} for k in cams}
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        expert.reset()
        for _ in range(spec("pick_place").horizon):
            q = env._block_qpos
            truth = env.data.qpos[q : q + 3].copy()
            dist.append(float(np.linalg.norm(env.grip_pos - truth)))
            for key, cam in cams.items():
                t0 = time.perf_counter()
                rgb, depth = cam.rgb(env.data), cam.depth(env.data)
                info = cam.info(env.data)
                mm = np.where(np.isfinite(depth) & (depth > 0), np.round(depth * 1000.0), 0)
                mm = mm.clip(0, 65535).astype(np.uint16)
                t1 = time.perf_counter()
                k = np.array([[info.fx, 0, info.cx], [0, info.fy, info.cy], [0, 0, 1]])
                rot = info.rotation
                found = core.detect(rgb, mm, k, info.position, _quat(rot))
                t2 = time.perf_counter()
                c = cost[key]
                c["render_s"] += t1 - t0
                c["detect_s"] += t2 - t1
                c["bytes"] = rgb.nbytes + mm.nbytes
                det = found.get("object")
                rows[key].append(None if det is None else (det.position - truth, float(det.pixels)))
            obs, _, term, trunc, _ = env.step(expert.act(obs))
            if term or trunc:
                break
    env.close()
    d = np.array(dist)
    n = len(d)
    out: dict = {"episodes": episodes, "seed": seed, "frames": n, "cpu": _cpu(), "resolutions": {}}
    for key, r in rows.items():
        seen = np.array([x is not None for x in r])
        err = np.array([x[0] for x in r if x is not None]).reshape(-1, 3)
        px = np.array([x[1] for x in r if x is not None])
        dd = d[seen]
        res: dict = {
            "frame_bytes": cost[key]["bytes"],
            "render_ms": round(cost[key]["render_s"] / n * 1e3, 2),
            "detect_ms": round(cost[key]["detect_s"] / n * 1e3, 2),
            "detected_fraction": round(float(seen.mean()), 3),
            "median_pixels": float(np.median(px)) if len(px) else 0.0,
            "all": error_stats(err),
        }
        for lo, hi in itertools.pairwise(DISTANCE_BINS_M):
            sel_all = (d >= lo) & (d < hi)
            sel = (dd >= lo) & (dd < hi)
            res[_bin_label(lo, hi)] = {
                **error_stats(err[sel]),
                "detected_fraction": round(float(seen[sel_all].mean()), 3) if sel_all.any() else None,
            }
        out["resolutions"][key] = res
    return out


def _quat(r: np.ndarray) -> np.ndarray:
    """xyzw of a rotation matrix (the detector takes the camera's orientation as a quaternion)."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=float).reshape(-1))
    return np.array([q[1], q[2], q[3], q[0]])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    out = run(a.episodes, a.seed, RESOLUTIONS)
    out["load_at_start"] = os.getloadavg()[0]
    text = json.dumps(out, indent=1)
    print(text)
    if a.json:
        Path(a.json).write_text(text + "\n")


if __name__ == "__main__":
    main()
