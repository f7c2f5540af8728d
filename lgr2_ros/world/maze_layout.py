"""Four-room maze layouts on a W x H grid (the paper's appendix A.2), as pure numpy.

Kept apart from the MuJoCo task so that the language stage can check that a goal is
not inside a wall, name rooms ("bottom right room") and plot layouts without physics.

Grid convention: ``grid[row, col]``; ``col`` runs along world x, ``row`` along world y.
Seen from above with x to the right and y up, "right" is high x and "top" is high y.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from lgr2_ros.world.workspace import MAZE_CELLS, MAZE_X_RANGE, MAZE_Y_RANGE, WORK_Z

ROOMS = ("bottom_left", "bottom_right", "top_left", "top_right")
Cell = tuple[int, int]


def cell_size(width: int, height: int) -> tuple[float, float]:
    """(x, y) size in metres of one cell of a width x height grid over the maze's area."""
    return (MAZE_X_RANGE[1] - MAZE_X_RANGE[0]) / width, (MAZE_Y_RANGE[1] - MAZE_Y_RANGE[0]) / height


def cell_center(row: np.ndarray | int, col: np.ndarray | int, width: int, height: int) -> np.ndarray:
    """World xy (..., 2) of cell centres; rows and columns broadcast."""
    sx, sy = cell_size(width, height)
    row, col = np.broadcast_arrays(np.asarray(row, np.float64), np.asarray(col, np.float64))
    return np.stack([MAZE_X_RANGE[0] + (col + 0.5) * sx, MAZE_Y_RANGE[0] + (row + 0.5) * sy], axis=-1)


def subgoal_box(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """xyz corners of the box spanned by the cell centres at the working height: where the higher
    level's maze subgoals live (a subgoal off the centres would ask the fingers into the border)."""
    (x0, y0), (x1, y1) = cell_center([0, height - 1], [0, width - 1], width, height)
    return np.array([x0, y0, WORK_Z]), np.array([x1, y1, WORK_Z])


def cell_of(
    x: np.ndarray | float, y: np.ndarray | float, width: int, height: int
) -> tuple[np.ndarray, np.ndarray]:
    """(row, col) integer arrays of the cells containing world points (x, y), clipped to the grid."""
    sx, sy = cell_size(width, height)
    col = np.clip(np.floor((np.asarray(x) - MAZE_X_RANGE[0]) / sx).astype(np.int64), 0, width - 1)
    row = np.clip(np.floor((np.asarray(y) - MAZE_Y_RANGE[0]) / sy).astype(np.int64), 0, height - 1)
    return row, col


def _bfs_parents(grid: np.ndarray, start: Cell, goal: Cell | None = None) -> dict[Cell, Cell | None]:
    """Breadth-first search over free cells (grid == 0); stops early once ``goal`` is found."""
    h, w = grid.shape
    parent: dict[Cell, Cell | None] = {start: None}
    todo = deque([start])
    while todo:
        cur = todo.popleft()
        if cur == goal:
            break
        r, c = cur
        for n in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
            if 0 <= n[0] < h and 0 <= n[1] < w and not grid[n] and n not in parent:
                parent[n] = cur
                todo.append(n)
    return parent


def grid_path(grid: np.ndarray, start: Cell, goal: Cell) -> list[Cell]:
    """A shortest 4-connected path of free cells from start to goal, both included."""
    parent = _bfs_parents(grid, start, goal)
    if goal not in parent:
        raise ValueError(f"no path from {start} to {goal}")
    path = [goal]
    while (prev := parent[path[-1]]) is not None:
        path.append(prev)
    return path[::-1]


LAYOUT_FORMAT = (
    '{"width": 11, "height": 11, "wall_col": 5, "wall_row": 5, '
    '"gates": [[2, 5], [8, 5], [5, 2], [5, 8]]} (gates as [row, col], one in each wall segment)'
)


@dataclass(frozen=True)
class MazeLayout:
    """One maze: a vertical wall at column ``wall_col``, a horizontal one at ``wall_row``,
    and four gates (row, col), one in each of the four wall segments."""

    width: int
    height: int
    wall_col: int
    wall_row: int
    gates: tuple[tuple[int, int], ...]

    def __post_init__(self) -> None:
        if not (2 <= self.wall_col <= self.width - 3 and 2 <= self.wall_row <= self.height - 3):
            raise ValueError(
                f"walls must lie at interior col 2..{self.width - 3} and row 2..{self.height - 3}, "
                f"got col {self.wall_col}, row {self.wall_row}"
            )
        if len(self.gates) != 4:
            raise ValueError(f"a four-room maze has exactly 4 gates, got {len(self.gates)}")
        segments = {self._segment(r, c) for r, c in self.gates}
        if None in segments or len(segments) != 4:
            raise ValueError(f"gates {self.gates} must be one in each of the four wall segments")

    def _segment(self, row: int, col: int) -> str | None:
        """Which wall segment a gate cell belongs to, excluding the crossing and the border."""
        if col == self.wall_col and row != self.wall_row and 1 <= row <= self.height - 2:
            return "lower" if row < self.wall_row else "upper"
        if row == self.wall_row and col != self.wall_col and 1 <= col <= self.width - 2:
            return "left" if col < self.wall_col else "right"
        return None

    @classmethod
    def random(
        cls, rng: np.random.Generator, width: int = MAZE_CELLS, height: int = MAZE_CELLS
    ) -> MazeLayout:
        """Walls at random interior lines, a gate drawn inside each segment (never at the border)."""
        wall_col = int(rng.integers(2, width - 2))
        wall_row = int(rng.integers(2, height - 2))
        gates = (
            (int(rng.integers(1, wall_row)), wall_col),
            (int(rng.integers(wall_row + 1, height - 1)), wall_col),
            (wall_row, int(rng.integers(1, wall_col))),
            (wall_row, int(rng.integers(wall_col + 1, width - 1))),
        )
        return cls(width, height, wall_col, wall_row, gates)

    @property
    def grid(self) -> np.ndarray:
        """(height, width) uint8 array, 1 where a wall block stands."""
        g = np.zeros((self.height, self.width), dtype=np.uint8)
        g[:, self.wall_col] = 1
        g[self.wall_row, :] = 1
        for r, c in self.gates:
            g[r, c] = 0
        return g

    @property
    def cell_size(self) -> tuple[float, float]:
        return cell_size(self.width, self.height)

    def cell_center(self, row: int, col: int) -> np.ndarray:
        return cell_center(row, col, self.width, self.height)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The (row, col) that contains world point (x, y), clipped to the grid."""
        row, col = cell_of(x, y, self.width, self.height)
        return int(row), int(col)

    def is_wall(self, row: int, col: int) -> bool:
        return bool(self.grid[row, col])

    def is_gate(self, row: int, col: int) -> bool:
        return (row, col) in self.gates

    def room_of(self, row: int, col: int) -> str | None:
        """Room name of a free cell, None on wall and gate cells (they belong to no room)."""
        if row == self.wall_row or col == self.wall_col:
            return None
        vert = "top" if row > self.wall_row else "bottom"
        horiz = "right" if col > self.wall_col else "left"
        return f"{vert}_{horiz}"

    def room_cells(self, room: str) -> list[tuple[int, int]]:
        if room not in ROOMS:
            raise ValueError(f"unknown room {room!r}; rooms are {', '.join(ROOMS)}")
        return [(r, c) for r in range(self.height) for c in range(self.width) if self.room_of(r, c) == room]

    def free_cells(self) -> list[tuple[int, int]]:
        g = self.grid
        return [(r, c) for r in range(self.height) for c in range(self.width) if not g[r, c]]

    def reachable_from(self, start: tuple[int, int]) -> set[tuple[int, int]]:
        """Free cells reachable from ``start`` by 4-connected moves."""
        return set(_bfs_parents(self.grid, start))

    def shortest_path(self, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]]:
        """Cells from start to goal (both included) along a shortest 4-connected path."""
        return grid_path(self.grid, start, goal)

    def to_dict(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "wall_col": self.wall_col,
            "wall_row": self.wall_row,
            "gates": [list(g) for g in self.gates],
        }

    @classmethod
    def from_dict(cls, d: dict) -> MazeLayout:
        """The inverse of ``to_dict``; a missing or malformed field is a ValueError that shows the format."""
        fields = ("width", "height", "wall_col", "wall_row", "gates")
        if not isinstance(d, dict):
            raise ValueError(f"a maze layout is a JSON object ({LAYOUT_FORMAT}), got {type(d).__name__}")
        missing = [f for f in fields if f not in d]
        if missing:
            raise ValueError(f"maze layout lacks {', '.join(missing)}; the format is {LAYOUT_FORMAT}")
        try:
            gates = tuple((int(r), int(c)) for r, c in d["gates"])
            return cls(int(d["width"]), int(d["height"]), int(d["wall_col"]), int(d["wall_row"]), gates)
        except (TypeError, ValueError) as e:
            raise ValueError(f"maze layout: {e}; the format is {LAYOUT_FORMAT}") from None
