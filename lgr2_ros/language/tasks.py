"""Per-task facts the language stage needs: goal space, success tolerance, reach limits.

Geometry comes from ``lgr2_ros.envs.workspace`` (the Fetch frame) so the numbers a prompt
states, the limits validation enforces and the environments agree. The kitchen joint
ranges are those of gymnasium-robotics' FrankaKitchen-v1 MJCF (``microwave`` hinge,
``knob_Joint_2`` hinge and ``bottom_left_burner`` slide: the joints of its "bottom burner").
"""

from __future__ import annotations

from dataclasses import dataclass

from lgr2_ros.envs import workspace as ws

TASKS = ("maze", "pick_place", "bin", "kitchen")

# FrankaKitchen-v1: microwave_chain.xml / oven_chain.xml joint ranges.
MICROWAVE_RANGE = (-2.094, 0.0)
KNOB_ANGLE_RANGE = (-1.57, 0.0)
BURNER_SLIDE_RANGE = (-0.009, 0.0)
# The gym's own bottom-burner goal (-0.88, -0.01) sits 1 mm past the slide's -0.009 limit;
# a target this close to a limit is still met within the 0.3 tolerance, so it is admitted.
JOINT_LIMIT_MARGIN = 0.01
KITCHEN_DEFAULT_GOAL = (-0.75, -0.88, -0.01)
# Microwave closed, burner off: where the kitchen joints start and where unset ones stay.
KITCHEN_REST = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class TaskSpec:
    """What a goal of this task is and when it counts as reached.

    ``groups`` partitions the goal vector for the success test: a goal is reached when the
    Euclidean norm of every group's error is within ``tolerance`` (one group = plain
    distance; the kitchen has one group per gym sub-task, as FrankaKitchen-v1 scores them).
    """

    name: str
    goal_dim: int
    tolerance: float
    groups: tuple[tuple[int, ...], ...]
    goal_names: tuple[str, ...]


SPECS: dict[str, TaskSpec] = {
    "maze": TaskSpec("maze", 3, 0.05, ((0, 1, 2),), ("x", "y", "z")),
    "pick_place": TaskSpec("pick_place", 3, 0.05, ((0, 1, 2),), ("x", "y", "z")),
    "bin": TaskSpec("bin", 3, 0.04, ((0, 1, 2),), ("x", "y", "z")),
    "kitchen": TaskSpec("kitchen", 3, 0.3, ((0,), (1, 2)), ("microwave", "knob_a", "knob_b")),
}

TABLE_HEIGHT = ws.WORK_Z
MAX_HEIGHT = ws.MAX_Z
BIN_REST_Z = ws.BIN_GOAL_Z
# How far a block centre may sit from the bin centre and still be inside (block fits in).
BIN_INNER_REACH = ws.BIN_INNER_HALF - ws.BLOCK_HALF


def spec(task: str) -> TaskSpec:
    try:
        return SPECS[task]
    except KeyError:
        raise ValueError(f"unknown task {task!r}; tasks are {', '.join(TASKS)}") from None
