"""The ``rules`` backend: deterministic, offline, no model.

It answers both L2R stages the way the prompts ask a model to. Stage 1 reads the instruction
(numbers with or without units, object words, room and cell words, "the bin", "microwave",
"knob") and writes the motion description in the prompt's answer format. Stage 2 reads only
that description and writes the reward-coder program in the task's call API. The program then
goes through the same parser and validation as a model's answer.

Reading rules (documented for users in the README's language section):

- lengths are metres unless a unit follows (m, cm, mm, and their spelled forms); a unit given
  for some coordinates of a point applies to the others of that point; any other unit after a
  number (inches, feet, %, ...) is refused;
- a point is "x X y Y z Z" (any order, "=", ":", "of", "at", "to" allowed after the label,
  "height" means z), or a tuple "(X, Y[, Z])" / "X, Y[, Z]" with an optional unit after it;
  "N above the table" is z = 0.42 + N; a repeated label starts the next point; a labelled
  value with a decimal comma ("x 1,3") is read as a decimal (1.3), except three digits after
  the comma ("x 1,300", a thousands separator or a decimal), which is refused, as is a tuple
  that mixes "1,3" with ", " separators;
- nothing is dropped without a word: a number, a relative phrase ("20 cm left of center",
  "next to", "behind", "the middle of the table") or a partial room name that is no part of a
  point is refused, naming the words; a coordinate the task does not use (the z of the bin, a
  z given with a maze cell or room) is kept out of the goal and reported as a "Note:" line of
  the description, which becomes a warning of the RewardParams;
- roles of points come from the words around them, not from their order. A point introduced
  by "via", "through", "passing through", "by way of", "stopping at", "visiting", "after"
  (also "after passing ..."), or followed by "first", "on the way", "along the way", is a
  waypoint; a point introduced by "finally", "end at", "goal", "destination", "on the way to"
  (or followed by "last") is the final goal; the one point not marked as a waypoint is the
  goal, wherever it stands ("hold it at A via B", "via B, hold it at A", "A, passing through B
  first": A is the goal). Several unmarked points are read in order only when the last one is
  introduced by an order word ("then", "next", "afterwards", "before"); otherwise, and when
  every point is a waypoint or two are goals, the instruction is refused with the reason.
  Waypoints keep their written order. A start position ("from A", "pick it up at A") and a
  position to avoid ("not via A", "avoiding A") are refused: the reward can only ask for
  positions to reach. "through the gates" (also "via the gates") is a route word, not a point;
- maze: "cell (R, C)", "row R column C" / "column C row R", room words ("bottom right room",
  "top-left", "north east corner") mean that room's outer corner cell; z is table height;
  "through the gates" / "around the walls" / "along the maze" turn on the route term
  (weight 1), "subgoals within R" (also "at most", "no further than", "up to") sets the
  subgoal reach;
- pick_place: without a height, "on the table" means z = 0.42, otherwise the point is refused;
  cells and rooms belong to the maze and are refused;
- bin: a point right after the words naming the bin (bin, basket, container, then only words
  like "at", "located", "centred at") places the bin, other points are waypoints; no bin
  point and no words placing it: the bin is placed at random; words that place the bin but
  cannot be read ("the container located 20 cm left of center") are refused;
- kitchen: each mention of the microwave or the gas knob (knob, burner, stove, gas) is one
  step, in order; the numbers up to the next mention are its targets (degrees converted);
  unsigned positive angles are read as amounts towards the opening (negative) direction; more
  numbers than a step takes, a number before the first device, a decimal comma outside
  parentheses ("0,75") and steps ordered by "after", "before", "first", "once", "until" or
  "while" are refused.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field

from lgr2_ros.language.errors import InstructionError
from lgr2_ros.language.prompts import Prompts
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.tasks import BIN_REST_Z, KITCHEN_DEFAULT_GOAL, TABLE_HEIGHT

_N = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:e[-+]?\d+)?"
_U = r"(?:millimet(?:er|re)s?|centimet(?:er|re)s?|met(?:er|re)s?|mm|cm|m)(?![a-z])"
_SEP = r"\s*(?:-?\s*coordinate\s*)?(?:=|:|\bof\b|\bis\b|\bat\b|\bto\b)?\s*"
_AXIS = r"(?<![a-z0-9_])(?P<axis>x|y|z|height)(?![a-z_])"
_COORD = re.compile(
    rf"(?P<above>{_N})\s*(?P<au>{_U})?\s+above\s+the\s+table"
    rf"|{_AXIS}{_SEP}(?P<lv>{_N})\s*(?P<lu>{_U})?"
    rf"|\(\s*(?P<t1>{_N})\s*(?P<u1>{_U})?\s*,\s*(?P<t2>{_N})\s*(?P<u2>{_U})?\s*"
    rf"(?:,\s*(?P<t3>{_N})\s*(?P<u3>{_U})?\s*)?\)\s*(?P<tu>{_U})?"
    rf"|(?<![\w.])(?P<b1>{_N})\s*(?P<v1>{_U})?\s*,\s*(?P<b2>{_N})\s*(?P<v2>{_U})?"
    rf"(?:\s*,\s*(?P<b3>{_N})\s*(?P<v3>{_U})?)?(?![\w.])"
    rf"|\bcell\s*\(?\s*(?P<cr>{_N})\s*,\s*(?P<cc>{_N})\s*\)?"
    rf"|\brow\s*(?P<rr>{_N})\s*,?\s*(?:and\s+)?(?:column|col)\s*(?P<rc>{_N})"
    rf"|\b(?:column|col)\s*(?P<kc>{_N})\s*,?\s*(?:and\s+)?row\s*(?P<kr>{_N})"
    r"|\b(?P<vert>bottom|lower|top|upper|south|north)\s*-?\s*(?P<horiz>left|right|west|east)\b"
)
# A number no point used (digits glued to a word count too: "x1,3", "item2").
_NUMBER = re.compile(r"(?<![\d.])[-+]?(?:\d+(?:[.,]\d+)*|\.\d+)")
# Units the reader does not convert: refused rather than read as metres.
_OTHER_UNIT = re.compile(
    r"\s*(?P<u>inch(?:es)?|in\.|\"|″|ft\.?|feet|foot|yards?|yds?|dm|decimet(?:er|re)s?|km"
    r"|kilomet(?:er|re)s?|µm|um|micromet(?:er|re)s?|%|percent|°|deg(?:rees?)?|rad(?:ians?)?)(?![a-z])"
)
# "x 1,3" -> 1.3: a labelled value whose comma is a decimal point (the comma is replaced in place).
_DECIMAL_COMMA = re.compile(
    r"(?<![a-z0-9_])(?:x|y|z|height)(?![a-z_])"
    + _SEP
    + r"[-+]?\d+(?P<comma>,)(?P<frac>\d+)(?![\d.])(?!\s*,\s*\d)"
)
_TIGHT_COMMA = re.compile(r"\d,\d")
_TIGHT_PAIR = re.compile(r"\(?\s*(?P<a>[-+]?\d+),(?P<b>[-+]?\d+)\s*\)?")
# "(1,3; 0,8; 0,6)": semicolons between the numbers make each comma a decimal point.
_SEMICOLON_LIST = re.compile(r"(?<![\d.,])[-+]?\d+(?:,\d+)?(?:\s*;\s*[-+]?\d+(?:,\d+)?){1,2}(?![\d,])")
_LOOSE_COMMA = re.compile(r"\d\s*,\s+[-+]?\.?\d")
_OBJECTS = ("block", "cube", "cuboid", "object", "box", "brick", "ball", "apple", "item", "puck")
_OBJECT = re.compile(rf"\b({'|'.join(_OBJECTS)})e?s?\b")
_BIN = re.compile(r"\b(?:bin|basket|container)s?\b")
# After the bin word, the words that may stand before the point that places it.
_BIN_LEAD = re.compile(
    r"\b(?:bin|basket|container)s?\b(?P<rest>(?:\s|[=:(]|\b(?:which|that|whose|is|its|the|it|centre|center"
    r"|position|location|located|placed|positioned|standing|stands|sitting|sits|set|centred|centered"
    r"|at|on|in|of|with|to)\b)*)$"
)
_BIN_TAIL = re.compile(r"^\s*(?:in|into|inside)\s+(?:the\s+)?(?:bin|basket|container)s?\b")
# Words that say where the bin is; with no point read after them they are refused.
_BIN_WHERE = re.compile(
    r"\b(?:bin|basket|container)s?\s+(?:(?:which|that)\s+is\s+|is\s+)?"
    r"(?P<w>(?:located|placed|positioned|standing|stands|sitting|sits|set|centred|centered)\b.*"
    r"|at\b.*|on\s+the\s+(?!table\b).*|(?:near|by|next\s+to|beside|behind)\b.*)"
)
_RANDOM = re.compile(r"\brandom(?:ly)?\b|\banywhere\b")
_ON_TABLE = re.compile(r"\bon\s+the\s+table\b|\btable\s+height\b")
_ROOM_WORDS = {
    "lower": "bottom",
    "south": "bottom",
    "upper": "top",
    "north": "top",
    "west": "left",
    "east": "right",
}
_PARTIAL_ROOM = re.compile(
    r"\b(?:bottom|lower|top|upper|south|north|left|right|west|east)(?:most)?\s+(?:room|corner|quadrant|half)\b"
)
_RELATIVE = re.compile(
    r"\b(?P<r>(?:to\s+the\s+)?(?:left|right)\s+(?:of|from)|(?:north|south|east|west)\s+of|in\s+front\s+of"
    r"|behind|next\s+to|near(?:by)?|beside|close\s+to|far\s+from|away\s+from"
    r"|(?:on|at|to|towards?)\s+the\s+(?:left|right|front|back|rear|far|near|edge|side|corner|centre|center"
    r"|middle)\b(?:\s+(?:side|edge|end|half|corner))?(?!\s+of\s+the\s+(?:bin|basket|container)\b)"
    r"|(?:centre|center|middle|edge|side|corner|end)\s+of\s+the\s+table"
    r"|(?:above|below|under|beneath|underneath)\s+(?:the\s+)?(?!table\b)[a-z]+"
    r"|(?:higher|lower|further|farther|closer)\s+than)\b"
)
# Relative words that, right before a point, only mean "at" it.
_APPROX = ("near", "nearby", "close to")

_DEVICE = re.compile(r"\bmicro-?wave\b|\b(?:gas\s+)?knob\b|\bburner\b|\bstove\b|\bgas\b")
_ANGLE = re.compile(rf"(?<![\w.])(?P<v>{_N})\s*(?P<u>°|deg(?:rees?)?\b|rad(?:ians?)?\b)?")
_NOT_ANGLE = re.compile(r"\s*(?P<u>seconds?|secs?|s|minutes?|mins?|%|percent|times|cm|mm)(?![a-z])")
_KITCHEN_ORDER = re.compile(r"\b(?:after|before|once|until|while)\b")

_ROUTE = re.compile(r"\b(?:through|via)\s+the\s+gates?\b|\baround\s+the\s+walls?\b|\balong\s+the\s+maze\b")
_REACH = re.compile(
    r"\b(?:subgoals?|sub-goals?|hops?)\s+(?:of\s+)?"
    r"(?:within|at\s+most|no\s+(?:further|farther|more)\s+than|up\s+to)\s+"
    rf"(?P<v>{_N})\s*(?P<u>{_U})?"
)

# --- roles of points: the words between points are split into clauses at these separators.
_CLAUSE = re.compile(r"[,;!?]|\.(?!\d)|\b(?:then|and|but|before|next|afterwards|after\s+that|so|while)\b")
_FILL = r"(?:\s|[=:(]|\b(?:the|a|an|it|point|position|location|spot|place|coordinates?|at|of|to|in|on|is)\b)"
_TAIL_FILL = r"(?:\s|\b(?:room|corner|cell|quadrant|area|point|position|m|cm|mm)\b)"
_WAY_LEAD = re.compile(
    r"(?P<w>\bvia|\bthrough|\bthru|\bby\s+way\s+of|\bpass(?:es|ed|ing)?(?:\s+(?:through|by|over|via))?"
    r"|\bgo(?:es|ing)?\s+(?:through|by|via)|\bstop(?:s|ping)?(?:\s+off)?\s+(?:at|by|in)"
    r"|\b(?:with|making|make)\s+a\s+stop\s+(?:at|in)|\bvisiting"
    r"|\bafter(?:\s+[a-z]+ing)?(?:\s+(?:through|by|over|via))?"
    r"|\b(?:as\s+)?an?\s+(?:intermediate\s+)?(?:waypoint|stop)(?:\s+(?:at|in|of))?|\bwaypoints?)"
    rf"{_FILL}*$"
)
_WAY_TAIL = re.compile(
    rf"^{_TAIL_FILL}*(?P<w>first|beforehand|on\s+(?:the|its|your)\s+way(?!\s+(?:to|towards)\b)"
    r"|along\s+the\s+way|en\s+route(?!\s+to\b)|as\s+an?\s+(?:intermediate\s+)?(?:waypoint|stop)|in\s+passing)\b"
)
_FIRST = re.compile(r"\b(?P<w>first)\b")
_GOAL_LEAD = re.compile(
    r"(?P<g>\bfinally\b|\blastly\b|\beventually\b|\b(?:in|at)\s+the\s+end\b"
    r"|\bend(?:s|ing)?(?:\s+up)?\s+(?:at|in|on)\b|\bfinish(?:es|ing)?\s+(?:at|in|on)\b|\bfinal\b"
    r"|\bdestination\b|\bgoal\b|\btarget\b|\b(?:on|en)\s+(?:the\s+|its\s+)?(?:way|route)\s+to(?:wards)?\b"
    r"|\bheading\s+(?:to|for)\b|\bleave\s+it\b)"
)
_GOAL_TAIL = re.compile(
    rf"^{_TAIL_FILL}*(?P<g>last|at\s+the\s+end|in\s+the\s+end|finally"
    r"|as\s+(?:the\s+)?(?:final\s+)?(?:goal|destination|target|end\s*point|final\s+position))\b"
)
_START_LEAD = re.compile(
    r"(?P<s>\bfrom|\bstart(?:s|ing)?(?:\s+(?:at|from|in))?|\bbegin(?:s|ning)?(?:\s+(?:at|from|in))?"
    r"|\bpick(?:s|ed|ing)?(?:\s+up)?(?:\s+(?:the\s+[a-z]+|it))?(?:\s+up)?(?:\s+(?:from|at|in))?)"
    rf"{_FILL}*$"
)
_AVOID_LEAD = re.compile(
    r"(?P<n>\bavoid\w*|\bnot|\bnever|\bdon'?t|\bwithout|\baway\s+from|\binstead\s+of|\brather\s+than"
    r"|\bexcept|\bclear\s+of|\bkeep\s+off)\b(?:\s+[a-z]+)?(?:\s+(?:via|through|by|at|to|past|over|near|in|into))?"
    rf"{_FILL}*$"
)
_LIST = re.compile(r"^[\s,&]*(?:and\b)?[\s,]*$")
_ORDER = re.compile(
    r"\b(?:then|next|afterwards?|after\s+that|before|later|subsequently|followed\s+by|finally)\b"
)
_MARKERS = "'via', 'through', 'passing through', 'by way of', 'stopping at', '... first', '... on the way'"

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


def _and(items: Iterable[object]) -> str:
    """1 and 2; 1, 2 and 3."""
    words = [str(i) for i in items]
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} and {words[-1]}"


def _quote(words: str, limit: int = 60) -> str:
    words = " ".join(words.split()).strip(" ,;.")
    return repr(words if len(words) <= limit else words[: limit - 3] + "...")


@dataclass
class _Point:
    """A point being read: each axis holds (value, unit) until the point is complete."""

    start: int
    end: int
    lead: str  # the words since the previous point ("... into the bin at")
    tail: str = ""  # the words up to the next point (" first, then")
    words: str = ""  # the point as written ("x 1.2 y 0.6 z 0.5")
    axes: dict[str, tuple[float, str | None]] = field(default_factory=dict)
    above: float | None = None
    cell: tuple[str, str] | None = None
    room: str | None = None

    def accepts(self, axis: str, gap: str) -> bool:
        """Whether a labelled coordinate still belongs to this point (a repeat starts the next).

        A cell or room takes only a z, and only within its own clause ("cell (2, 8) at z 0.42").
        """
        if self.cell is not None:
            return axis == "z" and "z" not in self.axes and not _CLAUSE.search(gap)
        taken = axis in self.axes or (axis == "z" and self.above is not None)
        return not taken

    def resolve(self) -> dict[str, float]:
        units = {u for _, u in self.axes.values() if u}
        shared = next(iter(units)) if len(units) == 1 else None
        out = {a: v * _scale(u or shared) for a, (v, u) in self.axes.items()}
        if self.above is not None:
            out["z"] = TABLE_HEIGHT + self.above
        return out


def _decimal_commas(text: str) -> str:
    """Decimal commas read as decimals, where they are unambiguous (positions kept).

    "x 1,3" -> "x 1.3" (a labelled value); "(1,3; 0,8; 0,6)" -> "(1.3, 0.8, 0.6)" (semicolons
    between the numbers). Three digits after the comma may be a thousands separator: refused.
    """
    chars = list(text)
    for m in _SEMICOLON_LIST.finditer(text):
        if re.search(r",\d{3}(?!\d)", m.group(0)):
            raise InstructionError(
                f"{_quote(m.group(0))} is ambiguous: the comma may separate thousands or decimals "
                "(write 1300 or 1.3)"
            )
        for i in range(m.start(), m.end()):
            chars[i] = {",": ".", ";": ","}.get(text[i], text[i])
    text = "".join(chars)
    for m in _DECIMAL_COMMA.finditer(text):
        if len(m["frac"]) == 3:
            raise InstructionError(
                f"{_quote(m.group(0))} is ambiguous: the comma may separate thousands or decimals "
                "(write 1300 or 1.3)"
            )
        chars[m.start("comma")] = "."
    return "".join(chars)


def _points(text: str) -> tuple[list[_Point], list[tuple[int, int]]]:
    """Split the instruction into points, in the order they are written, and the spans read."""
    points: list[_Point] = []
    spans: list[tuple[int, int]] = []
    cur: _Point | None = None
    last_end = 0

    def fresh(m: re.Match[str]) -> _Point:
        points.append(_Point(m.start(), m.end(), text[last_end : m.start()]))
        return points[-1]

    for m in _COORD.finditer(text):
        g = m.groupdict()
        gap = text[last_end : m.start()]
        if g["axis"] is not None:
            axis = "z" if g["axis"] == "height" else g["axis"]
            if cur is None or not cur.accepts(axis, gap):
                cur = fresh(m)
            cur.axes[axis] = (float(g["lv"]), g["lu"])
        elif g["above"] is not None:
            if cur is None or not cur.accepts("z", gap):
                cur = fresh(m)
            cur.above = float(g["above"]) * _scale(g["au"])
        elif g["t1"] is not None or g["b1"] is not None:
            if _TIGHT_COMMA.search(m.group(0)) and _LOOSE_COMMA.search(m.group(0)):
                raise InstructionError(
                    f"cannot read {_quote(m.group(0))}: it mixes commas inside numbers with commas "
                    "between them (write decimals with a point: 1.3, not 1,3)"
                )
            pair = _TIGHT_PAIR.fullmatch(m.group(0).strip())
            if pair is not None:
                a, b = pair["a"], pair["b"]
                raise InstructionError(
                    f"{_quote(m.group(0))} is ambiguous: a decimal comma or two numbers "
                    f"(write {a}.{b.lstrip('+-')}, or '{a}, {b}')"
                )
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
            cur = p
        unit = _OTHER_UNIT.match(text, m.end())
        if unit is not None and not any(g[k] for k in ("vert", "cr", "rr", "kr")):
            raise InstructionError(
                f"{unit['u']!r} after {_quote(m.group(0).strip())} is not a unit this reader knows "
                "(give lengths in m, cm or mm)"
            )
        spans.append((m.start(), m.end()))
        last_end = m.end()
        points[-1].end = m.end()
    for i, p in enumerate(points):
        p.tail = text[p.end : points[i + 1].start if i + 1 < len(points) else len(text)]
        p.words = text[p.start : p.end]
    return points, spans


def _unread(text: str, spans: list[tuple[int, int]], task: str) -> None:
    """Refuse numbers and position words that no point used (nothing is dropped silently)."""
    chars = list(text)
    for s, e in spans:
        chars[s:e] = " " * (e - s)
    rest = "".join(chars)
    starts = sorted(s for s, _ in spans)

    def phrase(s: int, e: int) -> str:
        while s > 0 and rest[s - 1].isalnum():
            s -= 1
        stop = next((b for b in starts if b >= e), len(text))
        cut = _CLAUSE.search(rest, e, stop)
        return text[s : cut.start() if cut else stop]

    for m in _NUMBER.finditer(rest):
        words = phrase(m.start(), m.end())
        hint = " (write decimals with a point: 1.3, not 1,3)" if _TIGHT_COMMA.search(words) else ""
        raise InstructionError(
            f"the words {_quote(words)} could not be read as a position{hint}: give positions as "
            "'x 1.30 y 0.80 z 0.60' or '(1.30, 0.80, 0.60)'"
            + (", cells as 'cell (2, 8)', rooms as 'bottom right room'" if task == "maze" else "")
        )
    if task == "maze":
        m = _PARTIAL_ROOM.search(rest)
        if m is not None:
            raise InstructionError(
                f"{_quote(m.group(0))} is not a room of the maze: the rooms are bottom left, "
                "bottom right, top left and top right"
            )
    for m in _RELATIVE.finditer(rest):
        nxt = next((b for b in starts if b >= m.end()), None)
        if m["r"] in _APPROX and nxt is not None and re.fullmatch(f"{_FILL}*", rest[m.end() : nxt]):
            continue  # "near x 1.3 y 0.8 z 0.6": at that point
        raise InstructionError(
            f"the words {_quote(phrase(m.start(), m.end()))} could not be read as a position: "
            "relative positions are not understood; give the position itself, e.g. 'x 1.30 y 0.80'"
        )


def _is_bin_point(p: _Point) -> bool:
    """The point the words naming the bin introduce ("into the bin at", "container located at"),
    or a point without a height followed by them ("at (1.25, 0.85) in the bin")."""
    if _waypoint_mark(p) is not None:
        return False
    if _BIN_LEAD.search(_lead_clause(p)):
        return True
    if not _BIN_TAIL.match(_tail_clause(p)):
        return False
    if "z" in p.axes or p.above is not None:
        raise InstructionError(
            f"cannot tell whether {_quote(p.words)} places the bin or is a waypoint "
            "before it: say 'the bin at x ... y ...' for the bin, 'via ...' for a waypoint"
        )
    return True


def _lead_clause(p: _Point) -> str:
    return _CLAUSE.split(p.lead)[-1]


def _tail_clause(p: _Point) -> str:
    return _CLAUSE.split(p.tail)[0]


def _waypoint_mark(p: _Point, first_point: bool = False) -> str | None:
    lead, tail = _lead_clause(p), _tail_clause(p)
    m = _WAY_LEAD.search(lead) or _WAY_TAIL.search(tail)
    if m is None and (first_point or _CLAUSE.search(p.lead)):
        # "first go to A, then ...": a "first" right after the previous point is that one's.
        m = _FIRST.search(lead)
    return m["w"] if m else None


def _goal_mark(p: _Point) -> str | None:
    m = _GOAL_LEAD.search(_lead_clause(p)) or _GOAL_TAIL.search(_tail_clause(p))
    return m["g"] if m else None


def _refuse_start_or_avoid(p: _Point, n: int, task: str) -> None:
    lead = _lead_clause(p)
    m = _AVOID_LEAD.search(lead)
    if m is not None:
        raise InstructionError(
            f"position {n} is one to avoid ({m['n']!r}): the reward can only ask for positions to reach"
        )
    m = _START_LEAD.search(lead)
    if m is not None:
        what = "the gripper" if task == "maze" else "the object"
        raise InstructionError(
            f"position {n} is a start position ({' '.join(m['s'].split())!r}): {what} starts where the "
            "environment puts it; give only the positions to reach"
        )


def _roles(points: list[_Point], text: str, task: str) -> tuple[int, list[int]]:
    """The index of the final goal and those of the waypoints (in written order).

    The words around each point say its role (see the module docstring); where they cannot
    tell the goal apart, the instruction is refused rather than guessed.
    """
    way: list[str | None] = []
    goal: list[str | None] = []
    for i, p in enumerate(points):
        _refuse_start_or_avoid(p, i + 1, task)
        w = _waypoint_mark(p, first_point=i == 0)
        if w is None and i and way[i - 1] is not None and _LIST.match(p.lead):
            w = way[i - 1]  # "via A and B": B is a waypoint too
        g = _goal_mark(p)
        if w is not None and g is not None:
            raise InstructionError(
                f"position {i + 1} is marked both as a waypoint ({w!r}) and as the goal ({g!r})"
            )
        way.append(w)
        goal.append(g)
    goals = [i for i, g in enumerate(goal) if g is not None]
    if len(goals) > 1:
        raise InstructionError(
            f"positions {_and(i + 1 for i in goals)} are each marked as the goal "
            f"({', '.join(repr(goal[i]) for i in goals)}); only one can be"
        )
    if goals:
        g = goals[0]
    else:
        free = [i for i, w in enumerate(way) if w is None]
        if not free:
            which = "the position is" if len(points) == 1 else "every position is"
            raise InstructionError(
                f"{which} marked as a waypoint ({', '.join(sorted({repr(w) for w in way}))}) and none "
                "as the goal: say where to end, e.g. 'hold it at x 1.40 y 0.90 z 0.60 via ...'"
            )
        if len(free) > 1 and not _ORDER.search(text, points[free[-2]].end, points[free[-1]].start):
            raise InstructionError(
                f"cannot tell which of positions {_and(i + 1 for i in free)} is the goal: "
                f"mark the waypoints ({_MARKERS}) or order the positions with 'then'"
            )
        g = free[-1]
    return g, [i for i in range(len(points)) if i != g]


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


def _blank(text: str, pattern: re.Pattern[str]) -> tuple[str, list[re.Match[str]]]:
    """``text`` with every match of ``pattern`` replaced by spaces (positions kept), and the matches."""
    found = list(pattern.finditer(text))
    chars = list(text)
    for m in found:
        chars[m.start() : m.end()] = " " * (m.end() - m.start())
    return "".join(chars), found


def _where(p: _Point) -> str:
    assert p.cell is not None
    return f"the {p.room.replace('_', ' ')} room" if p.room else f"cell ({p.cell[0]}, {p.cell[1]})"


def _no_cells(points: list[_Point], task: str) -> None:
    for i, p in enumerate(points):
        if p.cell is not None:
            raise InstructionError(
                f"position {i + 1} is {_where(p)}: rooms and cells belong to the maze, the {task} task needs "
                "coordinates (e.g. 'x 1.30 y 0.80')"
            )


def _describe_maze(text: str) -> list[str]:
    text, reaches = _blank(text, _REACH)  # its number is no coordinate
    text, routes = _blank(text, _ROUTE)  # a route word, not a point
    text = _decimal_commas(text)
    points, spans = _points(text)
    _unread(text, spans, "maze")
    if not points:
        raise InstructionError(
            "found no maze target in the instruction (a room such as 'bottom right room', "
            "'cell (2, 8)', 'row 2 column 8' or 'x 1.40 y 0.90')"
        )
    goal, waypoints = _roles(points, text, "maze")
    lines = ["Object: gripper"]
    notes = []
    for i in [*waypoints, goal]:
        p = points[i]
        key = "Final" if i == goal else "Waypoint"
        if p.cell is not None:
            lines.append(f"{key}: cell (row {p.cell[0]}, column {p.cell[1]})")
            z = p.resolve().get("z")
            if z is not None and abs(z - TABLE_HEIGHT) > 1e-9:
                notes.append(
                    f"Note: z {_f(z)} of {_where(p)} is ignored: a maze cell is at table height "
                    f"({_f(TABLE_HEIGHT)}), where the gripper stays"
                )
        else:
            lines.append(f"{key}: {_xyz(p, i + 1, TABLE_HEIGHT)}")
    if points[goal].room:
        lines.append(f"Room: {points[goal].room}")
    if routes:
        lines.append(f"Route: {_ROUTE_LINE}")
    if reaches:
        reach = reaches[-1]
        lines.append(f"Subgoal reach: {_f(float(reach['v']) * _scale(reach['u']))} m")
    return [*lines, *notes]


def _describe_pick_place(text: str) -> list[str]:
    text = _decimal_commas(text)
    points, spans = _points(text)
    _unread(text, spans, "pick_place")
    _no_cells(points, "pick_place")
    if not points:
        raise InstructionError("found no target position in the instruction (e.g. 'x 1.30 y 0.80 z 0.60')")
    goal, waypoints = _roles(points, text, "pick_place")
    default_z = TABLE_HEIGHT if _ON_TABLE.search(text) else None
    lines = [f"Object: {_object(text)}"]
    for i in [*waypoints, goal]:
        key = "Final" if i == goal else "Waypoint"
        lines.append(f"{key}: {_xyz(points[i], i + 1, default_z)}")
    return lines


def _describe_bin(text: str) -> list[str]:
    if not _BIN.search(text):
        raise InstructionError("the instruction does not mention the bin")
    text = _decimal_commas(text)
    points, spans = _points(text)
    _unread(text, spans, "bin")
    _no_cells(points, "bin")
    lines = [f"Object: {_object(text)}"]
    bin_line = "Bin: random position on the table"
    waypoints, notes = [], []
    placed = False
    for i, p in enumerate(points):
        n = i + 1
        if _is_bin_point(p):
            if placed:
                raise InstructionError("the instruction places the bin twice")
            placed = True
            v = p.resolve()
            if "x" not in v or "y" not in v:
                raise InstructionError("the bin position needs both x and y")
            bin_line = f"Bin: (x, y) = ({_f(v['x'])}, {_f(v['y'])}) m"
            if "z" in v:
                notes.append(
                    f"Note: z {_f(v['z'])} of the bin position is ignored: the bin stands on the table "
                    f"(a block rests in it at z {_f(BIN_REST_Z)})"
                )
            continue
        _refuse_start_or_avoid(p, n, "bin")
        g = _goal_mark(p)
        if g is not None:
            raise InstructionError(
                f"position {n} is marked as the goal ({g!r}), but in the bin task the block ends in the "
                "bin: place the bin there ('the bin at x ... y ...') or make it a waypoint"
            )
        waypoints.append(f"Waypoint: {_xyz(p, n, None)}")
    if not placed:
        m = _BIN_WHERE.search(text)
        if m is not None and not _RANDOM.search(m["w"]):
            raise InstructionError(
                f"the words {_quote(m['w'])} could not be read as the bin position: give x and y "
                "(e.g. 'the bin at x 1.20 y 0.70'), or leave the bin out to place it at random"
            )
    return [*lines, bin_line, *waypoints, *notes]


def _angle(m: re.Match[str]) -> float:
    raw = m.group("v")
    v = float(raw)
    if m.group("u") and not m.group("u").startswith("rad"):
        v = math.radians(v)
    # Unsigned amounts open the door / turn the knob: towards negative joint values.
    return -v if raw[0] not in "+-" else v


def _outside_parentheses(text: str, pos: int) -> bool:
    return text.count("(", 0, pos) <= text.count(")", 0, pos)


def _describe_kitchen(text: str) -> list[str]:
    for m in re.finditer(r"(?<![\d.])\d+,\d+", text):
        if _outside_parentheses(text, m.start()):
            raise InstructionError(
                f"{m.group(0)!r} is ambiguous: a decimal comma or two numbers (write 0.75, or '0, 75')"
            )
    mentions = [
        (m.start(), m.end(), "microwave" if "micro" in m.group(0) else "knob") for m in _DEVICE.finditer(text)
    ]
    steps = [m for i, m in enumerate(mentions) if i == 0 or m[2] != mentions[i - 1][2]]
    if not steps:
        raise InstructionError("the instruction mentions neither the microwave nor the gas knob")
    early = _ANGLE.search(text, 0, steps[0][0])
    if early is not None:
        raise InstructionError(
            f"the number {early.group(0).strip()!r} comes before any device: say it after the microwave "
            "or the knob it is for"
        )
    if len(steps) > 1:
        # "first" may close the first step ("open the microwave first, then ..."), not a later one.
        order = _KITCHEN_ORDER.search(text) or _FIRST.search(text, steps[1][0])
        if order is not None:
            raise InstructionError(
                f"the order word {order.group(0)!r} is not understood: write the steps in the order "
                "they are to be done, joined by 'then'"
            )
    lines = []
    for i, (_, end, device) in enumerate(steps):
        stop = steps[i + 1][0] if i + 1 < len(steps) else len(text)
        # The verb stands before the device word ("close the microwave") or after it ("knob off").
        window = text[steps[i - 1][1] if i else 0 : stop]
        found = list(_ANGLE.finditer(text, end, stop))
        for m in found:
            unit = _NOT_ANGLE.match(text, m.end())
            if not m["u"] and unit is not None:
                raise InstructionError(
                    f"{m.group(0).strip() + ' ' + unit['u']!r} is not an angle or a position of the "
                    "microwave or the knob (give radians, degrees, or the knob's slide in m)"
                )
        nums = [_angle(m) for m in found]
        takes = 1 if device == "microwave" else 2
        if len(nums) > takes:
            extra = ", ".join(repr(m.group(0).strip()) for m in found[takes:])
            raise InstructionError(
                f"the {'microwave' if device == 'microwave' else 'gas knob'} takes "
                f"{'one number' if takes == 1 else 'at most two numbers'}; cannot use {extra}"
            )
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
            if key in ("Object", "Room", "Note"):
                continue
            if key == "Refuse":
                raise InstructionError(f"the instruction was refused: {value}")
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
