"""Evaluation metrics of episodes, computed the same way live (evaluate node) and from a bag.

Per episode: success (the achieved goal came within the tolerance of g*), time to success
(simulated seconds from the episode's first tick), gripper path length, and the RMS jerk
of the commanded Cartesian velocity (second difference of velocity over dt^2): smooth
commands matter on a real arm, and clamps or a chattering policy show up here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lgr2_ros.world import workspace as ws


@dataclass
class EpisodeData:
    goal: np.ndarray
    tolerance: float
    stamps_ns: list[int] = field(default_factory=list)
    ee: list[np.ndarray] = field(default_factory=list)
    achieved: list[np.ndarray] = field(default_factory=list)
    command_stamps_ns: list[int] = field(default_factory=list)
    commands: list[np.ndarray] = field(default_factory=list)

    def add_tick(self, stamp_ns: int, ee: np.ndarray, achieved: np.ndarray) -> bool:
        """Record a tick; True when it reaches the goal."""
        self.stamps_ns.append(int(stamp_ns))
        self.ee.append(np.asarray(ee, dtype=float))
        self.achieved.append(np.asarray(achieved, dtype=float))
        return float(np.linalg.norm(self.achieved[-1] - self.goal)) <= self.tolerance

    def keep_commands_before(self, end_ns: int) -> None:
        kept = [(s, a) for s, a in zip(self.command_stamps_ns, self.commands, strict=True) if s < end_ns]
        self.command_stamps_ns = [s for s, _ in kept]
        self.commands = [a for _, a in kept]

    def add_command(self, stamp_ns: int, action: np.ndarray) -> None:
        self.command_stamps_ns.append(int(stamp_ns))
        self.commands.append(np.asarray(action, dtype=float))


def episode_metrics(
    ep: EpisodeData, dt: float = ws.CONTROL_DT, action_scale: float = ws.ACTION_SCALE
) -> dict:
    order = np.argsort(ep.stamps_ns, kind="stable")
    stamps = np.asarray(ep.stamps_ns, dtype=np.int64)[order]
    ach = np.asarray(ep.achieved, dtype=float).reshape(-1, 3)[order]
    ee = np.asarray(ep.ee, dtype=float).reshape(-1, 3)[order]
    dist = np.linalg.norm(ach - ep.goal, axis=1) if len(ach) else np.zeros(0)
    hit = np.flatnonzero(dist <= ep.tolerance)
    success = bool(hit.size)
    out = {
        "success": success,
        "ticks": len(stamps),
        "time_to_success_s": float((stamps[hit[0]] - stamps[0]) * 1e-9) if success else None,
        "final_distance_m": float(dist[-1]) if len(dist) else None,
        "path_length_m": float(np.sum(np.linalg.norm(np.diff(ee, axis=0), axis=1))) if len(ee) > 1 else 0.0,
        "command_jerk_rms": None,
    }
    if len(ep.commands) >= 3:
        corder = np.argsort(ep.command_stamps_ns, kind="stable")
        v = np.asarray(ep.commands, dtype=float)[corder, :3] * action_scale / dt
        jerk = np.diff(v, n=2, axis=0) / dt**2
        out["command_jerk_rms"] = float(np.sqrt(np.mean(np.sum(jerk**2, axis=1))))
    return out


def summarize(episodes: list[dict]) -> dict:
    """Success rate and means over episodes (time to success over successful ones)."""
    n = len(episodes)

    def mean(key: str, only_success: bool = False) -> float | None:
        vals = [e[key] for e in episodes if e.get(key) is not None and (e["success"] or not only_success)]
        return float(np.mean(vals)) if vals else None

    return {
        "episodes": n,
        "successes": sum(bool(e["success"]) for e in episodes),
        "success_rate": float(np.mean([bool(e["success"]) for e in episodes])) if n else 0.0,
        "time_to_success_s": mean("time_to_success_s", only_success=True),
        "path_length_m": mean("path_length_m"),
        "command_jerk_rms": mean("command_jerk_rms"),
    }
