"""Maze route distances and line of sight, checked against a grid search on random layouts."""

from __future__ import annotations

import heapq

import numpy as np
import pytest

from lgr2_ros.world.maze_layout import MazeLayout
from lgr2_ros.world.maze_route import Mazes


def _grid_geodesic(layout: MazeLayout, start: tuple[int, int]) -> np.ndarray:
    """Dijkstra over free cells, 8-connected, metric step lengths (a diagonal step may pass a wall
    corner, as a straight line into a gate centre does)."""
    grid = layout.grid
    sx, sy = layout.cell_size
    h, w = grid.shape
    dist = np.full((h, w), np.inf)
    dist[start] = 0.0
    todo = [(0.0, start)]
    while todo:
        d, (r, c) = heapq.heappop(todo)
        if d > dist[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                nr, nc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= nr < h and 0 <= nc < w) or grid[nr, nc]:
                    continue
                nd = d + float(np.hypot(dr * sy, dc * sx))
                if nd < dist[nr, nc]:
                    dist[nr, nc] = nd
                    heapq.heappush(todo, (nd, (nr, nc)))
    return dist


def _obs(layout: MazeLayout, n: int) -> np.ndarray:
    return np.tile(np.concatenate([np.zeros(3), layout.grid.reshape(-1)]), (n, 1))


def test_layout_is_read_back_from_the_observation() -> None:
    rng = np.random.default_rng(0)
    layouts = [MazeLayout.random(rng) for _ in range(30)]
    mazes = Mazes.from_obs(np.stack([_obs(lay, 1)[0] for lay in layouts]))
    for i, lay in enumerate(layouts):
        cycle = (lay.gates[0], lay.gates[3], lay.gates[1], lay.gates[2])  # BL-BR, BR-TR, TR-TL, TL-BL
        expected = np.array([lay.cell_center(*g) for g in cycle])
        np.testing.assert_allclose(mazes.gates[i], expected)
        assert mazes.wall_x[i] == pytest.approx(lay.cell_center(0, lay.wall_col)[0])
        assert mazes.wall_y[i] == pytest.approx(lay.cell_center(lay.wall_row, 0)[1])


def test_route_distance_matches_a_grid_search_through_the_gates() -> None:
    """Cell centre to cell centre: never longer than the 8-connected grid path (which passes the
    same gate centres), at most its diagonal distortion shorter, never below the straight line."""
    rng = np.random.default_rng(1)
    for _ in range(12):
        lay = MazeLayout.random(rng)
        free = lay.free_cells()
        start = free[rng.integers(len(free))]
        geo = _grid_geodesic(lay, start)
        a = np.tile(lay.cell_center(*start), (len(free), 1))
        b = np.array([lay.cell_center(*c) for c in free])
        route = Mazes.from_obs(_obs(lay, len(free))).route_distance(a, b)
        grid = np.array([geo[c] for c in free])
        assert np.all(route <= grid + 1e-9)
        assert np.all(route >= grid / 1.12)
        assert np.all(route >= np.linalg.norm(a - b, axis=1) - 1e-12)


def test_route_is_straight_within_a_room_and_through_one_gate_next_door() -> None:
    lay = MazeLayout(11, 11, wall_col=5, wall_row=5, gates=((2, 5), (8, 5), (5, 2), (5, 8)))
    m = Mazes.from_obs(_obs(lay, 2))
    a = np.array([lay.cell_center(1, 1), lay.cell_center(1, 1)])
    b = np.array([lay.cell_center(3, 3), lay.cell_center(1, 9)])
    gate = lay.cell_center(2, 5)
    expected = [np.linalg.norm(a[0] - b[0]), np.linalg.norm(a[1] - gate) + np.linalg.norm(gate - b[1])]
    np.testing.assert_allclose(m.route_distance(a, b), expected)


def test_first_gate_heads_along_the_shorter_way_round() -> None:
    lay = MazeLayout(11, 11, wall_col=5, wall_row=5, gates=((2, 5), (8, 5), (5, 2), (5, 8)))
    m = Mazes.from_obs(_obs(lay, 4))
    a = np.tile(lay.cell_center(1, 1), (4, 1))
    b = np.array([lay.cell_center(3, 3), lay.cell_center(1, 9), lay.cell_center(9, 1), lay.cell_center(7, 9)])
    # own room: b; next door one way: gate (2, 5); the other way: gate (5, 2); two rooms round, the
    # forward way through (2, 5) is the shorter for a goal low in the far room
    expected = [b[0], lay.cell_center(2, 5), lay.cell_center(5, 2), lay.cell_center(2, 5)]
    np.testing.assert_allclose(m.first_gate(a, b), expected)
    via, corner = m.first_gate(a, b)[3], lay.cell_center(5, 8)  # the far room's goal: via two gates
    detour = np.linalg.norm(a[3] - via) + np.linalg.norm(via - corner) + np.linalg.norm(corner - b[3])
    assert m.route_distance(a, b)[3] == pytest.approx(detour)


def test_line_of_sight_is_cut_by_walls_and_passes_gates() -> None:
    lay = MazeLayout(11, 11, wall_col=5, wall_row=5, gates=((2, 5), (8, 5), (5, 2), (5, 8)))
    m = Mazes.from_obs(_obs(lay, 4))
    a = np.array([lay.cell_center(2, 3), lay.cell_center(1, 1), lay.cell_center(1, 1), lay.cell_center(2, 3)])
    b = np.array([lay.cell_center(2, 7), lay.cell_center(1, 9), lay.cell_center(3, 3), lay.cell_center(5, 5)])
    np.testing.assert_array_equal(m.line_of_sight(a, b), [True, False, True, False])


def test_visible_point_stops_short_of_the_first_wall() -> None:
    lay = MazeLayout(11, 11, wall_col=5, wall_row=5, gates=((2, 5), (8, 5), (5, 2), (5, 8)))
    m = Mazes.from_obs(_obs(lay, 3))
    a = np.array([lay.cell_center(1, 1), lay.cell_center(1, 1), lay.cell_center(2, 3)])
    b = np.array([lay.cell_center(3, 3), lay.cell_center(1, 9), lay.cell_center(2, 7)])
    p = m.visible_point(a, b, margin=0.02)
    np.testing.assert_allclose(p[[0, 2]], b[[0, 2]])  # in sight (the last through a gate): b itself
    assert m.line_of_sight(a[1:2], p[1:2])[0]  # stopped at the vertical wall, before cell (1, 5)
    wall_edge = lay.cell_center(1, 5)[0] - 0.5 * lay.cell_size[0]
    assert wall_edge - 0.02 - 0.02 <= p[1, 0] <= wall_edge - 0.02 + 1e-9  # margin, 2 cm sampling
    np.testing.assert_allclose(p[1, 1], a[1, 1])  # on the segment
    # a start next to the wall: the margin never pulls the point behind the start
    start = np.array([[wall_edge - 0.005, a[1, 1]]])
    np.testing.assert_allclose(m.visible_point(start, b[1:2], margin=0.02), start)


def test_a_non_maze_observation_is_refused() -> None:
    with pytest.raises(ValueError, match="square wall grid"):
        Mazes.from_obs(np.zeros((2, 20)))
