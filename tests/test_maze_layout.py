"""The four-room maze generator: invariants over 1000 seeds, and the task built on it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from lgr2_ros.envs.maze import MazeEnv
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import ROOMS, MazeLayout, cell_center, cell_of, subgoal_box


def test_generator_invariants_over_1000_seeds() -> None:
    for seed in range(1000):
        layout = MazeLayout.random(np.random.default_rng(seed))
        g = layout.grid
        w, h = layout.width, layout.height
        # one full vertical and one full horizontal wall line, minus exactly the 4 gates
        assert g.sum() == w + h - 1 - 4
        assert 2 <= layout.wall_col <= w - 3 and 2 <= layout.wall_row <= h - 3
        rows = sorted(r for r, c in layout.gates if c == layout.wall_col)
        cols = sorted(c for r, c in layout.gates if r == layout.wall_row)
        assert len(rows) == 2 and rows[0] < layout.wall_row < rows[1]
        assert len(cols) == 2 and cols[0] < layout.wall_col < cols[1]
        assert all(0 < x < w - 1 for x in rows + cols), "gates never sit on the border cells"
        free = layout.free_cells()
        assert layout.reachable_from(free[0]) == set(free), f"seed {seed}: rooms not connected"
        for room in ROOMS:
            assert layout.room_cells(room), f"seed {seed}: room {room} is empty"


def test_env_goal_is_never_on_a_wall_gate_or_the_start_over_1000_seeds() -> None:
    env = MazeEnv(width=32, height=24)
    for seed in range(1000):
        obs, _ = env.reset(seed=seed)
        layout = env.layout
        goal_cell = layout.cell_of(*obs["desired_goal"][:2])
        assert not layout.is_wall(*goal_cell)
        assert not layout.is_gate(*goal_cell)
        assert goal_cell != env.start_cell
        assert layout.cell_of(*obs["achieved_goal"][:2]) == env.start_cell
        assert np.array_equal(obs["observation"][3:], layout.grid.reshape(-1))
    env.close()


def test_walls_follow_the_layout_on_every_reset() -> None:
    env = MazeEnv(width=32, height=24)
    for seed in (0, 1):
        env.reset(seed=seed)
        on = env.model.geom_contype[env._wall_geoms].astype(bool)
        assert np.array_equal(on, env.layout.grid.reshape(-1).astype(bool))
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"wall_col": 1, "wall_row": 5, "gates": ((2, 1), (8, 1), (5, 0), (5, 8))}, "interior"),
        ({"wall_col": 5, "wall_row": 5, "gates": ((2, 5), (8, 5), (5, 2))}, "exactly 4 gates"),
        ({"wall_col": 5, "wall_row": 5, "gates": ((2, 5), (3, 5), (5, 2), (5, 8))}, "one in each"),
        ({"wall_col": 5, "wall_row": 5, "gates": ((0, 5), (8, 5), (5, 2), (5, 8))}, "one in each"),
    ],
)
def test_invalid_layouts_are_rejected(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        MazeLayout(11, 11, **kwargs)


def test_layout_round_trips_through_a_dict_and_fixes_the_maze() -> None:
    layout = MazeLayout.random(np.random.default_rng(7))
    assert MazeLayout.from_dict(layout.to_dict()) == layout
    env = MazeEnv(width=32, height=24)
    env.reset(seed=99, options={"layout": layout.to_dict()})
    assert env.layout == layout
    with pytest.raises(ValueError, match="inside a maze wall"):
        x, y = layout.cell_center(layout.wall_row, layout.wall_col)
        env.reset(seed=0, options={"layout": layout, "goal": [x, y, 0.42]})
    env.close()


def test_shortest_path_avoids_walls() -> None:
    layout = MazeLayout(11, 11, wall_col=5, wall_row=5, gates=((2, 5), (8, 5), (5, 2), (5, 8)))
    path = layout.shortest_path((0, 0), (10, 10))
    assert path[0] == (0, 0) and path[-1] == (10, 10)
    assert all(not layout.is_wall(*c) for c in path)
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in itertools.pairwise(path))


@pytest.mark.parametrize(("width", "height"), [(11, 11), (7, 9)])
def test_cell_geometry_round_trips_and_tiles_the_maze(width: int, height: int) -> None:
    rows, cols = np.indices((height, width))
    centres = cell_center(rows, cols, width, height)
    back_rows, back_cols = cell_of(centres[..., 0], centres[..., 1], width, height)
    np.testing.assert_array_equal(back_rows, rows)
    np.testing.assert_array_equal(back_cols, cols)
    # the outer edges of the grid are the maze's area; points beyond it clip to the border cells
    sx = (ws.MAZE_X_RANGE[1] - ws.MAZE_X_RANGE[0]) / width
    np.testing.assert_allclose(centres[0, 0, 0] - sx / 2, ws.MAZE_X_RANGE[0])
    np.testing.assert_allclose(centres[0, -1, 0] + sx / 2, ws.MAZE_X_RANGE[1])
    assert cell_of(ws.MAZE_X_RANGE[1] + 1.0, ws.MAZE_Y_RANGE[0] - 1.0, width, height) == (0, width - 1)
    low, high = subgoal_box(width, height)
    np.testing.assert_allclose(low[:2], centres[0, 0])
    np.testing.assert_allclose(high[:2], centres[-1, -1])
    assert low[2] == high[2] == ws.WORK_Z


def test_layout_and_env_use_the_same_cells() -> None:
    env = MazeEnv()
    env.reset(seed=4)
    layout = env.layout
    for r, c in [(0, 0), (3, 7), (10, 10)]:
        x, y = layout.cell_center(r, c)
        assert layout.cell_of(x, y) == (r, c)
    np.testing.assert_allclose(env.subgoal_low, subgoal_box(layout.width, layout.height)[0])
