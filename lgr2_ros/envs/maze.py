"""maze: the closed gripper slides at table height through a random four-room maze.

Every grid cell owns a wall box built once into the model at its place on the table; a
reset switches on the boxes of the new layout (collision on, visible) and off the others
(no collision, in a geom group the renderer hides), so walls are real contact geometry
on every episode without recompiling the model. The boxes never move: MuJoCo's
mid-phase bounding volumes are computed at compile time from where they stand.
The walls are frictionless guides (their contacts have priority and one dimension): the
fingers' friction of 1.5, there for grasping in the other tasks, otherwise jams the gripper
on a gate's corner whenever it arrives a few millimetres off the gate's centre line (a
lower level sent to the gate crossed it in 10 of 62 cross-room episodes with that friction,
52 of 62 without; the scripted expert, which centres itself, crosses either way).
Observation: gripper xyz + the flattened wall grid.
"""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np

from lgr2_ros.envs.fetch_frame import ASSETS, FetchFrameEnv
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import MazeLayout, cell_center, cell_size, subgoal_box
from lgr2_ros.world.tasks import TASKS

WALL_HEIGHT = 0.035  # below the palm (z >= 0.442 at table height), above the fingertips
_HIDDEN_GROUP = 5  # not among the geom groups (0-2) a default scene renders


class MazeEnv(FetchFrameEnv):
    task_name: ClassVar[str] = "maze"
    obs_layout: ClassVar[dict[str, list[int]]] = {"gripper_pos": [0, 3], "wall_grid_row_major": [3, 124]}
    goal_layout: ClassVar[str] = "gripper position xyz (m, world; z is the table's working height)"
    xml_file: ClassVar[str] = "maze.xml"
    distance_threshold: ClassVar[float] = TASKS["maze"].tolerance
    accepts_start_state: ClassVar[bool] = False

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        grid_width: int = ws.MAZE_CELLS,
        grid_height: int = ws.MAZE_CELLS,
    ) -> None:
        self.grid_width = grid_width
        self.grid_height = grid_height
        self.layout: MazeLayout | None = None
        super().__init__(render_mode, width, height)
        # The gripper's fingers (about 2.4 cm across) stay on the grid.
        margin = np.array([0.012, 0.014])
        lo = np.array([ws.MAZE_X_RANGE[0], ws.MAZE_Y_RANGE[0]]) + margin
        hi = np.array([ws.MAZE_X_RANGE[1], ws.MAZE_Y_RANGE[1]]) - margin
        self.target_low = np.array([lo[0], lo[1], ws.WORK_Z])
        self.target_high = np.array([hi[0], hi[1], ws.WORK_Z])
        self.subgoal_low, self.subgoal_high = subgoal_box(grid_width, grid_height)

    def _build_model(self) -> mujoco.MjModel:
        spec = mujoco.MjSpec.from_file(str(ASSETS / self.xml_file))
        sx, sy = cell_size(self.grid_width, self.grid_height)
        centres = cell_center(
            *np.indices((self.grid_height, self.grid_width)), self.grid_width, self.grid_height
        )
        for r in range(self.grid_height):
            for c in range(self.grid_width):
                geom = spec.worldbody.add_geom()
                geom.name = f"wall_{r}_{c}"
                geom.type = mujoco.mjtGeom.mjGEOM_BOX
                geom.size = [0.5 * sx, 0.5 * sy, 0.5 * WALL_HEIGHT]
                geom.pos = [*centres[r, c], ws.TABLE_TOP_Z + 0.5 * WALL_HEIGHT]
                geom.material = "wall"
                geom.priority = 1  # this geom's condim decides the contact's
                geom.condim = 1  # normal force only: the gripper slides along walls
        return spec.compile()

    def _bind(self) -> None:
        first = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "wall_0_0")
        self._wall_geoms = np.arange(first, first + self.grid_width * self.grid_height)

    def _build_walls(self, layout: MazeLayout) -> None:
        on = layout.grid.reshape(-1).astype(bool)
        g = self._wall_geoms
        self.model.geom_contype[g] = on
        self.model.geom_conaffinity[g] = on
        self.model.geom_group[g] = np.where(on, 0, _HIDDEN_GROUP)
        self._grid_flat = layout.grid.reshape(-1).astype(np.float64)

    def _cell_xyz(self, cell: tuple[int, int]) -> np.ndarray:
        assert self.layout is not None
        x, y = self.layout.cell_center(*cell)
        return np.array([x, y, ws.WORK_Z])

    def _randomise(self, options: dict[str, Any]) -> None:
        layout = options.get("layout")
        if layout is None:
            layout = MazeLayout.random(self.np_random, self.grid_width, self.grid_height)
        elif isinstance(layout, dict):
            layout = MazeLayout.from_dict(layout)
        if (layout.width, layout.height) != (self.grid_width, self.grid_height):
            raise ValueError(
                f"layout is {layout.width}x{layout.height} "
                f"but this maze is {self.grid_width}x{self.grid_height}"
            )
        self.layout = layout
        self._build_walls(layout)
        gates = set(layout.gates)
        rooms = [c for c in layout.free_cells() if c not in gates]
        if "start" in options:
            start = (int(options["start"][0]), int(options["start"][1]))
            if layout.is_wall(*start):
                raise ValueError(f"start cell {start} is inside a wall")
        else:
            start = rooms[self.np_random.integers(len(rooms))]
        self.start_cell = start
        candidates = [c for c in rooms if c != start]
        goal_cell = candidates[self.np_random.integers(len(candidates))]
        self._set_gripper(self._cell_xyz(start), 0.0)
        self.goal = self._cell_xyz(goal_cell)

    def _validated_goal(self, goal: Any) -> np.ndarray:
        g = super()._validated_goal(goal)
        assert self.layout is not None
        cell = self.layout.cell_of(g[0], g[1])
        if self.layout.is_wall(*cell):
            raise ValueError(f"goal {g.round(3).tolist()} lies inside a maze wall (cell {cell})")
        return np.array([g[0], g[1], ws.WORK_Z])

    def _apply_action(self, a: np.ndarray) -> None:
        target = self.data.qpos[0:3] + self.action_scale * a[:3]
        self.data.ctrl[0:3] = np.clip(target, self.target_low, self.target_high)
        self.data.ctrl[3] = 0.0

    def _get_obs(self) -> dict[str, np.ndarray]:
        grip = self.data.qpos[0:3].copy()
        return {
            "observation": np.concatenate([grip, self._grid_flat]),
            "achieved_goal": grip,
            "desired_goal": self.goal.copy(),
        }


EASY_LAYOUT = MazeLayout(11, 11, 5, 5, ((5, 2), (5, 8), (2, 5), (8, 5)))
EASY_GOAL_CELL = (2, 2)


class EasyMazeEnv(MazeEnv):
    """The maze with fixed walls, the goal at the centre of cell (2, 2) and a start on the ring two
    cells around it (so never already within eps of the goal): the CI-sized learning problem.

    ``task_name`` stays "maze" (``TaskSpec.variant_of``): the maze's expert, observation layout and
    reward parameters serve it.
    """

    def __init__(self, render_mode: str | None = None, width: int = 640, height: int = 480) -> None:
        super().__init__(render_mode, width, height)
        g = EASY_GOAL_CELL
        self.starts = [
            c
            for c in EASY_LAYOUT.room_cells(EASY_LAYOUT.room_of(*g))
            if max(abs(c[0] - g[0]), abs(c[1] - g[1])) == 2
        ]
        x, y = EASY_LAYOUT.cell_center(*g)
        self.easy_goal = [x, y, float(self.subgoal_low[2])]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        start = self.starts[np.random.default_rng(seed).integers(len(self.starts))]
        options = {"layout": EASY_LAYOUT, "start": start, "goal": self.easy_goal}
        return super().reset(seed=seed, options=options)
