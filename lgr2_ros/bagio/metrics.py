"""Evaluation metrics of episodes, computed the same way live (evaluate node) and from a bag.

Per episode: success (the achieved goal came within the tolerance of g*: for the kitchen
every sub-task, microwave and knob, each within it, the task's ``groups``), time to success
(simulated seconds from the episode's first tick), gripper path length, and the RMS jerk
of the commanded Cartesian velocity (second difference of velocity over dt^2): smooth
commands matter on a real arm, and clamps or a chattering policy show up here.

Every key names its unit (``UNITS``). ``episode_metrics`` keeps full precision, so the
means of ``summarize`` are taken over unrounded values and rounded once, to ``DECIMALS``;
``round_episode`` rounds one episode's metrics the same way for printing or saving.
``command_jerk_rms`` is the older name of ``command_jerk_rms_m_s3`` (same value), kept for
readers of earlier summaries.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from lgr2_ros.world import workspace as ws
from lgr2_ros.world.tasks import goal_error

JERK_KEY = "command_jerk_rms_m_s3"
JERK_KEY_OLD = "command_jerk_rms"

# key -> unit of every metric in an episode's metrics and in a summary
UNITS: dict[str, str] = {
    "episodes": "count",
    "successes": "count",
    "success_rate": "fraction of episodes (0-1)",
    "success": "bool",
    "ticks": "count of control ticks",
    "time_to_success_s": "s (simulated, from the episode's first tick)",
    "final_distance_m": "m (achieved goal to g* at the last tick; the kitchen: its largest sub-task "
    "error, joint units)",
    "path_length_m": "m (gripper)",
    JERK_KEY: "m/s^3 (RMS over the episode's commands)",
    JERK_KEY_OLD: f"m/s^3 (the same value as {JERK_KEY})",
    "faulted": "count of episodes a node's death ended (left out of every other count and mean)",
    "fault": "the node(s) whose death ended the episode",
    "faults": "list of node deaths: node, reason, returncode, episode (null: between episodes), "
    "stamp_ns (the episode's last tick then), time_ns (wall clock)",
}

# decimals each float is rounded to on output: 0.1 mm, 1 ms, 0.01 m/s^3
DECIMALS: dict[str, int] = {
    "success_rate": 4,
    "time_to_success_s": 3,
    "final_distance_m": 4,
    "path_length_m": 4,
    JERK_KEY: 2,
    JERK_KEY_OLD: 2,
}


def _rounded(key: str, value):
    if value is None or key not in DECIMALS or isinstance(value, bool):
        return value
    return round(float(value), DECIMALS[key])


def round_episode(metrics: dict) -> dict:
    """One episode's metrics rounded to ``DECIMALS``, with the unit-named jerk key present."""
    out = dict(metrics)
    if JERK_KEY_OLD in out and JERK_KEY not in out:
        out[JERK_KEY] = out[JERK_KEY_OLD]
    return {k: _rounded(k, v) for k, v in out.items()}


@dataclass
class EpisodeData:
    goal: np.ndarray
    tolerance: float
    stamps_ns: list[int] = field(default_factory=list)
    ee: list[np.ndarray] = field(default_factory=list)
    achieved: list[np.ndarray] = field(default_factory=list)
    command_stamps_ns: list[int] = field(default_factory=list)
    commands: list[np.ndarray] = field(default_factory=list)
    groups: tuple[tuple[int, ...], ...] = ((0, 1, 2),)  # the task's (TaskSpec.groups)

    def error(self, achieved: np.ndarray) -> np.ndarray:
        """The goal error of achieved goals (..., 3): the largest group's distance."""
        return goal_error(achieved, self.goal, self.groups)

    def add_tick(self, stamp_ns: int, ee: np.ndarray, achieved: np.ndarray) -> bool:
        """Record a tick; True when it reaches the goal."""
        self.stamps_ns.append(int(stamp_ns))
        self.ee.append(np.asarray(ee, dtype=float))
        self.achieved.append(np.asarray(achieved, dtype=float))
        return float(self.error(self.achieved[-1])) <= self.tolerance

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
    """One episode's metrics at full precision (``round_episode`` rounds them for output)."""
    order = np.argsort(ep.stamps_ns, kind="stable")
    stamps = np.asarray(ep.stamps_ns, dtype=np.int64)[order]
    ach = np.asarray(ep.achieved, dtype=float).reshape(-1, 3)[order]
    ee = np.asarray(ep.ee, dtype=float).reshape(-1, 3)[order]
    dist = ep.error(ach) if len(ach) else np.zeros(0)
    hit = np.flatnonzero(dist <= ep.tolerance)
    success = bool(hit.size)
    out = {
        "success": success,
        "ticks": len(stamps),
        "time_to_success_s": float((stamps[hit[0]] - stamps[0]) * 1e-9) if success else None,
        "final_distance_m": float(dist[-1]) if len(dist) else None,
        "path_length_m": float(np.sum(np.linalg.norm(np.diff(ee, axis=0), axis=1))) if len(ee) > 1 else 0.0,
        JERK_KEY: None,
    }
    if len(ep.commands) >= 3:
        corder = np.argsort(ep.command_stamps_ns, kind="stable")
        v = np.asarray(ep.commands, dtype=float)[corder, :3] * action_scale / dt  # m/s
        jerk = np.diff(v, n=2, axis=0) / dt**2  # m/s^3
        out[JERK_KEY] = float(np.sqrt(np.mean(np.sum(jerk**2, axis=1))))
    out[JERK_KEY_OLD] = out[JERK_KEY]
    return out


def summarize(episodes: list[dict]) -> dict:
    """Success rate and means over episodes (time to success over successful ones), each
    computed from the episodes' unrounded values and rounded once to ``DECIMALS``.

    An episode with a ``fault`` (a node died during it) is counted in ``faulted`` only: the
    graph failed there, not the policy.
    """
    faulted = sum(bool(e.get("fault")) for e in episodes)
    episodes = [e for e in episodes if not e.get("fault")]
    n = len(episodes)

    def value(e: dict, key: str):
        v = e.get(key)
        return e.get(JERK_KEY_OLD) if v is None and key == JERK_KEY else v  # older episodes

    def mean(key: str, only_success: bool = False) -> float | None:
        vals = [value(e, key) for e in episodes if e["success"] or not only_success]
        vals = [v for v in vals if v is not None]
        return _rounded(key, np.mean(vals)) if vals else None

    jerk = mean(JERK_KEY)
    return {
        "episodes": n,
        "successes": sum(bool(e["success"]) for e in episodes),
        "success_rate": _rounded("success_rate", np.mean([bool(e["success"]) for e in episodes]))
        if n
        else 0.0,
        "time_to_success_s": mean("time_to_success_s", only_success=True),
        "path_length_m": mean("path_length_m"),
        JERK_KEY: jerk,
        JERK_KEY_OLD: jerk,
        "faulted": faulted,
    }


def fault_from_values(values: Mapping[str, str]) -> dict:
    """A node death as the summary lists it, from the values of the evaluator's ``fault``
    status event (live and from a bag alike; an empty ``episode`` or ``stamp_ns``: none)."""

    def number(key: str) -> int | None:
        text = values.get(key, "")
        return int(text) if text not in ("", "None") else None

    return {
        "node": values.get("node", ""),
        "reason": values.get("reason", ""),
        "returncode": number("returncode"),
        "episode": number("episode"),
        "stamp_ns": number("stamp_ns"),
        "time_ns": number("time_ns"),
    }
