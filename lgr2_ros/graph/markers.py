"""What /lgr2/markers shows (rviz2, Foxglove): the scene, the goal and the recent paths, as plain data.

Pure: the nodes turn these ``Marker`` values into visualization_msgs with
``lgr2_msgs_py.convert.markers_to_msg``. Every kind has a namespace of its own and stable ids
(a maze wall's id is its cell, ``row * width + col``), so a viewer replaces a marker in place
instead of piling up copies; an episode reset starts with a ``delete_all`` marker.

- the bridge (``SceneMarkers``): the maze walls and gates, the bin, and the paths of the gripper
  and of the block over the last ``PATH_TICKS`` ticks, a few times a second of wall time;
- the planner (``GoalMarkers``): g* as a sphere whose diameter is twice the tolerance (the
  region that counts as success) and the subgoal in force as a smaller sphere, when they change.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from lgr2_msgs_py.names import WORLD_FRAME
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import MazeLayout

Vec3 = tuple[float, float, float]
Rgba = tuple[float, float, float, float]

# -- namespaces (one per kind) and their ids -----------------------------------------------
GOAL_NS = "lgr2/goal"
SUBGOAL_NS = "lgr2/subgoal"
BIN_NS = "lgr2/bin"
WALL_NS = "lgr2/maze_walls"
GATE_NS = "lgr2/maze_gates"
GRIPPER_PATH_NS = "lgr2/path/gripper"
BLOCK_PATH_NS = "lgr2/path/block"
NAMESPACES = (GOAL_NS, SUBGOAL_NS, BIN_NS, WALL_NS, GATE_NS, GRIPPER_PATH_NS, BLOCK_PATH_NS)

SUBGOAL_DIAMETER = 0.02
PATH_TICKS = 250  # 10 s at 25 Hz
PATH_WIDTH = 0.004
WALL_HEIGHT = 0.035  # lgr2_ros.envs.maze.WALL_HEIGHT (kept equal by tests/test_markers.py)
GATE_THICKNESS = 0.002
PUBLISH_PERIOD_S = 0.2  # the bridge's scene and paths: 5 Hz of wall time

GOAL_RGBA: Rgba = (0.10, 0.80, 0.20, 0.35)
SUBGOAL_RGBA: Rgba = (1.00, 0.55, 0.00, 0.90)
BIN_RGBA: Rgba = (0.55, 0.35, 0.20, 0.40)
WALL_RGBA: Rgba = (0.30, 0.45, 0.65, 1.00)  # the maze asset's wall material
GATE_RGBA: Rgba = (0.20, 0.85, 0.45, 0.60)
GRIPPER_PATH_RGBA: Rgba = (0.85, 0.15, 0.15, 1.00)
BLOCK_PATH_RGBA: Rgba = (0.15, 0.30, 0.90, 1.00)

IDENTITY: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Marker:
    """One visualization_msgs/Marker: ``kind`` sphere | cube | line_strip; ``action`` add | delete |
    delete_all. ``scale`` is the box size or the sphere's diameters; a line strip's width is
    ``scale[0]`` and its ``points`` are world points."""

    ns: str
    id: int
    kind: str = "sphere"
    action: str = "add"
    position: Vec3 = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = IDENTITY
    scale: Vec3 = (1.0, 1.0, 1.0)
    color: Rgba = (1.0, 1.0, 1.0, 1.0)
    points: tuple[Vec3, ...] = ()
    frame_id: str = WORLD_FRAME
    stamp_ns: int = 0


def _vec(p: Iterable[float]) -> Vec3:
    x, y, z = (float(v) for v in p)
    return (x, y, z)


def delete_all(stamp_ns: int = 0) -> Marker:
    """Clears everything a viewer shows from /lgr2/markers (sent first after an episode reset)."""
    return Marker("", 0, action="delete_all", stamp_ns=stamp_ns)


def delete(ns: str, marker_id: int = 0, stamp_ns: int = 0) -> Marker:
    return Marker(ns, marker_id, action="delete", stamp_ns=stamp_ns)


def goal_marker(goal: np.ndarray, tolerance: float, stamp_ns: int = 0) -> Marker:
    d = 2.0 * float(tolerance)
    return Marker(
        GOAL_NS, 0, "sphere", position=_vec(goal), scale=(d, d, d), color=GOAL_RGBA, stamp_ns=stamp_ns
    )


def subgoal_marker(subgoal: np.ndarray, stamp_ns: int = 0) -> Marker:
    d = SUBGOAL_DIAMETER
    return Marker(
        SUBGOAL_NS,
        0,
        "sphere",
        position=_vec(subgoal),
        scale=(d, d, d),
        color=SUBGOAL_RGBA,
        stamp_ns=stamp_ns,
    )


def bin_marker(bin_pos: np.ndarray, stamp_ns: int = 0) -> Marker:
    """The bin as one translucent box: its outer footprint, from the table top to the wall top."""
    side = 2.0 * (ws.BIN_INNER_HALF + ws.BIN_WALL)
    z = ws.TABLE_TOP_Z + 0.5 * ws.BIN_WALL_HEIGHT
    return Marker(
        BIN_NS,
        0,
        "cube",
        position=(float(bin_pos[0]), float(bin_pos[1]), z),
        scale=(side, side, ws.BIN_WALL_HEIGHT),
        color=BIN_RGBA,
        stamp_ns=stamp_ns,
    )


def maze_markers(layout: MazeLayout, stamp_ns: int = 0) -> list[Marker]:
    """A box per wall cell (as tall as the maze's wall blocks) and a flat tile per gate cell; the
    id of either is the cell, ``row * width + col``."""
    sx, sy = layout.cell_size
    out = []
    grid = layout.grid
    for r in range(layout.height):
        for c in range(layout.width):
            x, y = (float(v) for v in layout.cell_center(r, c))
            if grid[r, c]:
                ns, height, rgba = WALL_NS, WALL_HEIGHT, WALL_RGBA
            elif layout.is_gate(r, c):
                ns, height, rgba = GATE_NS, GATE_THICKNESS, GATE_RGBA
            else:
                continue
            out.append(
                Marker(
                    ns,
                    r * layout.width + c,
                    "cube",
                    position=(x, y, ws.TABLE_TOP_Z + 0.5 * height),
                    scale=(sx, sy, height),
                    color=rgba,
                    stamp_ns=stamp_ns,
                )
            )
    return out


def path_marker(ns: str, points: Iterable[Iterable[float]], color: Rgba, stamp_ns: int = 0) -> Marker:
    return Marker(
        ns,
        0,
        "line_strip",
        scale=(PATH_WIDTH, 0.0, 0.0),
        color=color,
        points=tuple(_vec(p) for p in points),
        stamp_ns=stamp_ns,
    )


class SceneMarkers:
    """The bridge's markers: the static scene of the episode and the recent paths."""

    def __init__(self, path_ticks: int = PATH_TICKS) -> None:
        self.gripper: deque[Vec3] = deque(maxlen=path_ticks)
        self.block: deque[Vec3] = deque(maxlen=path_ticks)
        self.layout: MazeLayout | None = None
        self.bin: Vec3 | None = None

    def reset(
        self, layout: MazeLayout | None, stamp_ns: int = 0, bin_pos: np.ndarray | None = None
    ) -> list[Marker]:
        """A new episode: forget the paths; ``delete_all`` followed by the new scene."""
        self.gripper.clear()
        self.block.clear()
        self.layout = layout
        self.bin = None if bin_pos is None or not np.all(np.isfinite(bin_pos)) else _vec(bin_pos)
        return [delete_all(stamp_ns), *self.scene(stamp_ns)]

    def tick(
        self, ee: np.ndarray, object_pos: np.ndarray | None = None, bin_pos: np.ndarray | None = None
    ) -> None:
        """One state tick; non-finite positions are left out of the paths."""
        if np.all(np.isfinite(ee)):
            self.gripper.append(_vec(ee))
        if object_pos is not None and np.all(np.isfinite(object_pos)):
            self.block.append(_vec(object_pos))
        if bin_pos is not None and np.all(np.isfinite(bin_pos)):
            self.bin = _vec(bin_pos)

    def scene(self, stamp_ns: int = 0) -> list[Marker]:
        out = maze_markers(self.layout, stamp_ns) if self.layout is not None else []
        if self.bin is not None:
            out.append(bin_marker(np.array(self.bin), stamp_ns))
        return out

    def markers(self, stamp_ns: int = 0) -> list[Marker]:
        """The scene and the paths (a path shows once it has two points)."""
        out = self.scene(stamp_ns)
        for ns, pts, rgba in (
            (GRIPPER_PATH_NS, self.gripper, GRIPPER_PATH_RGBA),
            (BLOCK_PATH_NS, self.block, BLOCK_PATH_RGBA),
        ):
            if len(pts) >= 2:
                out.append(path_marker(ns, pts, rgba, stamp_ns))
        return out


class GoalMarkers:
    """The planner's markers: ``update`` answers the markers to send when g* or the subgoal
    changed since the last answer, None when nothing did."""

    def __init__(self) -> None:
        self._shown: tuple[Vec3 | None, float | None, Vec3 | None] = (None, None, None)

    def update(
        self,
        goal: np.ndarray | None,
        tolerance: float | None,
        subgoal: np.ndarray | None = None,
        stamp_ns: int = 0,
    ) -> list[Marker] | None:
        g = None if goal is None else _vec(goal)
        tol = None if goal is None or tolerance is None else float(tolerance)
        sg = None if goal is None or subgoal is None else _vec(subgoal)
        state = (g, tol, sg)
        if state == self._shown:
            return None
        self._shown = state
        out = [
            goal_marker(np.array(g), tol or 0.0, stamp_ns) if g is not None else delete(GOAL_NS, 0, stamp_ns)
        ]
        out.append(
            subgoal_marker(np.array(sg), stamp_ns) if sg is not None else delete(SUBGOAL_NS, 0, stamp_ns)
        )
        return out
