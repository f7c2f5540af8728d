"""Dataclass <-> standard message conversions of the topic contract (std/geometry/sensor/diagnostic).

Every ``from_*`` checks what a foreign publisher could get wrong (labels, sizes, encodings,
non-finite numbers) and raises ValueError with the reason, so a node reports bad input
instead of acting on it.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, TransformStamped, TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray, Header, String
from visualization_msgs.msg import Marker, MarkerArray

try:
    from tf2_msgs.msg import TFMessage
except ImportError as e:  # no ros-jazzy wheel has it: the set-up builds it (docs/ros.md)
    raise ImportError(
        "tf2_msgs is not installed: `bash scripts/build_tf2_msgs.sh .venv/bin/python` builds it into "
        "the virtual environment (make does it), or source a ROS 2 Jazzy install"
    ) from e

from lgr2_msgs_py import data
from lgr2_msgs_py.names import COMMAND_LABELS, DEPTH_ENCODING, FINGER_LABELS, STATUS_EVENT_KEY


def stamp(ns: int) -> Time:
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def stamp_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def header(ns: int, frame_id: str) -> Header:
    return Header(stamp=stamp(ns), frame_id=frame_id)


def _finite(values: np.ndarray, what: str) -> np.ndarray:
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{what} contains NaN or inf: {values.tolist()}")
    return values


# -- poses and points --------------------------------------------------------------------
def pose_to_msg(p: data.Pose) -> PoseStamped:
    m = PoseStamped(header=header(p.stamp_ns, p.frame_id))
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p.position)
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in p.orientation)
    return m


def pose_from_msg(m: PoseStamped, check: bool = True) -> data.Pose:
    pos = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
    q = m.pose.orientation
    quat = np.array([q.x, q.y, q.z, q.w])
    if check:
        _finite(pos, "pose position")
        _finite(quat, "pose orientation")
    return data.Pose(stamp_ns(m.header.stamp), pos, quat, m.header.frame_id)


def point_to_msg(p: data.Point) -> PointStamped:
    m = PointStamped(header=header(p.stamp_ns, p.frame_id))
    m.point.x, m.point.y, m.point.z = (float(v) for v in p.point)
    return m


def point_from_msg(m: PointStamped) -> data.Point:
    pt = _finite(np.array([m.point.x, m.point.y, m.point.z]), "point")
    return data.Point(stamp_ns(m.header.stamp), pt, m.header.frame_id)


# -- command and gripper state (labelled JointState) -------------------------------------
def command_to_msg(c: data.Command) -> JointState:
    return JointState(
        header=header(c.stamp_ns, c.frame_id),
        name=list(COMMAND_LABELS),
        position=[float(v) for v in c.action],
    )


def command_from_msg(m: JointState) -> data.Command:
    """The command; NaN entries are kept (the receiver's guard decides), wrong labels are not."""
    if tuple(m.name) != COMMAND_LABELS or len(m.position) != len(COMMAND_LABELS):
        raise ValueError(
            f"command must name {list(COMMAND_LABELS)} with 4 positions, got names "
            f"{list(m.name)} and {len(m.position)} positions"
        )
    return data.Command(stamp_ns(m.header.stamp), np.array(m.position, dtype=float), m.header.frame_id)


def gripper_state_to_msg(g: data.GripperState) -> JointState:
    return JointState(
        header=header(g.stamp_ns, ""), name=list(FINGER_LABELS), position=[float(v) for v in g.fingers]
    )


def gripper_state_from_msg(m: JointState) -> data.GripperState:
    if tuple(m.name) != FINGER_LABELS or len(m.position) != 2:
        raise ValueError(f"gripper state must name {list(FINGER_LABELS)}, got {list(m.name)}")
    return data.GripperState(stamp_ns(m.header.stamp), _finite(np.array(m.position, dtype=float), "fingers"))


# -- joint space (the kitchen): named joints and a free body ---------------------------
def joints_to_msg(j: data.Joints) -> JointState:
    return JointState(
        header=header(j.stamp_ns, ""),
        name=list(j.names),
        position=[float(v) for v in j.position],
        velocity=[float(v) for v in j.velocity],
    )


def joints_from_msg(m: JointState, expected: tuple[str, ...], check: bool = True) -> data.Joints:
    """The ``expected`` joints, in that order, from a JointState naming them in any order (a driver
    may publish more joints); every one needs a position and a velocity. ``check=False`` passes
    NaN on (the receiver's guard decides), as ``pose_from_msg`` does."""
    got = list(m.name)
    if len(m.position) != len(got) or len(m.velocity) != len(got):
        raise ValueError(
            f"joint state must give a position and a velocity per name: {len(got)} names, "
            f"{len(m.position)} positions, {len(m.velocity)} velocities"
        )
    missing = [n for n in expected if n not in got]
    if missing:
        raise ValueError(f"joint state lacks {missing} (it names {got})")
    idx = [got.index(n) for n in expected]
    pos, vel = np.array(m.position, dtype=float)[idx], np.array(m.velocity, dtype=float)[idx]
    if check:
        _finite(pos, "joint positions")
        _finite(vel, "joint velocities")
    return data.Joints(stamp_ns(m.header.stamp), tuple(expected), pos, vel)


def body_to_msg(b: data.BodyState) -> Odometry:
    m = Odometry(header=header(b.stamp_ns, b.frame_id), child_frame_id=b.child_frame_id)
    p, o = m.pose.pose.position, m.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in b.position)
    o.x, o.y, o.z, o.w = (float(v) for v in b.orientation)
    lin, ang = m.twist.twist.linear, m.twist.twist.angular
    lin.x, lin.y, lin.z = (float(v) for v in b.linear)
    ang.x, ang.y, ang.z = (float(v) for v in b.angular)
    return m


def body_from_msg(m: Odometry, check: bool = True) -> data.BodyState:
    p, o = m.pose.pose.position, m.pose.pose.orientation
    lin, ang = m.twist.twist.linear, m.twist.twist.angular
    values = [
        np.array([p.x, p.y, p.z]),
        np.array([o.x, o.y, o.z, o.w]),
        np.array([lin.x, lin.y, lin.z]),
        np.array([ang.x, ang.y, ang.z]),
    ]
    if check:
        kinds = ("position", "orientation", "linear velocity", "angular velocity")
        for v, what in zip(values, kinds, strict=True):
            _finite(v, f"body {what}")
    return data.BodyState(stamp_ns(m.header.stamp), *values, m.header.frame_id, m.child_frame_id)


# -- the standard arm command: MoveIt Servo's twist, a forward command controller's gripper ---
def twist_to_msg(t: data.Twist) -> TwistStamped:
    m = TwistStamped(header=header(t.stamp_ns, t.frame_id))
    m.twist.linear.x, m.twist.linear.y, m.twist.linear.z = (float(v) for v in t.linear)
    m.twist.angular.x, m.twist.angular.y, m.twist.angular.z = (float(v) for v in t.angular)
    return m


def twist_from_msg(m: TwistStamped) -> data.Twist:
    lin, ang = m.twist.linear, m.twist.angular
    return data.Twist(
        stamp_ns(m.header.stamp),
        _finite(np.array([lin.x, lin.y, lin.z]), "twist linear velocity"),
        m.header.frame_id,
        _finite(np.array([ang.x, ang.y, ang.z]), "twist angular velocity"),
    )


def gripper_command_to_msg(grip: float) -> Float64MultiArray:
    """The gripper's one command value (-1 closed .. +1 open), as forward_command_controller takes it."""
    return Float64MultiArray(data=[float(grip)])


def gripper_command_from_msg(m: Float64MultiArray) -> float:
    values = list(m.data)
    if len(values) != 1:
        raise ValueError(f"gripper command must hold one value (-1 closed .. +1 open), got {values}")
    return float(_finite(np.array(values, dtype=float), "gripper command")[0])


# -- status ------------------------------------------------------------------------------
def status_to_msg(s: data.Status) -> DiagnosticArray:
    values = [KeyValue(key=STATUS_EVENT_KEY, value=s.event)]
    values += [KeyValue(key=str(k), value=str(v)) for k, v in s.values.items()]
    st = DiagnosticStatus(
        level=bytes([s.level]), name=s.node, message=s.message, hardware_id="lgr2", values=values
    )
    return DiagnosticArray(header=header(s.stamp_ns, ""), status=[st])


def status_from_msg(m: DiagnosticArray) -> list[data.Status]:
    out = []
    for st in m.status:
        kv = {v.key: v.value for v in st.values}
        event = kv.pop(STATUS_EVENT_KEY, "")
        level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
        out.append(data.Status(st.name, event, st.message, level, kv, stamp_ns(m.header.stamp)))
    return out


# -- diagnostics (/diagnostics) ---------------------------------------------------------
def diagnostics_to_msg(parts: list[data.Diagnostic], stamp_ns: int) -> DiagnosticArray:
    """One DiagnosticStatus per part, in the diagnostic_updater convention."""
    return DiagnosticArray(
        header=header(stamp_ns, ""),
        status=[
            DiagnosticStatus(
                level=bytes([p.level]),
                name=p.name,
                message=p.message,
                hardware_id=p.hardware_id,
                values=[KeyValue(key=str(k), value=str(v)) for k, v in p.values.items()],
            )
            for p in parts
        ],
    )


def diagnostics_from_msg(m: DiagnosticArray) -> list[data.Diagnostic]:
    out = []
    for st in m.status:
        level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
        values = {v.key: v.value for v in st.values}
        out.append(data.Diagnostic(st.name, level, st.message, st.hardware_id, values))
    return out


# -- strings -----------------------------------------------------------------------------
def string_msg(text: str) -> String:
    return String(data=text)


def clock_msg(ns: int) -> Clock:
    return Clock(clock=stamp(ns))


# -- camera ------------------------------------------------------------------------------
def color_to_msg(img: data.Image) -> Image:
    px = np.ascontiguousarray(img.pixels, dtype=np.uint8)
    if px.ndim != 3 or px.shape[2] != 3:
        raise ValueError(f"colour image must be (H, W, 3) uint8, got {px.shape}")
    h, w = px.shape[:2]
    return Image(
        header=header(img.stamp_ns, img.frame_id),
        height=h,
        width=w,
        encoding="rgb8",
        is_bigendian=0,
        step=3 * w,
        data=px.tobytes(),
    )


def depth_to_msg(img: data.Image) -> Image:
    px = np.ascontiguousarray(img.pixels, dtype=np.uint16)
    if px.ndim != 2:
        raise ValueError(f"depth image must be (H, W) uint16 millimetres, got {px.shape}")
    h, w = px.shape
    return Image(
        header=header(img.stamp_ns, img.frame_id),
        height=h,
        width=w,
        encoding=DEPTH_ENCODING,
        is_bigendian=0,
        step=2 * w,
        data=px.tobytes(),
    )


def image_from_msg(m: Image) -> data.Image:
    """rgb8/bgr8 -> (H, W, 3) rgb uint8; 16UC1 -> (H, W) uint16 mm; 32FC1 (metres) -> uint16 mm."""
    h, w = m.height, m.width
    buf = np.frombuffer(bytes(m.data), dtype=np.uint8)
    if m.encoding in ("rgb8", "bgr8"):
        rows = buf.reshape(h, m.step)[:, : 3 * w].reshape(h, w, 3)
        px = rows[..., ::-1] if m.encoding == "bgr8" else rows
    elif m.encoding in ("16UC1", "mono16"):
        px = buf.reshape(h, m.step).view("<u2" if not m.is_bigendian else ">u2")[:, :w].astype(np.uint16)
    elif m.encoding == "32FC1":
        metres = buf.reshape(h, m.step).view("<f4" if not m.is_bigendian else ">f4")[:, :w]
        px = np.where(np.isfinite(metres), np.round(metres * 1000.0), 0).clip(0, 65535).astype(np.uint16)
    else:
        raise ValueError(f"unsupported image encoding {m.encoding!r} (rgb8, bgr8, 16UC1, 32FC1)")
    return data.Image(stamp_ns(m.header.stamp), np.ascontiguousarray(px), m.header.frame_id)


def intrinsics_to_msg(i: data.Intrinsics) -> CameraInfo:
    k = [i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0]
    p = [i.fx, 0.0, i.cx, 0.0, 0.0, i.fy, i.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return CameraInfo(
        header=header(i.stamp_ns, i.frame_id),
        width=i.width,
        height=i.height,
        distortion_model="plumb_bob",
        d=[0.0] * 5,
        k=k,
        r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p=p,
    )


def intrinsics_from_msg(m: CameraInfo) -> data.Intrinsics:
    k = list(m.k)
    if len(k) != 9 or not all(math.isfinite(v) for v in k) or k[0] <= 0 or k[4] <= 0:
        raise ValueError(f"camera_info has no valid K matrix: {k}")
    return data.Intrinsics(
        stamp_ns(m.header.stamp), int(m.width), int(m.height), k[0], k[4], k[2], k[5], m.header.frame_id
    )


# -- markers (/lgr2/markers) ------------------------------------------------------------
# ``lgr2_ros.graph.markers.Marker`` values (read by attribute, so this package does not import
# the graph): kind and action in words, tuples of floats.
MARKER_KINDS = {"cube": Marker.CUBE, "sphere": Marker.SPHERE, "line_strip": Marker.LINE_STRIP}
MARKER_ACTIONS = {"add": Marker.ADD, "delete": Marker.DELETE, "delete_all": Marker.DELETEALL}


def marker_to_msg(m) -> Marker:
    """One visualization_msgs/Marker of a ``graph.markers.Marker``; lifetime 0 (until replaced)."""
    if m.kind not in MARKER_KINDS or m.action not in MARKER_ACTIONS:
        raise ValueError(
            f"marker kind {m.kind!r} / action {m.action!r}: kinds {list(MARKER_KINDS)}, "
            f"actions {list(MARKER_ACTIONS)}"
        )
    msg = Marker(header=header(m.stamp_ns, m.frame_id), ns=m.ns, id=int(m.id))
    msg.type, msg.action = MARKER_KINDS[m.kind], MARKER_ACTIONS[m.action]
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(v) for v in m.position)
    o.x, o.y, o.z, o.w = (float(v) for v in m.orientation)
    msg.scale.x, msg.scale.y, msg.scale.z = (float(v) for v in m.scale)
    c = msg.color
    c.r, c.g, c.b, c.a = (float(v) for v in m.color)
    pts = []
    for x, y, z in m.points:
        q = type(p)()
        q.x, q.y, q.z = float(x), float(y), float(z)
        pts.append(q)
    msg.points = pts
    return msg


def marker_fields(msg: Marker) -> dict:
    """The fields of ``graph.markers.Marker`` from a message (``Marker(**marker_fields(msg))``)."""
    kinds = {v: k for k, v in MARKER_KINDS.items()}
    actions = {v: k for k, v in MARKER_ACTIONS.items()}
    if msg.type not in kinds or msg.action not in actions:
        raise ValueError(f"marker type {msg.type} / action {msg.action} is not one lgr2 publishes")
    p, o, s, c = msg.pose.position, msg.pose.orientation, msg.scale, msg.color
    return {
        "ns": msg.ns,
        "id": int(msg.id),
        "kind": kinds[msg.type],
        "action": actions[msg.action],
        "position": (p.x, p.y, p.z),
        "orientation": (o.x, o.y, o.z, o.w),
        "scale": (s.x, s.y, s.z),
        "color": (c.r, c.g, c.b, c.a),
        "points": tuple((q.x, q.y, q.z) for q in msg.points),
        "frame_id": msg.header.frame_id,
        "stamp_ns": stamp_ns(msg.header.stamp),
    }


def markers_to_msg(markers) -> MarkerArray:
    return MarkerArray(markers=[marker_to_msg(m) for m in markers])


def markers_from_msg(msg: MarkerArray) -> list[dict]:
    return [marker_fields(m) for m in msg.markers]


# -- transforms (/tf, /tf_static) ------------------------------------------------------
# ``lgr2_ros.graph.tf_tree.Transform`` values (read by attribute, as the markers): parent and
# child frame, translation (3,), rotation xyzw (4,), stamp. Transform(**fields) checks them.
def transform_to_msg(t) -> TransformStamped:
    m = TransformStamped(header=header(t.stamp_ns, t.parent), child_frame_id=t.child)
    tr, r = m.transform.translation, m.transform.rotation
    tr.x, tr.y, tr.z = (float(v) for v in t.translation)
    r.x, r.y, r.z, r.w = (float(v) for v in t.rotation)
    return m


def move_transform(m: TransformStamped, stamp_ns: int, translation: np.ndarray) -> None:
    """A new stamp and translation in place: a per-tick TFMessage built once and moved like this
    costs a fifth of a new one (17 against 85 us of CPU to build and publish, AMD EPYC, load ~16)."""
    m.header.stamp = stamp(stamp_ns)
    t = m.transform.translation
    t.x, t.y, t.z = np.asarray(translation, dtype=float).tolist()


def transform_fields(m: TransformStamped) -> dict:
    """The fields of ``graph.tf_tree.Transform`` from a message (``Transform(**transform_fields(m))``)."""
    tr, r = m.transform.translation, m.transform.rotation
    return {
        "parent": m.header.frame_id,
        "child": m.child_frame_id,
        "translation": np.array([tr.x, tr.y, tr.z]),
        "rotation": np.array([r.x, r.y, r.z, r.w]),
        "stamp_ns": stamp_ns(m.header.stamp),
    }


def tf_to_msg(transforms) -> TFMessage:
    return TFMessage(transforms=[transform_to_msg(t) for t in transforms])


def tf_from_msg(m: TFMessage) -> list[dict]:
    return [transform_fields(t) for t in m.transforms]


def message_class(type_name: str) -> type:
    """The rclpy message class of a ROS 2 type name such as ``sensor_msgs/msg/Image``."""
    import importlib

    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
