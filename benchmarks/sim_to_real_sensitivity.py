"""Success of a shipped policy against each of perception's faults injected in-process.

Runs ``lgr2 evaluate --sim-to-real ...`` on the same held-out episodes for one fault at a time and
writes one CSV row per setting: what a policy trained on the simulator's truth loses to each fault.

    python benchmarks/sim_to_real_sensitivity.py --policy policies/pick_place/lgr2 --episodes 100 \
        --out results/sim_to_real/pick_place_lgr2.csv
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import time
from pathlib import Path

from lgr2_ros.cli import main as lgr2
from lgr2_ros.rl.training.metrics import write_rows

# (label, options): one fault at a time, then the camera as measured on the graph, all together
SETTINGS: list[tuple[str, list[str]]] = [
    ("truth", []),
    ("no angular velocity", ["zero_block_angvel=true"]),
    ("camera 15 Hz", ["camera_every=2"]),
    ("latency 1 tick", ["latency_ticks=1"]),
    ("latency 2 ticks", ["latency_ticks=2"]),
    ("noise 3 mm", ["block_noise_m=0.003", "block_noise_near_m=0.003"]),
    ("noise 6 mm", ["block_noise_m=0.006", "block_noise_near_m=0.006"]),
    ("noise 12 mm", ["block_noise_m=0.012", "block_noise_near_m=0.012"]),
    ("bias 10 mm near the gripper", ["block_bias_near_m=[0, 0, 0.01]"]),
    ("hidden within 3 cm", ["occlusion_radius_m=0.03"]),
    ("extrinsics 5 mm 1 deg", ["extrinsics_m=0.005", "extrinsics_deg=1.0"]),
    ("fixed velocity 0", ["fixed_velocity=0.0"]),
]


def evaluate(policy: str, episodes: int, seed: int, faults: list[str]) -> dict:
    args = ["evaluate", "--policy", policy, "--episodes", str(episodes), "--seed", str(seed)]
    for f in faults:
        args += ["--sim-to-real", f]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        if lgr2(args) != 0:
            raise SystemExit(f"lgr2 {' '.join(args)} failed")
    return json.loads(out.getvalue().strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", required=True)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=2_000_000)
    ap.add_argument("--extra", action="append", default=[], metavar="LABEL:K=V;K=V", help="more settings")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    settings = SETTINGS + [(e.split(":", 1)[0], e.split(":", 1)[1].split(";")) for e in args.extra]
    rows = []
    for label, faults in settings:
        t0 = time.perf_counter()
        r = evaluate(args.policy, args.episodes, args.seed, faults)
        rows.append(
            {
                "setting": label,
                "options": " ".join(faults),
                "success": r["success_rate"],
                "final_distance": round(r["final_distance"], 4),
                "episodes": r["episodes"],
                "seed": r["seed"],
                "seconds": round(time.perf_counter() - t0, 1),
            }
        )
        print(f"{label:32s} {r['success_rate']:.2f}", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_rows(Path(args.out), rows)


if __name__ == "__main__":
    main()
