"""The reward-coder call API of each task: which functions a program may call, and what they mean.

A program is a flat sequence of calls (the paper's appendix A.3 style). ``interpret`` gives
it meaning without executing anything: it walks the parsed calls in order and collects the
final goal, the waypoints and the dense-term weights. Semantics, per task:

- every task: ``reset_environment()`` and ``do_simulation()`` mark the start and end of the
  program and change nothing; ``set_Distance_Weight(w)`` / ``set_Waypoint_Weight(w)`` turn on
  the dense terms of r_phi (default 0: the task's sparse reward; the last call wins).
- maze: ``set_Gripper_Pos(x, y, z)`` and ``set_Goal_Cell(row, col)`` each add a point the
  gripper must visit; the last point is the final goal, earlier ones are waypoints.
  ``generate_maze()`` says the layout is the environment's (it changes nothing).
  ``route_Through_Gates(w)`` adds w * the distance left along the maze (through its gates,
  read from the observed walls); ``set_Subgoal_Reach(r)`` makes every subgoal farther than r
  from the gripper, or behind a wall from it, score as the gripper's own position minus 1 (the
  last call of each wins).
- pick_place: ``set_Gripper_Pos(x, y, z)`` positions of the held block; last = final goal.
  ``generate_Object_Pos()`` says the block starts where the environment puts it.
- bin: exactly one bin call, ``place_Bin(x, y)`` (bin centre fixed by the instruction) or
  ``generate_Bin()`` (bin placed at random each episode: the goal then comes from the
  environment). ``set_Gripper_Pos`` calls are waypoints of the block, except that a last one
  after the bin call is the final resting place and must lie inside the (placed) bin. With no
  such call the goal is the bin centre at the height of a block resting on the bin floor.
- kitchen: the target state starts at rest (microwave closed, knob off: 0, 0, 0);
  ``set_microwave_Pos(j)`` and ``set_gas_Knob_Pos(a, b)`` update it in order, each state
  after a call is recorded; the last is the final goal, the earlier distinct ones waypoints.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lgr2_ros.language.errors import ValidationError
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.maze_layout import cell_center
from lgr2_ros.world.tasks import BIN_REST_Z, KITCHEN_REST, TABLE_HEIGHT
from lgr2_ros.world.tasks import language_spec as spec


@dataclass(frozen=True)
class Param:
    name: str
    meaning: str
    integer: bool = False


@dataclass(frozen=True)
class Function:
    name: str
    params: tuple[Param, ...]
    meaning: str

    @property
    def signature(self) -> str:
        return f"{self.name}({', '.join(p.name for p in self.params)})"


@dataclass(frozen=True)
class Call:
    """One parsed call: a whitelisted name and its numeric arguments, with its source line."""

    name: str
    args: tuple[float, ...]
    line: int


_XYZ = (
    Param("x_pos", "x in metres (Fetch world frame)"),
    Param("y_pos", "y in metres"),
    Param("z_pos", "z (height) in metres; table height is 0.42"),
)
_COMMON = (
    Function("reset_environment", (), "start of a new task (changes nothing)"),
    Function("do_simulation", (), "end of the program (changes nothing)"),
    Function(
        "set_Distance_Weight",
        (Param("weight", "0..10; reward -= weight * distance to the goal"),),
        "optional dense term; default 0",
    ),
    Function(
        "set_Waypoint_Weight",
        (Param("weight", "0..10; reward -= weight * distance-to-go along the waypoint path"),),
        "optional dense term; default 0",
    ),
)

APIS: dict[str, dict[str, Function]] = {
    task: {f.name: f for f in (*_COMMON, *extra)}
    for task, extra in {
        "maze": (
            Function("set_Gripper_Pos", _XYZ, "a point the gripper visits; the last one is the goal"),
            Function(
                "set_Goal_Cell",
                (
                    Param("row", "grid row (along y, 0 = bottom)", integer=True),
                    Param("col", "grid column (along x, 0 = left)", integer=True),
                ),
                "the centre of a maze cell at table height, as a point to visit",
            ),
            Function("generate_maze", (), "the maze layout is the environment's (changes nothing)"),
            Function(
                "route_Through_Gates",
                (Param("weight", "0..10; reward -= weight * distance left through the maze's gates"),),
                "optional dense term that goes round the walls; default 0",
            ),
            Function(
                "set_Subgoal_Reach",
                (Param("reach", "metres, 0..1; farther or behind a wall: scored as staying, minus 1"),),
                "optional limit on how far one subgoal may lead; default none",
            ),
        ),
        "pick_place": (
            Function("set_Gripper_Pos", _XYZ, "a position of the held block; the last one is the goal"),
            Function("generate_Object_Pos", (), "the block starts where the environment puts it"),
        ),
        "bin": (
            Function(
                "set_Gripper_Pos",
                _XYZ,
                "a waypoint of the block (a last one after the bin call: the final place)",
            ),
            Function("generate_Bin", (), "the bin is placed at random each episode"),
            Function(
                "place_Bin",
                (Param("x_pos", "bin centre x in metres"), Param("y_pos", "bin centre y in metres")),
                "the bin stands with its centre at (x, y) on the table",
            ),
        ),
        "kitchen": (
            Function(
                "set_microwave_Pos",
                (Param("joint_1_Pos", "microwave door hinge angle in rad (0 closed, -2.094 fully open)"),),
                "target of the microwave door",
            ),
            Function(
                "set_gas_Knob_Pos",
                (
                    Param("joint_1_Pos", "bottom burner knob angle in rad (0 off, -1.57 full)"),
                    Param("joint_2_Pos", "bottom burner slide in m (0 off, -0.009 on)"),
                ),
                "target of the bottom-burner gas knob",
            ),
        ),
    }.items()
}


def api(task: str) -> dict[str, Function]:
    spec(task)
    return APIS[task]


def describe_api(task: str) -> str:
    """The API as text, one function per line (for error messages and documentation)."""
    return "; ".join(f.signature for f in api(task).values())


def _cell_center(row: int, col: int, width: int, height: int) -> list[float]:
    x, y = cell_center(row, col, width, height)
    return [round(float(v), 9) for v in (x, y, TABLE_HEIGHT)]


def interpret(task: str, calls: list[Call], grid: tuple[int, int] | None = None) -> dict[str, Any]:
    """The RewardParams fields a parsed program sets (see the module docstring for the rules).

    ``grid`` is the maze's (width, height) in cells, used to place ``set_Goal_Cell`` targets
    (default: the standard 11 x 11 grid).
    Raises ValidationError for programs that are well formed but say nothing usable.
    """
    out: dict[str, Any] = {"distance_weight": 0.0, "waypoint_weight": 0.0}
    points: list[list[float]] = []
    cells: list[list[int] | None] = []
    bin_call: Call | None = None
    final_in_bin = False
    state = list(KITCHEN_REST)
    for c in calls:
        if c.name == "set_Distance_Weight":
            out["distance_weight"] = c.args[0]
        elif c.name == "set_Waypoint_Weight":
            out["waypoint_weight"] = c.args[0]
        elif c.name == "route_Through_Gates":
            out["route_weight"] = c.args[0]
        elif c.name == "set_Subgoal_Reach":
            out["subgoal_reach"] = c.args[0]
        elif c.name == "set_Gripper_Pos":
            points.append(list(c.args))
            cells.append(None)
            final_in_bin = bin_call is not None
        elif c.name == "set_Goal_Cell":
            row, col = int(c.args[0]), int(c.args[1])
            width, height = grid or (ws.MAZE_CELLS, ws.MAZE_CELLS)
            if not (0 <= row < height and 0 <= col < width):
                raise ValidationError(
                    f"cell (row {row}, column {col}) is outside the {width} x {height} maze grid "
                    f"(program line {c.line})"
                )
            points.append(_cell_center(row, col, width, height))
            cells.append([row, col])
        elif c.name in ("generate_Bin", "place_Bin"):
            if bin_call is not None:
                raise ValidationError(f"the bin is placed twice (program lines {bin_call.line} and {c.line})")
            bin_call = c
        elif c.name in ("set_microwave_Pos", "set_gas_Knob_Pos"):
            if c.name == "set_microwave_Pos":
                state[0] = c.args[0]
            else:
                state[1], state[2] = c.args
            if not points or points[-1] != state:
                points.append(list(state))
    if task == "bin":
        return _interpret_bin(out, points, bin_call, final_in_bin)
    if not points:
        need = "set_Gripper_Pos(x, y, z)"
        if task == "kitchen":
            need = "set_microwave_Pos(j) or set_gas_Knob_Pos(a, b)"
        raise ValidationError(f"the program sets no goal: it needs at least one call of {need}")
    out.update(goal=points[-1], waypoints=points[:-1], goal_source="instruction")
    if task == "maze":
        out["goal_cell"] = cells[-1]
    return out


def _interpret_bin(
    out: dict[str, Any], points: list[list[float]], bin_call: Call | None, final_in_bin: bool
) -> dict[str, Any]:
    if bin_call is None:
        raise ValidationError("the program never places the bin: it needs generate_Bin() or place_Bin(x, y)")
    if final_in_bin and bin_call.name == "generate_Bin":
        raise ValidationError(
            "a final position after generate_Bin() cannot be checked to lie inside a bin placed at random; "
            "use place_Bin(x, y)"
        )
    waypoints = points[:-1] if final_in_bin else points
    if bin_call.name == "place_Bin":
        center = list(bin_call.args)
        goal = points[-1] if final_in_bin else [center[0], center[1], round(BIN_REST_Z, 9)]
        out.update(goal=goal, bin_center=center, goal_source="instruction")
    else:
        # Shown for reference only: the environment's bin centre replaces it each episode.
        out.update(goal=[*ws.TABLE_CENTER.tolist(), round(BIN_REST_Z, 9)], bin_center=None, goal_source="env")
    out["waypoints"] = waypoints
    return out
