"""The ``rules`` backend: deterministic, offline, no model.

It answers both L2R stages the way the prompts ask a model to. Stage 1 reads the instruction
(numbers with or without units, object words, room and cell words, "the bin", "microwave",
"knob") and writes the motion description in the prompt's answer format. Stage 2 reads only
that description and writes the reward-coder program in the task's call API. The program then
goes through the same parser and validation as a model's answer.

Reading rules (documented for users in the README's language section):
- lengths are metres unless a unit follows (m, cm, mm, and their spelled forms); a unit given
  for some coordinates of a point applies to the others of that point;
- a point is "x X y Y z Z" (any order, "=", ":", "of", "at", "to" allowed after the label,
  "height" means z), or a tuple "(X, Y[, Z])" / "X, Y[, Z]" with an optional unit after it;
  "N above the table" is z = 0.42 + N; a repeated label starts the next point;
- several points: the last is the final goal, earlier ones are waypoints;
- maze: "cell (R, C)", "row R column C" / "column C row R", room words ("bottom right room",
  "top-left", "north east corner") mean that room's outer corner cell; z is table height;
  "through the gates" / "around the walls" / "along the maze" turn on the route term
  (weight 1), "subgoals within R" (also "at most", "no further than", "up to") sets the
  subgoal reach;
- pick_place: without a height, "on the table" means z = 0.42, otherwise the point is refused;
- bin: a point whose preceding words name the bin (bin, basket, container) places the bin,
  others are waypoints; no bin point: the bin is placed at random;
- kitchen: each mention of the microwave or the gas knob (knob, burner, stove, gas) is one
  step, in order; the numbers up to the next mention are its targets (degrees converted);
  unsigned positive angles are read as amounts towards the opening (negative) direction.
"""

from __future__ import annotations

import math
import re

from lgr2_ros.language.errors import InstructionError
from lgr2_ros.language.prompts import Prompts
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.tasks import KITCHEN_DEFAULT_GOAL, TABLE_HEIGHT

_N = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:e[-+]?\d+)?"
_U = r"(?:millimet(?:er|re)s?|centimet(?:er|re)s?|met(?:er|re)s?|mm|cm|m)(?![a-z])"
_SEP = r"\s*(?:-?\s*coordinate\s*)?(?:=|:|\bof\b|\bis\b|\bat\b|\bto\b)?\s*"
_COORD = re.compile(
    rf"(?P<above>{_N})\s*(?P<au>{_U})?\s+above\s+the\s+table"
    rf"|\b(?P<axis>x|y|z|height)\b{_SEP}(?P<lv>{_N})\s*(?P<lu>{_U})?"
    rf"|\(\s*(?P<t1>{_N})\s*(?P<u1>{_U})?\s*,\s*(?P<t2>{_N})\s*(?P<u2>{_U})?\s*"
    rf"(?:,\s*(?P<t3>{_N})\s*(?P<u3>{_U})?\s*)?\)\s*(?P<tu>{_U})?"
    rf"|(?<![\w.])(?P<b1>{_N})\s*(?P<v1>{_U})?\s*,\s*(?P<b2>{_N})\s*(?P<v2>{_U})?"
    rf"(?:\s*,\s*(?P<b3>{_N})\s*(?P<v3>{_U})?)?(?![\w.])"
    rf"|\bcell\s*\(?\s*(?P<cr>{_N})\s*,\s*(?P<cc>{_N})\s*\)?"
    rf"|\brow\s*(?P<rr>{_N})\s*,?\s*(?:and\s+)?(?:column|col)\s*(?P<rc>{_N})"
    rf"|\b(?:column|col)\s*(?P<kc>{_N})\s*,?\s*(?:and\s+)?row\s*(?P<kr>{_N})"
    r"|\b(?P<vert>bottom|lower|top|upper|south|north)\s*-?\s*(?P<horiz>left|right|west|east)\b"
)
_OBJECTS = ("block", "cube", "cuboid", "object", "box", "brick", "ball", "apple", "item", "puck")
_OBJECT = re.compile(rf"\b({'|'.join(_OBJECTS)})e?s?\b")
_BIN = re.compile(r"\b(?:bin|basket|container)s?\b")
_ON_TABLE = re.compile(r"\bon\s+the\s+table\b|\btable\s+height\b")
_ROOM_WORDS = {
    "lower": "bottom",
    "south": "bottom",
    "upper": "top",
    "north": "top",
    "west": "left",
    "east": "right",
}

_DEVICE = re.compile(r"\bmicro-?wave\b|\b(?:gas\s+)?knob\b|\bburner\b|\bstove\b|\bgas\b")
_ANGLE = re.compile(rf"(?<![\w.])(?P<v>{_N})\s*(?P<u>°|deg(?:rees?)?\b|rad(?:ians?)?\b)?")

_ROUTE = re.compile(r"\bthrough\s+the\s+gates?\b|\baround\s+the\s+walls?\b|\balong\s+the\s+maze\b")
_REACH = re.compile(
    r"\b(?:subgoals?|sub-goals?|hops?)\s+(?:of\s+)?"
    r"(?:within|at\s+most|no\s+(?:further|farther|more)\s+than|up\s+to)\s+"
    rf"(?P<v>{_N})\s*(?P<u>{_U})?"
)
_ROUTE_LINE = "through the gates"
_REACH_LINE = re.compile(rf"^(?P<v>{_N}) m$")
_POS = re.compile(rf"^\(x, y(?:, z)?\) = \((?P<nums>{_N}(?:, {_N}){{1,2}})\) m$")
_CELL = re.compile(rf"^cell \(row (?P<r>{_N}), column (?P<c>{_N})\)$")
_STEP_MW = re.compile(rf"^microwave = (?P<j>{_N}) rad$")
_STEP_KNOB = re.compile(rf"^gas knob = \((?P<a>{_N}), (?P<b>{_N})\)$")


def _scale(unit: str | None) -> float:
    if not unit or unit.startswith("met") or unit == "m":
        return 1.0
    return 1e-3 if unit.startswith("mil") or unit == "mm" else 1e-2


def _f(v: float) -> str:
    """A number as text that is also a valid Python literal (no -0, no float noise)."""
    return f"{round(v, 9) + 0.0:.9g}"


class _Point:
    """A point being read: each axis holds (value, unit) until the point is complete."""

    def __init__(self, context: str) -> None:
        self.context = context  # the words since the previous point ("... into the bin at")
        self.axes: dict[str, tuple[float, str | None]] = {}
        self.above: float | None = None
        self.cell: tuple[str, str] | None = None
        self.room: str | None = None

    def accepts(self, axis: str) -> bool:
        """Whether a labelled coordinate still belongs to this point (a repeat starts the next)."""
        taken = axis in self.axes or (axis == "z" and self.above is not None)
        return self.cell is None and not taken

    def resolve(self) -> dict[str, float]:
        units = {u for _, u in self.axes.values() if u}
        shared = next(iter(units)) if len(units) == 1 else None
        out = {a: v * _scale(u or shared) for a, (v, u) in self.axes.items()}
        if self.above is not None:
            out["z"] = TABLE_HEIGHT + self.above
        return out


def _points(text: str) -> list[_Point]:
    """Split the instruction into points, in the order they are written."""
    points: list[_Point] = []
    cur: _Point | None = None
    last_end = 0

    def fresh(m: re.Match[str]) -> _Point:
        points.append(_Point(text[last_end : m.start()]))
        return points[-1]

    for m in _COORD.finditer(text):
        g = m.groupdict()
        if g["axis"] is not None:
            axis = "z" if g["axis"] == "height" else g["axis"]
            if cur is None or not cur.accepts(axis):
                cur = fresh(m)
            cur.axes[axis] = (float(g["lv"]), g["lu"])
        elif g["above"] is not None:
            if cur is None or not cur.accepts("z"):
                cur = fresh(m)
            cur.above = float(g["above"]) * _scale(g["au"])
        elif g["t1"] is not None or g["b1"] is not None:
            p = fresh(m)
            keys = ("t", "u", "tu") if g["t1"] is not None else ("b", "v", None)
            trailing = g[keys[2]] if keys[2] else None
            for axis, i in zip("xyz", "123", strict=True):
                if g[keys[0] + i] is not None:
                    p.axes[axis] = (float(g[keys[0] + i]), g[keys[1] + i] or trailing)
            cur = None
        else:
            p = fresh(m)
            if g["vert"] is not None:
                vert = _ROOM_WORDS.get(g["vert"], g["vert"])
                horiz = _ROOM_WORDS.get(g["horiz"], g["horiz"])
                p.room = f"{vert}_{horiz}"
                top, right = ws.MAZE_CELLS - 1, ws.MAZE_CELLS - 1
                p.cell = (str(top if vert == "top" else 0), str(right if horiz == "right" else 0))
            else:
                row = g["cr"] or g["rr"] or g["kr"]
                col = g["cc"] or g["rc"] or g["kc"]
                p.cell = (row, col)
            cur = None
        last_end = m.end()
    return points


def _xyz(p: _Point, n: int, default_z: float | None) -> str:
    v = p.resolve()
    for axis in "xy":
        if axis not in v:
            raise InstructionError(f"position {n} of the instruction has no {axis}")
    if "z" not in v:
        if default_z is None:
            raise InstructionError(
                f"position {n} ({_f(v['x'])}, {_f(v['y'])}) has no height: give z (e.g. 'z 0.50 m') "
                "or say 'on the table'"
            )
        v["z"] = default_z
    return f"(x, y, z) = ({_f(v['x'])}, {_f(v['y'])}, {_f(v['z'])}) m"


def _object(text: str) -> str:
    m = _OBJECT.search(text)
    return m.group(1) if m else "block"


def _describe_maze(text: str) -> list[str]:
    reach = _REACH.search(text)
    if reach is not None:  # its number is no coordinate
        text = text[: reach.start()] + " " * (reach.end() - reach.start()) + text[reach.end() :]
    points = _points(text)
    if not points:
        raise InstructionError(
            "found no maze target in the instruction (a room such as 'bottom right room', "
            "'cell (2, 8)', 'row 2 column 8' or 'x 1.40 y 0.90')"
        )
    lines = ["Object: gripper"]
    for i, p in enumerate(points):
        key = "Final" if i == len(points) - 1 else "Waypoint"
        if p.cell is not None:
            lines.append(f"{key}: cell (row {p.cell[0]}, column {p.cell[1]})")
        else:
            lines.append(f"{key}: {_xyz(p, i + 1, TABLE_HEIGHT)}")
    if points[-1].room:
        lines.append(f"Room: {points[-1].room}")
    if _ROUTE.search(text):
        lines.append(f"Route: {_ROUTE_LINE}")
    if reach is not None:
        lines.append(f"Subgoal reach: {_f(float(reach['v']) * _scale(reach['u']))} m")
    return lines


def _describe_pick_place(text: str) -> list[str]:
    points = [p for p in _points(text) if p.cell is None]
    if not points:
        raise InstructionError("found no target position in the instruction (e.g. 'x 1.30 y 0.80 z 0.60')")
    default_z = TABLE_HEIGHT if _ON_TABLE.search(text) else None
    lines = [f"Object: {_object(text)}"]
    for i, p in enumerate(points):
        key = "Final" if i == len(points) - 1 else "Waypoint"
        lines.append(f"{key}: {_xyz(p, i + 1, default_z)}")
    return lines


def _describe_bin(text: str) -> list[str]:
    if not _BIN.search(text):
        raise InstructionError("the instruction does not mention the bin")
    lines = [f"Object: {_object(text)}"]
    bin_line = "Bin: random position on the table"
    waypoints = []
    for i, p in enumerate(q for q in _points(text) if q.cell is None):
        if _BIN.search(p.context):
            if bin_line.startswith("Bin: ("):
                raise InstructionError("the instruction places the bin twice")
            v = p.resolve()
            if "x" not in v or "y" not in v:
                raise InstructionError("the bin position needs both x and y")
            bin_line = f"Bin: (x, y) = ({_f(v['x'])}, {_f(v['y'])}) m"
        else:
            waypoints.append(f"Waypoint: {_xyz(p, i + 1, None)}")
    return [*lines, bin_line, *waypoints]


def _angle(m: re.Match[str]) -> float:
    raw = m.group("v")
    v = float(raw)
    if m.group("u") and not m.group("u").startswith("rad"):
        v = math.radians(v)
    # Unsigned amounts open the door / turn the knob: towards negative joint values.
    return -v if raw[0] not in "+-" else v


def _describe_kitchen(text: str) -> list[str]:
    mentions = [
        (m.start(), m.end(), "microwave" if "micro" in m.group(0) else "knob") for m in _DEVICE.finditer(text)
    ]
    steps = [m for i, m in enumerate(mentions) if i == 0 or m[2] != mentions[i - 1][2]]
    if not steps:
        raise InstructionError("the instruction mentions neither the microwave nor the gas knob")
    lines = []
    for i, (_, end, device) in enumerate(steps):
        stop = steps[i + 1][0] if i + 1 < len(steps) else len(text)
        # The verb stands before the device word ("close the microwave") or after it ("knob off").
        window = text[steps[i - 1][1] if i else 0 : stop]
        nums = [_angle(m) for m in _ANGLE.finditer(text, end, stop)]
        if device == "microwave":
            closed = re.search(r"\bclos(?:e|ed|ing)\b|\bshut\b", window)
            j = nums[0] if nums else 0.0 if closed else KITCHEN_DEFAULT_GOAL[0]
            lines.append(f"Step: microwave = {_f(j)} rad")
            continue
        if len(nums) >= 2:
            a, b = nums[0], nums[1]
        elif nums:
            a, b = nums[0], KITCHEN_DEFAULT_GOAL[2] if nums[0] < 0 else 0.0
        elif re.search(r"\boff\b", window):
            a, b = 0.0, 0.0
        else:
            a, b = KITCHEN_DEFAULT_GOAL[1], KITCHEN_DEFAULT_GOAL[2]
        lines.append(f"Step: gas knob = ({_f(a)}, {_f(b)})")
    return lines


_DESCRIBERS = {
    "maze": _describe_maze,
    "pick_place": _describe_pick_place,
    "bin": _describe_bin,
    "kitchen": _describe_kitchen,
}
_PREAMBLE = {
    "maze": ["generate_maze()"],
    "pick_place": ["generate_Object_Pos()"],
    "bin": [],
    "kitchen": [],
}


def _position_call(text: str, task: str) -> str:
    m = _CELL.match(text)
    if m is not None and task == "maze":
        return f"set_Goal_Cell({m['r']}, {m['c']})"
    m = _POS.match(text)
    if m is None or len(m["nums"].split(", ")) != 3:
        raise InstructionError(f"cannot read the position {text!r} of the description")
    return f"set_Gripper_Pos({m['nums']})"


class RulesBackend:
    """Both L2R stages by fixed reading rules (see the module docstring); no model, no network."""

    name = "rules"
    model = "rules-v1"

    def describe(self, prompts: Prompts, instruction: str) -> str:
        text = " ".join(instruction.lower().split())
        if not text:
            raise InstructionError("the instruction is empty")
        return "\n".join(_DESCRIBERS[prompts.task](text)) + "\n"

    def code(self, prompts: Prompts, description: str) -> str:
        """The program for a description in the motion-descriptor answer format."""
        task = prompts.task
        body: list[str] = []
        bin_call = None
        for raw in description.strip().split("\n"):
            key, _, value = raw.partition(": ")
            value = value.strip()
            if key in ("Object", "Room"):
                continue
            if key in ("Waypoint", "Final") and task != "kitchen":
                body.append(_position_call(value, task))
            elif key == "Route" and task == "maze" and value == _ROUTE_LINE:
                body.append("route_Through_Gates(1.0)")
            elif key == "Subgoal reach" and task == "maze" and (reach := _REACH_LINE.match(value)):
                body.append(f"set_Subgoal_Reach({reach['v']})")
            elif key == "Bin" and task == "bin":
                m = _POS.match(value)
                if m is not None and len(m["nums"].split(", ")) == 2:
                    bin_call = f"place_Bin({m['nums']})"
                elif value == "random position on the table":
                    bin_call = "generate_Bin()"
                else:
                    raise InstructionError(f"cannot read the bin line {raw!r} of the description")
            elif key == "Step" and task == "kitchen":
                mw, knob = _STEP_MW.match(value), _STEP_KNOB.match(value)
                if mw is not None:
                    body.append(f"set_microwave_Pos({mw['j']})")
                elif knob is not None:
                    body.append(f"set_gas_Knob_Pos({knob['a']}, {knob['b']})")
                else:
                    raise InstructionError(f"cannot read the step {raw!r} of the description")
            else:
                raise InstructionError(f"cannot read the line {raw!r} of the description")
        if bin_call is not None:
            body.append(bin_call)
        lines = [
            "import numpy as np",
            "reset_environment()",
            "# This is a new task so reset environment else we do not need it.",
            *_PREAMBLE[task],
            *body,
            "do_simulation()",
            "# run the simulation",
        ]
        return "```python\n" + "\n".join(lines) + "\n```\n"
