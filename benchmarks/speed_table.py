"""Markdown speed table from results/bench_sac.json (pasted into docs/learning.md)."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def main(path: str = "results/bench_sac.json") -> None:
    r = json.loads(Path(path).read_text())
    print(
        f"pick_place ({r['env_id']}), 3x{r['hidden']} nets, batch {r['batch']}, UTD {r['utd']}, "
        f"{r['threads']} torch thread(s), medians of {r['rounds']} alternating blocks "
        f"of {r['block_steps']} steps"
    )
    print()
    print("| | env steps/s (training) |")
    print("|---|---|")
    print(f"| ours (cpu preset) | {r['ours_steps_per_s']} |")
    print(f"| stable-baselines3 SAC + HerReplayBuffer, same threads | {r['sb3_steps_per_s']} |")
    if r.get("sb3_default_threads_steps_per_s"):
        print(
            f"| stable-baselines3, torch default ({r['sb3_default_threads']} threads) | "
            f"{r['sb3_default_threads_steps_per_s']} |"
        )
    print(f"| **ratio ours / SB3 (same threads)** | **{r['ratio_vs_sb3']}x** |")
    print()
    print(f"One update = {r['update_gflop']} GFLOP (analytic, `sac.update_flops`).")
    print()
    print("| update variant (each row adds one change) | ms / update | updates/s | GFLOP/s | vs textbook |")
    print("|---|---|---|---|---|")
    base = r["ablation"][0]["update_ms"]
    for row in r["ablation"]:
        speedup = base / row["update_ms"]
        print(
            f"| {row['variant']} | {row['update_ms']:.1f} | {row['updates_per_s']} | "
            f"{row['gflops_per_s']} | {speedup:.2f}x |"
        )
    c = r["critic_fusion"]
    print()
    print(
        f"Critic forward+backward alone: two MLPs {c['separate_ms']} ms, one 2-member ensemble "
        f"{c['ensemble_ms']} ms ({c['speedup']}x)."
    )


if __name__ == "__main__":
    main(*sys.argv[1:])
