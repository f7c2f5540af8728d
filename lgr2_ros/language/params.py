"""RewardParams: what the language stage hands to the learning code, versioned JSON on the wire.

The record says what the reward is (task, final goal g*, waypoints, tolerance, dense-term
weights) and where it came from (instruction, description, program, backend, model, prompt
version and hash), so an evaluation can be traced to the exact prompt and answer, and lists
``warnings``: parts of the instruction the translation did not use, with the reason (a z given
for the bin, ...), so nothing is dropped without a word. Every
instance that leaves ``translate`` or ``from_json`` has been validated against the task's
workspace: the paper names hallucinated parameters as its main failure, and we catch them.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lgr2_ros.language.errors import ValidationError
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import cell_of
from lgr2_ros.world.tasks import (
    BIN_INNER_REACH,
    BIN_REST_Z,
    BURNER_SLIDE_RANGE,
    JOINT_LIMIT_MARGIN,
    KNOB_ANGLE_RANGE,
    MAX_HEIGHT,
    MICROWAVE_RANGE,
    TABLE_HEIGHT,
    TaskSpec,
    language_spec,
)

if TYPE_CHECKING:
    from lgr2_ros.world.maze_layout import MazeLayout

SCHEMA_VERSION = 1
MAX_WEIGHT = 10.0
MAX_WAYPOINTS = 32
MAX_WARNINGS = 32
MAX_SUBGOAL_REACH = 1.0  # m; the maze grid's diagonal is 0.74 m
GOAL_SOURCES = ("instruction", "env")
_PROVENANCE = ("instruction", "description", "program", "backend", "model", "prompt_version", "prompt_hash")
# Points may sit this far outside a limit (float noise from cm/mm conversion).
_EPS = 1e-9


@dataclass(frozen=True)
class RewardParams:
    """Parameters of r_phi for one task, plus their provenance.

    ``goal`` is g*: xyz in metres (Fetch world frame) for maze/pick_place/bin, the joint
    targets [microwave, knob_a, knob_b] for kitchen. ``goal_source`` is "env" only for a bin
    placed at random each episode: then the environment's desired goal (its bin centre)
    replaces ``goal`` (which shows the table-centre bin for reference).
    ``route_weight`` and ``subgoal_reach`` (maze only) are the terms of r_phi that read the
    maze's walls from the observation (``reward.py``).
    ``warnings`` are one-line notes about parts of the instruction that were read but not used
    (they do not change the reward). The field was added within schema version 1 with a default
    (empty), so records written before it load unchanged.
    """

    task: str
    goal: list[float]
    tolerance: float
    waypoints: list[list[float]] = field(default_factory=list)
    distance_weight: float = 0.0
    waypoint_weight: float = 0.0
    route_weight: float = 0.0
    subgoal_reach: float | None = None
    goal_source: str = "instruction"
    goal_cell: list[int] | None = None
    room: str | None = None
    bin_center: list[float] | None = None
    instruction: str = ""
    description: str = ""
    program: str = ""
    backend: str = ""
    model: str = ""
    prompt_version: str = ""
    prompt_hash: str = ""
    warnings: list[str] = field(default_factory=list)
    version: int = SCHEMA_VERSION

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict[str, Any], layout: MazeLayout | None = None) -> RewardParams:
        """Rebuild and re-validate a record (a foreign or hand-edited JSON is not trusted)."""
        if not isinstance(d, dict):
            raise ValidationError(f"reward params must be a JSON object, got {type(d).__name__}")
        if d.get("version") != SCHEMA_VERSION:
            raise ValidationError(f"reward params version {d.get('version')!r} is not {SCHEMA_VERSION}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValidationError(f"unknown reward params field(s): {', '.join(unknown)}")
        missing = sorted({"task", "goal", "tolerance"} - set(d))
        if missing:
            raise ValidationError(f"reward params miss field(s): {', '.join(missing)}")
        try:
            params = cls(**d)
        except TypeError as e:
            raise ValidationError(f"malformed reward params: {e}") from None
        return params.validated(layout)

    @classmethod
    def from_json(cls, text: str, layout: MazeLayout | None = None) -> RewardParams:
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValidationError(f"reward params are not JSON: {e}") from None
        return cls.from_dict(d, layout)

    def validated(self, layout: MazeLayout | None = None) -> RewardParams:
        """This record with derived fields filled (maze room), or ValidationError with the reason."""
        task_spec = _task(self.task)
        goal = _vector(self.goal, task_spec.goal_dim, "goal")
        waypoints = self.waypoints
        if not isinstance(waypoints, list) or len(waypoints) > MAX_WAYPOINTS:
            raise ValidationError(f"waypoints must be a list of at most {MAX_WAYPOINTS} points")
        wps = [_vector(w, task_spec.goal_dim, f"waypoint {i + 1}") for i, w in enumerate(waypoints)]
        tol = _scalar(self.tolerance, "tolerance")
        if not 0.0 < tol <= 4 * task_spec.tolerance:
            raise ValidationError(
                f"tolerance {tol:g} must be positive and at most 4x the task's {task_spec.tolerance:g}"
            )
        for name in ("distance_weight", "waypoint_weight", "route_weight"):
            w = _scalar(getattr(self, name), name)
            if not 0.0 <= w <= MAX_WEIGHT:
                raise ValidationError(f"{name} {w:g} must lie in [0, {MAX_WEIGHT:g}]")
        reach = None
        if self.subgoal_reach is not None:
            reach = _scalar(self.subgoal_reach, "subgoal_reach")
            if not 0.0 < reach <= MAX_SUBGOAL_REACH:
                raise ValidationError(f"subgoal_reach {reach:g} m must lie in (0, {MAX_SUBGOAL_REACH:g}] m")
        if self.goal_source not in GOAL_SOURCES:
            raise ValidationError(f"goal_source {self.goal_source!r} is not one of {', '.join(GOAL_SOURCES)}")
        if self.goal_source == "env" and self.task != "bin":
            raise ValidationError("only the bin task takes its goal from the environment")
        for name in _PROVENANCE:
            if not isinstance(getattr(self, name), str):
                raise ValidationError(f"{name} must be a string, got {getattr(self, name)!r}")
        notes = self.warnings
        if (
            not isinstance(notes, list)
            or len(notes) > MAX_WARNINGS
            or not all(isinstance(n, str) and "\n" not in n for n in notes)
        ):
            raise ValidationError(f"warnings must be a list of at most {MAX_WARNINGS} one-line strings")
        for name, owner in (
            ("goal_cell", "maze"),
            ("room", "maze"),
            ("bin_center", "bin"),
            ("subgoal_reach", "maze"),
        ):
            if self.task != owner and getattr(self, name) is not None:
                raise ValidationError(f"{name} belongs to the {owner} task, not {self.task}")
        if self.task != "maze" and self.route_weight:
            raise ValidationError("route_weight belongs to the maze task, not " + self.task)
        updates: dict[str, Any] = {"goal": goal, "waypoints": wps, "tolerance": tol, "subgoal_reach": reach}
        if self.task == "kitchen":
            for i, p in enumerate([*wps, goal]):
                _check_kitchen(p, "goal" if i == len(wps) else f"waypoint {i + 1}")
        else:
            for i, p in enumerate(wps):
                _check_reach(p, f"waypoint {i + 1}")
            if self.task == "maze":
                updates.update(_check_maze(goal, wps, self.goal_cell, tol, layout))
            elif self.task == "bin":
                updates["bin_center"] = _check_bin(goal, self.bin_center, self.goal_source, tol)
            else:
                _check_reach(goal, "goal")
        return dataclasses.replace(self, **updates)

    @property
    def sparse(self) -> bool:
        """r_phi is the task's 0/-1 reward: no dense term and no subgoal reach is set."""
        dense = self.distance_weight or self.waypoint_weight or self.route_weight
        return not dense and self.subgoal_reach is None

    def g_star(self, env_goal: np.ndarray | None = None) -> np.ndarray:
        """The final goal for a goal-conditioned policy (the env's own goal for a random bin)."""
        if self.goal_source == "env":
            if env_goal is None:
                raise ValueError("this bin is placed by the environment each episode: pass its desired goal")
            return np.asarray(env_goal, dtype=float).copy()
        return np.asarray(self.goal, dtype=float)


def _task(task: Any) -> TaskSpec:
    try:
        return language_spec(task)
    except (ValueError, TypeError):
        raise ValidationError(f"unknown task {task!r}") from None


def _scalar(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValidationError(f"{what} must be a finite number, got {v!r}")
    return float(v)


def _vector(v: Any, dim: int, what: str) -> list[float]:
    if not isinstance(v, (list, tuple)) or len(v) != dim:
        raise ValidationError(f"{what} must be a list of {dim} numbers, got {v!r}")
    return [_scalar(x, what) for x in v]


def _fmt(v: float) -> str:
    """Lengths and angles as people write them: at least 2 decimals, at most 4 (0.80, 1.105)."""
    if abs(v) >= 1e4:
        return f"{v:g}"
    s = f"{v:.4f}".rstrip("0")
    return s + "0" * max(0, 2 - len(s.split(".")[1]))


def _check_reach(p: list[float], what: str, low_z: float = TABLE_HEIGHT) -> None:
    """Inside the reachable box above the table (Fetch frame), with the reason if not."""
    x, y, z = p
    if not ws.X_RANGE[0] - _EPS <= x <= ws.X_RANGE[1] + _EPS:
        raise ValidationError(
            f"{what}: x {_fmt(x)} is outside the table (x {ws.X_RANGE[0]:.2f}..{ws.X_RANGE[1]:.2f})"
        )
    if not ws.Y_RANGE[0] - _EPS <= y <= ws.Y_RANGE[1] + _EPS:
        raise ValidationError(
            f"{what}: y {_fmt(y)} is outside the table (y {ws.Y_RANGE[0]:.2f}..{ws.Y_RANGE[1]:.2f})"
        )
    if z > MAX_HEIGHT + _EPS:
        raise ValidationError(f"{what}: z {_fmt(z)} is above the highest reachable {MAX_HEIGHT:.2f}")
    if z < low_z - _EPS:
        raise ValidationError(f"{what}: z {_fmt(z)} is below the table height {low_z:.2f}")


def _check_maze(
    goal: list[float], wps: list[list[float]], cell: list[int] | None, tol: float, layout: MazeLayout | None
) -> dict[str, Any]:
    """Maze goal: on the table, inside the maze grid, not in a wall or gate cell of ``layout``."""
    width, height = (layout.width, layout.height) if layout is not None else (ws.MAZE_CELLS, ws.MAZE_CELLS)
    for i, p in enumerate([*wps, goal]):
        what = "goal" if i == len(wps) else f"waypoint {i + 1}"
        x, y, z = p
        if abs(z - TABLE_HEIGHT) > tol:
            raise ValidationError(
                f"{what}: z {_fmt(z)} is not the table height {TABLE_HEIGHT:.2f} "
                "(the maze gripper stays on the table)"
            )
        (x0, x1), (y0, y1) = ws.MAZE_X_RANGE, ws.MAZE_Y_RANGE
        if not (x0 - _EPS <= x <= x1 + _EPS and y0 - _EPS <= y <= y1 + _EPS):
            raise ValidationError(
                f"{what}: ({_fmt(x)}, {_fmt(y)}) is outside the maze "
                f"(x {x0:.2f}..{x1:.2f}, y {y0:.2f}..{y1:.2f})"
            )
        row, col = (int(v) for v in cell_of(x, y, width, height))
        where = f"({_fmt(x)}, {_fmt(y)})"
        if layout is not None and layout.is_gate(row, col):
            raise ValidationError(f"{what}: {where} is on a gate (row {row}, column {col})")
        if layout is not None and layout.is_wall(row, col):
            raise ValidationError(f"{what}: {where} is inside a maze wall (row {row}, column {col})")
    row, col = (int(v) for v in cell_of(goal[0], goal[1], width, height))
    if cell is not None and list(cell) != [row, col]:
        raise ValidationError(f"goal_cell {cell} does not contain the goal {goal[:2]}")
    if layout is not None:
        room = layout.room_of(row, col)
    else:
        # Walls stand at interior rows/cols 2..W-3, so the two outer rows/cols of each side
        # belong to their named room whatever the layout.
        vert = "bottom" if row <= 1 else "top" if row >= height - 2 else None
        horiz = "left" if col <= 1 else "right" if col >= width - 2 else None
        room = f"{vert}_{horiz}" if vert and horiz else None
    return {"goal_cell": [row, col], "room": room}


def _check_bin(goal: list[float], center: Any, source: str, tol: float) -> list[float] | None:
    """Bin: the bin's walls on the table, the final place inside the bin at its floor."""
    if source == "env":
        if center is not None:
            raise ValidationError("a bin placed by the environment has no fixed bin_center")
        return None
    c = _vector(center, 2, "bin_center")
    for axis, v, (lo, hi) in (("x", c[0], ws.BIN_X_RANGE), ("y", c[1], ws.BIN_Y_RANGE)):
        if not lo - _EPS <= v <= hi + _EPS:
            raise ValidationError(
                f"bin centre {axis} {_fmt(v)} puts the bin's walls off the table "
                f"(bin centre {axis} {lo:.3f}..{hi:.3f})"
            )
    dx, dy = goal[0] - c[0], goal[1] - c[1]
    if max(abs(dx), abs(dy)) > BIN_INNER_REACH + _EPS:
        raise ValidationError(
            f"goal ({_fmt(goal[0])}, {_fmt(goal[1])}) is outside the bin centred at "
            f"({_fmt(c[0])}, {_fmt(c[1])}) "
            f"(a block centre must stay within {BIN_INNER_REACH:.3f} of it)"
        )
    if abs(goal[2] - BIN_REST_Z) > tol:
        raise ValidationError(
            f"goal z {_fmt(goal[2])} is not where a block rests in the bin (z {BIN_REST_Z:.3f} +- {tol:g})"
        )
    return c


def _check_kitchen(p: list[float], what: str) -> None:
    for name, v, (lo, hi) in (
        ("microwave", p[0], MICROWAVE_RANGE),
        ("knob_a (knob angle)", p[1], KNOB_ANGLE_RANGE),
        ("knob_b (burner slide)", p[2], BURNER_SLIDE_RANGE),
    ):
        if not lo - JOINT_LIMIT_MARGIN <= v <= hi + JOINT_LIMIT_MARGIN:
            raise ValidationError(f"{what}: {name} {_fmt(v)} is outside the joint range [{lo:g}, {hi:g}]")
