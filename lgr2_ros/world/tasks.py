"""One ``TaskSpec`` per task: the facts every layer reads (environments, language, learning, graph).

The environment classes that implement the ids live in ``lgr2_ros.envs`` (this leaf names no
layer above it, not even as a string). The episode lengths are the paper's k x n (arXiv
2406.05881, appendix A); the default k is round(sqrt(horizon)) so both levels of a hierarchy
face about sqrt(horizon) decisions. The kitchen joint ranges are those of gymnasium-robotics'
FrankaKitchen-v1 MJCF (``microwave`` hinge, ``knob_Joint_2`` hinge and ``bottom_left_burner``
slide: the joints of its "bottom burner"); its tolerance is that gym's ``BONUS_THRESH``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import MazeLayout, subgoal_box

# The paper's four tasks: the language stage has a prompt pair and a reward API for each.
LANGUAGE_TASKS = ("maze", "pick_place", "bin", "kitchen")

# FrankaKitchen-v1: microwave_chain.xml / oven_chain.xml joint ranges.
MICROWAVE_RANGE = (-2.094, 0.0)
KNOB_ANGLE_RANGE = (-1.57, 0.0)
BURNER_SLIDE_RANGE = (-0.009, 0.0)
# The gym's own bottom-burner goal (-0.88, -0.01) sits 1 mm past the slide's -0.009 limit;
# a target this close to a limit is still met within the 0.3 tolerance, so it is admitted.
JOINT_LIMIT_MARGIN = 0.01
KITCHEN_DEFAULT_GOAL = (-0.75, -0.88, -0.01)
# The model joints behind the goal vector [microwave, bottom knob, bottom-burner slide].
KITCHEN_GOAL_JOINTS = ("microwave", "knob_Joint_2", "bottom_left_burner")
# FrankaKitchen-v1's control period (40 substeps of 2 ms) and the kitchen's Cartesian step per
# unit action: the Fetch-frame tasks step 0.05 m per 0.04 s (workspace.ACTION_SCALE, CONTROL_DT).
KITCHEN_CONTROL_DT = 0.08
KITCHEN_ACTION_SCALE = 0.03
# Microwave closed, burner off: where the kitchen joints start and where unset ones stay.
KITCHEN_REST = (0.0, 0.0, 0.0)

# Names the language stage uses for workspace heights.
TABLE_HEIGHT = ws.WORK_Z
MAX_HEIGHT = ws.MAX_Z
BIN_REST_Z = ws.BIN_GOAL_Z
# How far a block centre may sit from the bin centre and still be inside (block fits in).
BIN_INNER_REACH = ws.BIN_INNER_HALF - ws.BLOCK_HALF

XYZ = ("x", "y", "z")


def default_k(horizon_steps: int) -> int:
    """Ticks per subgoal when none is given: round(sqrt(horizon)) (maze 15, pick_place 7, bin 8,
    kitchen 17), so both levels face horizons of about sqrt(horizon) decisions."""
    return round(horizon_steps**0.5)


@dataclass(frozen=True)
class TaskSpec:
    """What a task is, how long an episode lasts, and when its goal counts as reached.

    ``groups`` partitions the goal vector for the success test: a goal is reached when the
    Euclidean norm of every group's error is within ``tolerance`` (one group = plain
    distance; the kitchen has one group per gym sub-task, as FrankaKitchen-v1 scores them).
    ``demonstration``: the paper's protocol allows one scripted demonstration at the lower
    level. ``on_graph``: the ROS graph (bridge, planner, controller) runs it. ``variant_of``: the
    task this one is a variant of (its expert, observation layout and reward parameters serve it).
    ``control_dt``: seconds per control tick; ``action_scale``: metres the gripper target moves
    per unit of the action's xyz part and tick.
    """

    name: str
    gym_id: str
    horizon: int
    tolerance: float
    goal_dim: int = 3
    groups: tuple[tuple[int, ...], ...] = ((0, 1, 2),)
    goal_names: tuple[str, ...] = XYZ
    demonstration: bool = False
    on_graph: bool = True
    variant_of: str | None = None
    control_dt: float = ws.CONTROL_DT
    action_scale: float = ws.ACTION_SCALE

    @property
    def k(self) -> int:
        """The default ticks per subgoal."""
        return default_k(self.horizon)

    @property
    def language(self) -> bool:
        return self.name in LANGUAGE_TASKS

    @property
    def base(self) -> str:
        """The task whose expert, observation layout and reward parameters this one takes."""
        return self.variant_of or self.name

    def goal_error(self, achieved: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """``goal_error`` with this task's groups: the goal is reached where it is within ``tolerance``."""
        return goal_error(achieved, goal, self.groups)


def goal_error(
    achieved: np.ndarray, goal: np.ndarray, groups: tuple[tuple[int, ...], ...] = ((0, 1, 2),)
) -> np.ndarray:
    """The largest group's Euclidean error, batched over leading axes (one group: the distance)."""
    diff = np.asarray(achieved, dtype=float) - np.asarray(goal, dtype=float)
    return np.max([np.linalg.norm(diff[..., list(g)], axis=-1) for g in groups], axis=0)


TASKS: dict[str, TaskSpec] = {
    t.name: t
    for t in (
        TaskSpec("maze", "lgr2/Maze-v0", 15 * 15, 0.05),
        TaskSpec(
            "pick_place",
            "lgr2/PickPlace-v0",
            7 * 7,
            0.05,
            demonstration=True,
        ),
        TaskSpec("bin", "lgr2/Bin-v0", 8 * 8, 0.04, demonstration=True),
        TaskSpec(
            "kitchen",
            "lgr2/Kitchen-v0",
            17 * 17,
            0.3,
            groups=((0,), (1, 2)),
            goal_names=("microwave", "knob_a", "knob_b"),
            demonstration=True,
            control_dt=KITCHEN_CONTROL_DT,
            action_scale=KITCHEN_ACTION_SCALE,
        ),
        TaskSpec("reach", "lgr2/Reach-v0", 50, 0.05),
        # The maze with fixed walls, a fixed goal cell and starts two cells from it (k 5 x n 6):
        # the CI-sized learning problem.
        TaskSpec("easy_maze", "lgr2/EasyMaze-v0", 30, 0.05, on_graph=False, variant_of="maze"),
    )
}


def spec(task: str) -> TaskSpec:
    try:
        return TASKS[task]
    except (KeyError, TypeError):
        raise ValueError(f"unknown task {task!r}; tasks are {', '.join(TASKS)}") from None


def language_spec(task: str) -> TaskSpec:
    """The spec of a task the language stage translates for (the paper's four)."""
    if task not in LANGUAGE_TASKS:
        raise ValueError(f"unknown task {task!r}; tasks are {', '.join(LANGUAGE_TASKS)}")
    return TASKS[task]


def subgoal_bounds(task: str, layout: MazeLayout | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Box the higher level's subgoals live in (an environment's subgoal_low/high)."""
    if task in ("maze", "easy_maze"):
        width, height = (layout.width, layout.height) if layout else (ws.MAZE_CELLS, ws.MAZE_CELLS)
        return subgoal_box(width, height)
    if task == "kitchen":
        ranges = np.array([MICROWAVE_RANGE, KNOB_ANGLE_RANGE, BURNER_SLIDE_RANGE])
        return ranges[:, 0].copy(), ranges[:, 1].copy()
    return ws.SUBGOAL_OFFSET - ws.SUBGOAL_SCALE, ws.SUBGOAL_OFFSET + ws.SUBGOAL_SCALE
