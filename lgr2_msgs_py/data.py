"""Plain dataclasses of the topic contract (no ROS imports); ``convert`` maps them to messages.

Times are integer nanoseconds (``stamp_ns``) so that stamps compare exactly: the lockstep
bridge and the controller pair a command with the state tick it answers by equal stamps.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lgr2_msgs_py.names import WORLD_FRAME

JSON_VERSION = 1


@dataclass(frozen=True)
class Pose:
    stamp_ns: int
    position: np.ndarray  # (3,) metres
    orientation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))  # xyzw
    frame_id: str = WORLD_FRAME


@dataclass(frozen=True)
class Point:
    stamp_ns: int
    point: np.ndarray  # (3,)
    frame_id: str = WORLD_FRAME


@dataclass(frozen=True)
class Command:
    """The paper's 4-d action; ``stamp_ns`` is the stamp of the state tick it answers."""

    stamp_ns: int
    action: np.ndarray  # (4,) [dx, dy, dz, grip] in [-1, 1]
    frame_id: str = ""  # names.WATCHDOG_FRAME for the watchdog's stops


@dataclass(frozen=True)
class Twist:
    """A Cartesian velocity command (MoveIt Servo's ``speed_units``) in ``frame_id``'s axes."""

    stamp_ns: int
    linear: np.ndarray  # (3,) m/s
    frame_id: str
    angular: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) rad/s


@dataclass(frozen=True)
class GripperState:
    stamp_ns: int
    fingers: np.ndarray  # (2,) finger openings in metres


@dataclass(frozen=True)
class Joints:
    """Named joint positions and velocities of one tick (sensor_msgs/JointState)."""

    stamp_ns: int
    names: tuple[str, ...]
    position: np.ndarray  # (n,) rad for hinges, m for slides
    velocity: np.ndarray  # (n,) rad/s, m/s


@dataclass(frozen=True)
class BodyState:
    """A free body's pose and velocity of one tick (nav_msgs/Odometry): ``linear`` in ``frame_id``'s
    axes and ``angular`` in the body's own (``child_frame_id``), as MuJoCo's free joints give them."""

    stamp_ns: int
    position: np.ndarray  # (3,) m
    orientation: np.ndarray  # (4,) xyzw
    linear: np.ndarray  # (3,) m/s
    angular: np.ndarray  # (3,) rad/s
    frame_id: str = WORLD_FRAME
    child_frame_id: str = ""


@dataclass(frozen=True)
class Status:
    """One event on /lgr2/status: who (node), what (event), a sentence, and key/values."""

    node: str
    event: str
    message: str = ""
    level: int = 0  # diagnostic_msgs/DiagnosticStatus: 0 OK, 1 WARN, 2 ERROR
    values: dict[str, str] = field(default_factory=dict)
    stamp_ns: int = 0


@dataclass(frozen=True)
class Image:
    stamp_ns: int
    pixels: np.ndarray  # (H, W, 3) uint8 rgb8, or (H, W) uint16 16UC1 depth in mm
    frame_id: str


@dataclass(frozen=True)
class Intrinsics:
    stamp_ns: int
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    frame_id: str

    @property
    def k(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def dump_json(kind: str, payload: dict[str, Any]) -> str:
    """Versioned JSON for String topics: {"kind": ..., "version": 1, ...payload}."""
    return json.dumps({"kind": kind, "version": JSON_VERSION, **payload}, sort_keys=True)


def load_json(kind: str, text: str) -> dict[str, Any]:
    """Parse versioned JSON of ``kind``; ValueError saying what is wrong otherwise."""
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{kind}: not JSON ({e})") from None
    if not isinstance(d, dict) or d.get("kind") != kind:
        raise ValueError(f"expected a {kind!r} JSON object, got {text[:80]!r}")
    if d.get("version") != JSON_VERSION:
        raise ValueError(f"{kind}: version {d.get('version')!r}, this code reads {JSON_VERSION}")
    return d


# diagnostic_msgs/DiagnosticStatus levels
OK, WARN, ERROR, STALE = 0, 1, 2, 3


@dataclass(frozen=True)
class Diagnostic:
    """One DiagnosticStatus on /diagnostics: ``name`` is "<node>: <part>", ``hardware_id`` the node."""

    name: str
    level: int  # OK, WARN, ERROR or STALE
    message: str
    hardware_id: str
    values: dict[str, str] = field(default_factory=dict)
