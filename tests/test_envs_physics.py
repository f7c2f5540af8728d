"""Physics of the Fetch-frame tasks: contact, gravity, the offset action, maze walls."""

from __future__ import annotations

import numpy as np
import pytest

from lgr2_ros.envs.maze import MazeEnv
from lgr2_ros.envs.pick_place import PickPlaceEnv
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import MazeLayout

OPEN, CLOSED = 1.0, -1.0


@pytest.fixture(scope="module")
def pick() -> PickPlaceEnv:
    env = PickPlaceEnv(width=64, height=48)
    yield env
    env.close()


def _grasp_and_lift(env: PickPlaceEnv, block_xy: tuple[float, float], lift_to: float) -> None:
    """Descend on the block with open fingers, close, lift (driven by offsets, not teleports)."""
    env.reset(seed=0, options={"block": block_xy})
    target = np.array([*block_xy, ws.WORK_Z])
    for _ in range(12):
        env.step([*np.clip((target - env.grip_pos) / ws.ACTION_SCALE, -1, 1), OPEN])
    for _ in range(4):
        env.step([0, 0, 0, CLOSED])
    for _ in range(10):
        env.step([0, 0, np.clip((lift_to - env.grip_pos[2]) / ws.ACTION_SCALE, -1, 1), CLOSED])


def test_block_rests_on_the_table(pick: PickPlaceEnv) -> None:
    pick.reset(seed=3)
    start = pick.block_pos
    for _ in range(25):
        pick.step([0, 0, 0, OPEN])
    end = pick.block_pos
    assert end[2] == pytest.approx(ws.WORK_Z, abs=2e-3)
    assert np.linalg.norm(end - start) < 2e-3


def test_grasped_block_is_carried_and_falls_when_released(pick: PickPlaceEnv) -> None:
    _grasp_and_lift(pick, (1.30, 0.70), 0.58)
    assert pick.block_pos[2] > 0.54, "friction grasp should lift the block"
    assert np.linalg.norm(pick.block_pos - pick.grip_pos) < 0.03
    for _ in range(3):
        pick.step([0, 0, 0, OPEN])
    assert pick.block_pos[2] < 0.50, "an opened gripper must drop the block"
    for _ in range(20):
        pick.step([0, 0, 0, OPEN])
    assert pick.block_pos[2] == pytest.approx(ws.WORK_Z, abs=5e-3)


def test_block_cannot_be_lifted_without_closing(pick: PickPlaceEnv) -> None:
    pick.reset(seed=0, options={"block": (1.30, 0.70)})
    for _ in range(12):
        pick.step(
            [*np.clip((np.array([1.30, 0.70, ws.WORK_Z]) - pick.grip_pos) / ws.ACTION_SCALE, -1, 1), OPEN]
        )
    for _ in range(6):
        pick.step([0, 0, 1, OPEN])
    assert pick.block_pos[2] == pytest.approx(ws.WORK_Z, abs=3e-3)


@pytest.mark.parametrize(
    "direction", [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0.5, -0.5, 0.3)]
)
def test_offset_command_moves_the_gripper_by_scale_times_action(pick: PickPlaceEnv, direction) -> None:
    pick.reset(seed=1)
    for _ in range(3):
        pick.step([0, 0, 0, OPEN])
    before = pick.grip_pos
    pick.step([*direction, OPEN])
    moved = pick.grip_pos - before
    expected = ws.ACTION_SCALE * np.asarray(direction)
    # One control step (0.04 s) reaches >= 90% of the commanded offset, with no drift off-axis.
    assert np.linalg.norm(moved - expected) < 0.1 * ws.ACTION_SCALE
    assert np.dot(moved, expected) > 0.9 * np.dot(expected, expected)


def test_gripper_target_is_clipped_to_the_workspace(pick: PickPlaceEnv) -> None:
    pick.reset(seed=0)
    for _ in range(30):
        pick.step([1, 1, 1, OPEN])
    p = pick.grip_pos
    assert np.all(p <= ws.WORKSPACE_HIGH + 2e-3)
    assert p[2] == pytest.approx(ws.MAX_Z, abs=2e-3)


def test_out_of_range_actions_are_clipped(pick: PickPlaceEnv) -> None:
    pick.reset(seed=5)
    pick.step([5.0, 0, 0, 9.0])
    a = pick.grip_pos
    pick.reset(seed=5)
    pick.step([1.0, 0, 0, 1.0])
    assert np.allclose(a, pick.grip_pos)


@pytest.mark.parametrize("bad", [[np.nan, 0, 0, 0], [0, np.inf, 0, 0], [0, 0, 0]])
def test_nan_inf_or_misshaped_actions_raise(pick: PickPlaceEnv, bad) -> None:
    pick.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        pick.step(bad)


CROSS = MazeLayout(11, 11, wall_col=5, wall_row=5, gates=((2, 5), (8, 5), (5, 2), (5, 8)))
# The left face of the vertical wall; the fingers reach 1 cm either side of the grip point in x.
WALL_LEFT_FACE = CROSS.cell_center(3, 5)[0] - 0.5 * CROSS.cell_size[0]


@pytest.fixture
def maze() -> MazeEnv:
    """Start left of the vertical wall, in a row without a gate."""
    env = MazeEnv(width=64, height=48)
    env.reset(seed=0, options={"layout": CROSS, "start": (3, 4)})
    yield env
    env.close()


def test_gripper_cannot_pass_through_a_maze_wall(maze: MazeEnv) -> None:
    for _ in range(40):
        maze.step([1, 0, 0, CLOSED])
        # A few millimetres of soft-contact penetration under the full 50 N push at most.
        assert maze.grip_pos[0] + 0.010 < WALL_LEFT_FACE + 0.005
    assert CROSS.cell_of(*maze.grip_pos[:2]) == (3, 4)
    # Through the gate in row 2 the same push gets across.
    maze.reset(seed=0, options={"layout": CROSS, "start": (2, 4)})
    for _ in range(10):
        maze.step([1, 0, 0, CLOSED])
    assert CROSS.cell_of(*maze.grip_pos[:2])[1] > 5


def test_maze_walls_are_frictionless_guides(maze: MazeEnv) -> None:
    """Pressed into a wall at an angle the gripper slides along it (with the fingers' own
    friction it jams: under 2 mm of travel), still without passing through."""
    for _ in range(6):
        maze.step([1, 0, 0, CLOSED])
    y_at_wall = maze.grip_pos[1]
    for _ in range(4):
        maze.step([1, 0.3, 0, CLOSED])
        assert maze.grip_pos[0] + 0.010 < WALL_LEFT_FACE + 0.005
    assert maze.grip_pos[1] - y_at_wall > 0.02
    assert CROSS.cell_of(*maze.grip_pos[:2])[1] == 4


def test_maze_gripper_stays_at_table_height() -> None:
    env = MazeEnv(width=64, height=48)
    env.reset(seed=2)
    for _ in range(20):
        env.step([0.3, -0.2, 1.0, 1.0])
        assert env.grip_pos[2] == pytest.approx(ws.WORK_Z, abs=2e-3)
        assert np.all(env.finger_opening < 1e-3)
    env.close()
