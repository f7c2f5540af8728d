"""The graph's TF tree without ROS: transforms, their composition, and the frames the sim broadcasts.

Frames (REP 105 names where ROS has them, REP 103 axes: x forward, y left, z up; optical
frames z forward, x right, y down):

- ``world``: the Fetch world frame every pose topic of the contract is in.
- ``base_frame`` (``base_link``): the arm's base. The sim has no arm, only a Cartesian
  gripper, so its base stands where Fetch's ``base_link`` stands in gymnasium-robotics' Fetch
  tasks at reset (``SIM_BASE_IN_WORLD``), axes parallel to ``world``.
- ``tool_frame`` (``tool0``): the grip point between the fingertips, which /lgr2/ee_pose gives
  in ``world``; axes parallel to the base (the sim's gripper translates only, and
  /lgr2/ee_pose carries the same identity orientation).
- ``camera_color_optical_frame``: the colour camera, the pose /lgr2/camera_pose gives.

sim_bridge broadcasts world -> base and base -> camera on /tf_static and base -> tool on /tf
at every tick (stamped with the tick); consumers compose them back with ``TfTree``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from lgr2_msgs_py.names import OPTICAL_FRAME, WORLD_FRAME

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
# Fetch's base_link at a reset of its tasks: robot.xml puts it at (0.2869, 0.2641, 0) and the
# tasks' initial slide joints move it by (0.405, 0.48, 0).
SIM_BASE_IN_WORLD = np.array([0.6919, 0.7441, 0.0])


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product a * b of xyzw quaternions (b's rotation first, then a's)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v rotated by the unit xyzw quaternion q."""
    u, w = q[:3], q[3]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return np.array([-q[0], -q[1], -q[2], q[3]])


def _frame(name: object, what: str) -> str:
    if not isinstance(name, str) or not name.strip() or name.startswith("/"):
        raise ValueError(f"{what} must be a frame name without a leading '/' (tf2), got {name!r}")
    return name


@dataclass(frozen=True)
class Transform:
    """The pose of ``child`` in ``parent`` (a geometry_msgs/TransformStamped), rotation normalized.

    ``translation``: the child's origin in the parent's axes (m); ``rotation``: xyzw, the
    child's axes in the parent's. Non-finite numbers, a zero quaternion, an empty frame or a
    frame that is its own parent raise ValueError with the reason.
    """

    parent: str
    child: str
    translation: np.ndarray
    rotation: np.ndarray = field(default_factory=IDENTITY.copy)
    stamp_ns: int = 0

    def __post_init__(self) -> None:
        _frame(self.parent, "parent frame")
        _frame(self.child, "child frame")
        if self.parent == self.child:
            raise ValueError(f"transform from {self.parent!r} to itself")
        t = np.asarray(self.translation, dtype=float).reshape(-1)
        q = np.asarray(self.rotation, dtype=float).reshape(-1)
        if t.shape != (3,) or q.shape != (4,):
            raise ValueError(f"{self.parent} -> {self.child}: translation needs 3 numbers, rotation 4 (xyzw)")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise ValueError(f"{self.parent} -> {self.child}: NaN or inf in {t.tolist()} {q.tolist()}")
        n = float(np.linalg.norm(q))
        if n < 1e-9:
            raise ValueError(f"{self.parent} -> {self.child}: zero quaternion")
        object.__setattr__(self, "translation", t)
        object.__setattr__(self, "rotation", q / n)

    def apply(self, point: np.ndarray) -> np.ndarray:
        """A point given in ``child`` expressed in ``parent``."""
        return quat_rotate(self.rotation, np.asarray(point, dtype=float)) + self.translation

    def inverse(self) -> Transform:
        q = quat_conjugate(self.rotation)
        return Transform(self.child, self.parent, -quat_rotate(q, self.translation), q, self.stamp_ns)

    def then(self, other: Transform) -> Transform:
        """parent -> other.child: ``other`` continues this transform from its child on."""
        if other.parent != self.child:
            raise ValueError(
                f"cannot chain {self.parent} -> {self.child} with {other.parent} -> {other.child}"
            )
        return Transform(
            self.parent,
            other.child,
            self.apply(other.translation),
            quat_multiply(self.rotation, other.rotation),
            max(self.stamp_ns, other.stamp_ns),
        )


class TfTree:
    """A frame tree of the latest transform of each edge (static and per tick alike), as tf2 has it.

    Every frame has one parent: a transform that gives a frame a second parent, or closes a
    loop, is refused with the reason (a foreign publisher's mistake that would otherwise
    change the tree silently).
    """

    def __init__(self) -> None:
        self._parent_edge: dict[str, Transform] = {}  # child -> transform from its parent

    def add(self, transforms: Iterable[Transform]) -> None:
        for t in transforms:
            old = self._parent_edge.get(t.child)
            if old is not None and old.parent != t.parent:
                raise ValueError(
                    f"frame {t.child!r} already has the parent {old.parent!r}; a transform names {t.parent!r}"
                )
            if old is None and t.child in self._ancestors(t.parent):
                raise ValueError(f"{t.parent} -> {t.child} closes a loop in the TF tree")
            self._parent_edge[t.child] = t

    def frames(self) -> set[str]:
        return set(self._parent_edge) | {t.parent for t in self._parent_edge.values()}

    def _ancestors(self, frame: str) -> list[str]:
        """frame, its parent, ... up to the root."""
        out = [frame]
        while out[-1] in self._parent_edge:
            out.append(self._parent_edge[out[-1]].parent)
        return out

    def _from_root(self, frame: str) -> Transform | None:
        """root -> frame (None for a root)."""
        chain = None
        for f in reversed(self._ancestors(frame)[:-1]):
            edge = self._parent_edge[f]
            chain = edge if chain is None else chain.then(edge)
        return chain

    def lookup(self, target: str, source: str) -> Transform:
        """target -> source: the pose of ``source`` in ``target`` (tf2's lookupTransform(target, source)).

        LookupError names what is missing when the two frames are not connected.
        """
        if target == source:
            raise ValueError(f"lookup of {target!r} in itself")
        up_t, up_s = self._ancestors(target), self._ancestors(source)
        if up_t[-1] != up_s[-1]:
            known = ", ".join(sorted(self.frames())) or "none"
            raise LookupError(f"no TF path from {target!r} to {source!r} (frames known: {known})")
        root_s, root_t = self._from_root(source), self._from_root(target)
        if root_t is None:
            return root_s
        if root_s is None:
            return root_t.inverse()
        return root_t.inverse().then(root_s)


@dataclass(frozen=True)
class SimFrames:
    """What sim_bridge broadcasts: the static transforms of an episode and the tool's per tick.

    The base's axes are the world's, so the tool's pose in the base is a plain offset.
    """

    base_frame: str
    tool_frame: str
    base_in_world: np.ndarray = field(default_factory=SIM_BASE_IN_WORLD.copy)

    def __post_init__(self) -> None:
        chosen = {_frame(self.base_frame, "base_frame"), _frame(self.tool_frame, "tool_frame")}
        taken = {WORLD_FRAME, OPTICAL_FRAME}
        if len(chosen) < 2 or chosen & taken:
            raise ValueError(
                f"base_frame {self.base_frame!r} and tool_frame {self.tool_frame!r} must differ "
                f"from each other and from {sorted(taken)}"
            )

    def static(
        self, camera_position: np.ndarray, camera_rotation: np.ndarray, stamp_ns: int
    ) -> list[Transform]:
        """world -> base and base -> camera optical frame (given the camera's pose in the world)."""
        world_base = Transform(WORLD_FRAME, self.base_frame, self.base_in_world, IDENTITY, stamp_ns)
        world_camera = Transform(WORLD_FRAME, OPTICAL_FRAME, camera_position, camera_rotation, stamp_ns)
        return [world_base, world_base.inverse().then(world_camera)]

    def tool(self, ee_position: np.ndarray, stamp_ns: int) -> Transform:
        """base -> tool at a tick, from the gripper's position in the world."""
        return Transform(self.base_frame, self.tool_frame, self.tool_offset(ee_position), IDENTITY, stamp_ns)

    def tool_offset(self, ee_position: np.ndarray) -> np.ndarray:
        """The translation of ``tool`` alone (a tick's cost: the bridge moves one message with it)."""
        return np.asarray(ee_position, dtype=float) - self.base_in_world


class FramePoses:
    """The pose of ``frame`` in ``fixed`` at each of its transforms (one per /tf stamp), in order.

    A transform of ``frame`` that the tree cannot yet join to ``fixed`` (the latched static
    transforms not heard yet) waits, the newest ``keep`` of them, until it can.
    """

    def __init__(self, fixed: str, frame: str, keep: int = 16) -> None:
        self.fixed, self.frame = _frame(fixed, "fixed frame"), _frame(frame, "frame")
        if fixed == frame:
            raise ValueError(f"the pose of {frame!r} in itself")
        self.tree = TfTree()
        self._waiting: deque[Transform] = deque(maxlen=keep)

    def add(self, transforms: Iterable[Transform]) -> list[Transform]:
        """Adds transforms; returns fixed -> frame of each transform of ``frame`` now joined, oldest first."""
        transforms = list(transforms)
        self.tree.add(transforms)
        self._waiting.extend(t for t in transforms if t.child == self.frame)
        out = []
        while self._waiting:
            t = self._waiting[0]
            if t.parent == self.fixed:
                out.append(t)
            else:
                try:
                    up = self.tree.lookup(self.fixed, t.parent)
                except LookupError:
                    break
                joined = up.then(t)  # at the time of the frame's own transform, not a later static one
                out.append(
                    Transform(joined.parent, joined.child, joined.translation, joined.rotation, t.stamp_ns)
                )
            self._waiting.popleft()
        return out


EXTRINSICS_SOURCES = ("tf", "topic", "param")


class CameraExtrinsics:
    """The camera's pose in the world from the chosen source, or the next one while it has none.

    ``tf``: world -> the image's frame in the TF tree, then the pose topic, then the parameter;
    ``topic``: the pose topic (/lgr2/camera_pose), then the parameter; ``param``: the parameter
    only (it must be given).
    """

    def __init__(self, source: str, param: Transform | None = None) -> None:
        if source not in EXTRINSICS_SOURCES:
            raise ValueError(
                f"extrinsics_source must be one of {', '.join(EXTRINSICS_SOURCES)}, got {source!r}"
            )
        if source == "param" and param is None:
            raise ValueError("extrinsics_source param needs extrinsics [x, y, z, qx, qy, qz, qw]")
        self.order = EXTRINSICS_SOURCES[EXTRINSICS_SOURCES.index(source) :]
        self.tree = TfTree()
        self.param = param
        self.topic: Transform | None = None

    def add_tf(self, transforms: Iterable[Transform]) -> None:
        self.tree.add(transforms)

    def set_topic(self, position: np.ndarray, orientation: np.ndarray, frame: str = OPTICAL_FRAME) -> None:
        self.topic = Transform(WORLD_FRAME, frame, position, orientation)

    def pose(self, frame: str) -> tuple[str, Transform] | None:
        """(the source used, world -> ``frame``), or None while no source in order has it."""
        for source in self.order:
            if source == "tf":
                try:
                    return "tf", self.tree.lookup(WORLD_FRAME, frame)
                except LookupError:
                    continue
            found = self.topic if source == "topic" else self.param
            if found is not None:
                return source, found
        return None
