"""Distances through a four-room maze, read from the wall grid in the observation, vectorised.

r_phi may measure how far a point still is from the goal *along the maze* (through its
gates) instead of in a straight line, and may ask that a subgoal lie in a clear straight
line of the gripper. Both need the layout of the episode a sample came from; the maze
observation carries it (the flattened wall grid after the gripper xyz), so a batch of
rows from different episodes is scored in one pass of numpy, with no per-sample Python
and no cache.

Geometry (``maze_layout``): one full vertical wall at column ``wall_col`` and one full
horizontal wall at row ``wall_row``, each cut by one gate on either side of the crossing.
The four rooms are convex rectangles and every gate lies on the border of the two rooms it
joins, so a shortest route is a polyline through gate centres: straight within one room,
else the shorter way round the cycle of rooms BL -> BR -> TR -> TL -> BL (gate e_i joins
room i and room i+1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgr2_ros.world.maze_layout import cell_center, cell_of, cell_size

GRID_START = 3  # the wall grid follows the gripper xyz in the maze observation
_LOS_SAMPLES = 48  # points tested on a segment: 2 cm apart over the grid's 0.74 m diagonal


def grid_side(width: int) -> int:
    """The wall grid's side in a maze observation of ``width`` numbers (gripper xyz + side**2 cells)."""
    cells = width - GRID_START
    side = round(float(np.sqrt(max(cells, 0))))
    if side < 5 or side * side != cells:
        raise ValueError(f"a maze observation is gripper xyz + a square wall grid; got {width} numbers")
    return side


@dataclass(frozen=True)
class Mazes:
    """N layouts as arrays: ``grid`` (N, H, W) walls, wall centre lines, gate centres (N, 4, 2)."""

    grid: np.ndarray
    wall_x: np.ndarray  # (N,) x of the vertical wall's centre line
    wall_y: np.ndarray  # (N,) y of the horizontal wall's centre line
    gates: np.ndarray  # (N, 4, 2) xy of gates e0 (BL-BR), e1 (BR-TR), e2 (TR-TL), e3 (TL-BL)

    @property
    def cell_size(self) -> tuple[float, float]:
        h, w = self.grid.shape[1:]
        return cell_size(w, h)

    @classmethod
    def from_obs(cls, obs: np.ndarray) -> Mazes:
        """Layouts from maze observations (..., 3 + H*W), square grids; leading axes flattened."""
        obs = np.asarray(obs)
        side = grid_side(obs.shape[-1])
        return cls.from_grids(obs.reshape(-1, obs.shape[-1])[:, GRID_START:].reshape(-1, side, side))

    @classmethod
    def from_grids(cls, grids: np.ndarray) -> Mazes:
        """Layouts from (N, H, W) wall grids: the wall line is the column (row) with most wall cells."""
        grid = np.asarray(grids) > 0.5
        n, h, w = grid.shape
        rows, cols = np.arange(h), np.arange(w)
        wall_col = grid.sum(axis=1).argmax(axis=1)  # (N,)
        wall_row = grid.sum(axis=2).argmax(axis=1)
        idx = np.arange(n)
        col_free = ~grid[idx, :, wall_col]  # (N, H): free cells down the vertical wall
        row_free = ~grid[idx, wall_row, :]  # (N, W)
        below, left = rows[None] < wall_row[:, None], cols[None] < wall_col[:, None]
        lower = np.argmax(col_free & below, axis=1)
        upper = np.argmax(col_free & ~below & (rows[None] != wall_row[:, None]), axis=1)
        lgate = np.argmax(row_free & left, axis=1)
        rgate = np.argmax(row_free & ~left & (cols[None] != wall_col[:, None]), axis=1)
        # The gates in cycle order, then the crossing of the two wall lines, in one conversion.
        centres = cell_center(
            np.stack([lower, wall_row, upper, wall_row, wall_row], axis=1),
            np.stack([wall_col, rgate, wall_col, lgate, wall_col], axis=1),
            w,
            h,
        )
        return cls(grid=grid, wall_x=centres[:, 4, 0], wall_y=centres[:, 4, 1], gates=centres[:, :4])

    def four_room(self) -> np.ndarray:
        """(N,) bool: the grid is exactly the two wall lines and four gates read from it. The
        reading takes the fullest column and row, so any grid yields numbers; this tells a layout
        of the generator's form from an empty, corrupt or differently built grid."""
        n, h, w = self.grid.shape
        rows, cols = cell_of(self.wall_x, self.wall_y, w, h)
        expected = np.zeros_like(self.grid)
        idx = np.arange(n)
        expected[idx, :, cols] = True
        expected[idx, rows, :] = True
        gate_rows, gate_cols = cell_of(self.gates[..., 0], self.gates[..., 1], w, h)
        expected[idx[:, None], gate_rows, gate_cols] = False
        return (expected == self.grid).all(axis=(1, 2))

    def room(self, p: np.ndarray) -> np.ndarray:
        """(N,) room index on the cycle: 0 BL, 1 BR, 2 TR, 3 TL (a gate point: the side it leans to)."""
        right, top = p[:, 0] > self.wall_x, p[:, 1] > self.wall_y
        return np.where(top, np.where(right, 2, 3), np.where(right, 1, 0))

    def route_distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(N,) length of the shortest route from a to b (N, >=2; xy used) through the gates."""
        a, b = np.asarray(a, np.float64)[:, :2], np.asarray(b, np.float64)[:, :2]
        i, j, forward, backward = self._routes(a, b)
        return np.where(i == j, np.linalg.norm(a - b, axis=-1), np.minimum(forward, backward))

    def first_gate(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(N, 2) xy of the first gate on the shortest route from a to b, or b in a's own room:
        where a straight move from a should head to make progress along the maze."""
        a, b = np.asarray(a, np.float64)[:, :2], np.asarray(b, np.float64)[:, :2]
        i, j, forward, backward = self._routes(a, b)
        n = np.arange(a.shape[0])
        gate = np.where((forward <= backward)[:, None], self.gates[n, i], self.gates[n, (i - 1) % 4])
        return np.where((i == j)[:, None], b, gate)

    def _routes(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(room of a, room of b, forward length, backward length) round the cycle of rooms, xy inputs."""
        i, j = self.room(a), self.room(b)
        g = self.gates
        n = np.arange(a.shape[0])
        hop = np.linalg.norm(g - np.roll(g, -1, axis=1), axis=-1)  # (N, 4): e_m -> e_{m+1}
        chain = np.concatenate([np.zeros((a.shape[0], 1)), np.cumsum(np.tile(hop, 2), axis=1)], axis=1)

        def via(first: np.ndarray, last: np.ndarray, start: np.ndarray, count: np.ndarray) -> np.ndarray:
            """a -> gate ``first`` -> ... -> gate ``last`` -> b over the hops hop[start .. start+count)."""
            between = chain[n, start + count] - chain[n, start]
            return (
                np.linalg.norm(a - g[n, first], axis=-1) + between + np.linalg.norm(g[n, last] - b, axis=-1)
            )

        nf, nb = (j - i) % 4, (i - j) % 4
        forward = via(i, (i + nf - 1) % 4, i, np.maximum(nf - 1, 0))
        backward = via((i - 1) % 4, (i - nb) % 4, (i - nb) % 4, np.maximum(nb - 1, 0))
        return i, j, forward, backward

    def _blocked(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """xy of a and b (N, 2) and, for ``_LOS_SAMPLES`` points from a to b, whether each is in a wall."""
        a, b = np.asarray(a, np.float64)[:, :2], np.asarray(b, np.float64)[:, :2]
        t = np.linspace(0.0, 1.0, _LOS_SAMPLES)[None, :, None]
        pts = a[:, None] + t * (b - a)[:, None]  # (N, S, 2)
        h, w = self.grid.shape[1:]
        row, col = cell_of(pts[..., 0], pts[..., 1], w, h)
        return a, b, self.grid[np.arange(a.shape[0])[:, None], row, col]

    def line_of_sight(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(N,) bool: the straight segment a -> b (xy) crosses no wall cell, its end points included."""
        return ~self._blocked(a, b)[2].any(axis=1)

    def visible_point(self, a: np.ndarray, b: np.ndarray, margin: float) -> np.ndarray:
        """(N, 2) xy: b where a sees it, else the segment's last free point before its first wall,
        pulled ``margin`` back towards a (never past a): how far a straight move towards b gets."""
        a, b, blocked = self._blocked(a, b)
        hit = blocked.any(axis=1)
        first = np.argmax(blocked, axis=1)  # index of the first sample in a wall
        t = np.where(hit, np.maximum(first - 1, 0) / (_LOS_SAMPLES - 1), 1.0)
        length = np.linalg.norm(b - a, axis=-1)
        t = np.where(hit, np.maximum(t - margin / np.maximum(length, 1e-12), 0.0), t)
        return a + t[:, None] * (b - a)
