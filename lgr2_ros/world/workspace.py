"""The Fetch world frame shared by the maze, pick_place and bin tasks.

Every number here is in metres in the world frame of gymnasium-robotics' Fetch tasks,
so policies, language parameters and a real arm calibrated to that frame agree.

``WORK_Z`` (0.42) is what the paper calls "table height": the centre of a block that
rests on the table top, and the height at which the closed gripper travels in the
maze. The table surface itself is ``TABLE_TOP_Z`` (0.40), as in Fetch.
"""

from __future__ import annotations

import numpy as np

TABLE_TOP_Z = 0.40
BLOCK_HALF = 0.02
WORK_Z = TABLE_TOP_Z + BLOCK_HALF
MAX_Z = 0.66

TABLE_CENTER = np.array([1.30, 0.75])
TABLE_HALF = np.array([0.25, 0.35])
X_RANGE = (1.05, 1.55)
Y_RANGE = (0.40, 1.10)

# Maze grid: 11 x 11 cells over the authors' region of the table.
MAZE_X_RANGE = (1.05, 1.55)
MAZE_Y_RANGE = (0.48, 1.02)
MAZE_CELLS = 11

ACTION_SCALE = 0.05
CONTROL_DT = 0.04
N_SUBSTEPS = 20

# The higher level maps tanh outputs with this offset and scale (the authors' values).
SUBGOAL_OFFSET = np.array([1.30, 0.75, 0.555])
SUBGOAL_SCALE = np.array([0.25, 0.27, 0.145])

WORKSPACE_LOW = np.array([X_RANGE[0], Y_RANGE[0], WORK_Z])
WORKSPACE_HIGH = np.array([X_RANGE[1], Y_RANGE[1], MAX_Z])


def in_workspace(p: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """True where a point (..., 3) lies inside the reachable box above the table."""
    p = np.asarray(p, dtype=float)
    return np.all((p >= WORKSPACE_LOW - tol) & (p <= WORKSPACE_HIGH + tol), axis=-1)


# Bin: an open box on the table; a block resting on its floor has its centre at BIN_GOAL_Z.
BIN_INNER_HALF = 0.05
BIN_WALL = 0.005
BIN_WALL_HEIGHT = 0.05
BIN_FLOOR_TOP_Z = TABLE_TOP_Z + 0.005
BIN_GOAL_Z = BIN_FLOOR_TOP_Z + BLOCK_HALF
# The bin centre keeps its walls inside the table.
BIN_X_RANGE = (X_RANGE[0] + BIN_INNER_HALF + BIN_WALL, X_RANGE[1] - BIN_INNER_HALF - BIN_WALL)
BIN_Y_RANGE = (Y_RANGE[0] + BIN_INNER_HALF + BIN_WALL, Y_RANGE[1] - BIN_INNER_HALF - BIN_WALL)
