"""State ticks and the observation a policy sees, rebuilt from the state topics.

A *tick* is one state update at the control rate. The arm's topics of one tick carry the
same stamp; ``TickAssembler`` emits a ``Snapshot`` once every required topic has arrived
with that stamp, so a consumer never mixes the gripper of tick t with the block of t-1
(topics arrive in any order). ``ObservationBuilder`` rebuilds the task's observation
exactly as the environment lays it out; velocities come from finite differences of the
poses (what a real arm and a camera give), or a fixed value (the paper's hardware trick).

The kitchen's state is in joint space: the arm's joints (/joint_states), the Cartesian target
its controller holds, the kitchen's device joints and the kettle, each with the measured
velocities the topics carry (as the environment's observation has them, sensor noise included).

Perceived poses come at the camera rate. ``latest`` joins the newest one to each tick (realtime
and hardware: the camera runs beside the arm); ``framed`` waits, on a tick that has a camera
frame (``CameraSchedule``), for the pose stamped with that tick and joins the newest one to the
other ticks (lockstep: the policy acts on the frame of its own tick, as a real camera at a lower
rate would give it).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from lgr2_msgs_py.names import KITCHEN_DEVICE_JOINTS
from lgr2_ros.world.maze_layout import MazeLayout
from lgr2_ros.world.tasks import KITCHEN_GOAL_JOINTS, TASKS

GRAPH_TASKS = tuple(t.name for t in TASKS.values() if t.on_graph)


@dataclass(frozen=True)
class Snapshot:
    stamp_ns: int
    ee: np.ndarray  # (3,)
    fingers: np.ndarray | None = None  # (2,)
    object_pos: np.ndarray | None = None  # (3,)
    object_quat: np.ndarray | None = None  # (4,) xyzw
    bin_pos: np.ndarray | None = None  # (3,)
    # the kitchen: arm joints, the Cartesian target, object qpos / qvel in the env's layout
    robot_q: np.ndarray | None = None  # (9,)
    robot_v: np.ndarray | None = None  # (9,)
    ee_target: np.ndarray | None = None  # (3,)
    object_q: np.ndarray | None = None  # (21,) device joints (14), kettle xyz + wxyz
    object_v: np.ndarray | None = None  # (20,) device joints (14), kettle linear + angular


# The goal joints' places among the kitchen's device joints (and so in ``Snapshot.object_q``).
KITCHEN_GOAL_INDEX = np.array([KITCHEN_DEVICE_JOINTS.index(j) for j in KITCHEN_GOAL_JOINTS])
N_DEVICES = len(KITCHEN_DEVICE_JOINTS)


def kitchen_objects(
    device_q: np.ndarray,
    device_v: np.ndarray,
    kettle: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """The env's object qpos (21) and qvel (20) of the device joints and the kettle's
    (position, xyzw orientation, linear, angular velocity); MuJoCo's free joint is xyz + wxyz."""
    pos, (x, y, z, w), lin, ang = (np.asarray(v, dtype=float) for v in kettle)
    q = np.concatenate([device_q, pos, [w, x, y, z]])
    return q, np.concatenate([device_v, lin, ang])


def split_kitchen_objects(
    object_q: np.ndarray, object_v: np.ndarray
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """``kitchen_objects`` inverted: device q, device v and the kettle (what the topics carry)."""
    n = N_DEVICES
    w, x, y, z = object_q[n + 3 : n + 7]
    kettle = (
        object_q[n : n + 3].copy(),
        np.array([x, y, z, w]),
        object_v[n : n + 3].copy(),
        object_v[n + 3 :].copy(),
    )
    return object_q[:n].copy(), object_v[:n].copy(), kettle


def required_inputs(task: str) -> tuple[str, ...]:
    """The per-tick inputs a task's observation needs."""
    check_task(task)
    if task == "maze":
        return ("ee",)
    if task == "kitchen":
        return ("ee", "ee_target", "joints", "devices", "kettle")
    if task == "bin":
        return ("ee", "fingers", "object", "bin")
    return ("ee", "fingers", "object")


def check_task(task: str) -> None:
    if task not in GRAPH_TASKS:
        raise ValueError(
            f"task {task!r} does not run on the ROS graph yet; tasks are {', '.join(GRAPH_TASKS)}"
        )


PERCEPTION_SYNCS = ("latest", "stamp")


def camera_period_ticks(tick_s: float, camera_rate_hz: float) -> int:
    """State ticks from one camera frame to the next: the sim bridge's rule, a frame every
    ``round(tick rate / camera rate)`` ticks (at least every tick); 0 for no camera."""
    if not camera_rate_hz > 0:
        return 0
    return max(1, round((1.0 / tick_s) / camera_rate_hz))


class CameraSchedule:
    """Which state ticks carry a camera frame: every ``period_ticks``-th tick of an episode,
    counted from its first tick (the sim bridge renders at step 0, p, 2p, ...).

    With a period of 1 every tick has a frame. With a longer one the episode's first stamp must
    be known (``start``, from /lgr2/episode); until then no tick is taken to have one, so a tick
    never waits for a frame that is not coming.
    """

    def __init__(self, period_ticks: int, tick_ns: int) -> None:
        if period_ticks < 1 or tick_ns < 1:
            raise ValueError(
                f"a camera schedule needs a period >= 1 tick and a tick >= 1 ns, got {period_ticks}, "
                f"{tick_ns}"
            )
        self.period_ns = period_ticks * tick_ns
        self.period_ticks = period_ticks
        self.start_ns: int | None = None

    def start(self, stamp_ns: int) -> None:
        self.start_ns = int(stamp_ns)

    def has_frame(self, stamp_ns: int) -> bool:
        if self.period_ticks == 1:
            return True
        if self.start_ns is None or stamp_ns < self.start_ns:
            return False
        return (stamp_ns - self.start_ns) % self.period_ns == 0


class TickAssembler:
    """Collects per-topic values by stamp; emits one Snapshot per stamp when all are in.

    ``synced`` inputs must carry the tick's stamp; ``latest`` inputs (perceived poses at
    the camera rate) join with whatever value arrived last. ``framed`` inputs (perceived poses
    in lockstep) must carry the tick's stamp on a tick that has a camera frame by ``schedule``,
    and join with the newest one not after the tick on the others.
    """

    FRAMES_KEPT = 16  # framed values kept per input (ticks wait for at most one frame each)

    def __init__(
        self,
        synced: tuple[str, ...],
        latest: tuple[str, ...] = (),
        framed: tuple[str, ...] = (),
        schedule: CameraSchedule | None = None,
    ) -> None:
        if framed and schedule is None:
            raise ValueError(f"framed inputs {framed} need a camera schedule")
        self.synced, self.latest, self.framed, self.schedule = synced, latest, framed, schedule
        self._pending: dict[int, dict[str, object]] = {}
        self._latest: dict[str, object] = {}
        self._frames: dict[str, dict[int, object]] = {n: {} for n in framed}
        self.last_stamp = -1

    def add(self, name: str, stamp_ns: int, value: object) -> Snapshot | None:
        if name in self.latest:
            self._latest[name] = value
            return None
        if name in self.framed:
            return self._add_frame(name, stamp_ns, value)
        if name not in self.synced or stamp_ns < self.last_stamp:
            return None  # an input this task does not use, or an old tick
        # (the newest tick again is a re-send: emitted again, consumers answer it again)
        self._pending.setdefault(stamp_ns, {})[name] = value
        return self._complete(stamp_ns)

    def start_episode(self, stamp_ns: int) -> Snapshot | None:
        """A new episode's first tick: the camera schedule restarts there and framed values
        of before it (the block was elsewhere) are forgotten; a tick that was waiting for a
        frame the new schedule does not give completes now."""
        if self.schedule is not None:
            self.schedule.start(stamp_ns)
        for frames in self._frames.values():
            for old in [s for s in frames if s < stamp_ns]:
                del frames[old]
        return self._complete_any()

    def reset(self) -> None:
        """Forget pending ticks (after a reset the stamps jump, old halves never complete)."""
        self._pending.clear()

    def _add_frame(self, name: str, stamp_ns: int, value: object) -> Snapshot | None:
        start = None if self.schedule is None else self.schedule.start_ns
        if start is not None and stamp_ns < start:
            return None  # of an episode before this one
        frames = self._frames[name]
        frames[stamp_ns] = value
        for old in sorted(frames)[: -self.FRAMES_KEPT]:
            del frames[old]
        return self._complete_any()

    def _framed_value(self, name: str, stamp_ns: int) -> object | None:
        frames = self._frames[name]
        if self.schedule is not None and self.schedule.has_frame(stamp_ns):
            return frames.get(stamp_ns)
        before = [s for s in frames if s <= stamp_ns]
        return frames[max(before)] if before else None

    def _complete_any(self) -> Snapshot | None:
        """The newest pending tick that is complete now (older pending ticks are dropped)."""
        for stamp in sorted(self._pending, reverse=True):
            snap = self._complete(stamp)
            if snap is not None:
                return snap
        return None

    def _complete(self, stamp_ns: int) -> Snapshot | None:
        slot = self._pending.get(stamp_ns)
        if slot is None or len(slot) < len(self.synced) or any(n not in self._latest for n in self.latest):
            return None
        framed = {}
        for name in self.framed:
            value = self._framed_value(name, stamp_ns)
            if value is None:
                return None
            framed[name] = value
        del self._pending[stamp_ns]
        for old in [s for s in self._pending if s < stamp_ns]:
            del self._pending[old]
        self.last_stamp = stamp_ns
        return self._snapshot(stamp_ns, {**self._latest, **framed, **slot})

    @staticmethod
    def _snapshot(stamp_ns: int, v: dict[str, object]) -> Snapshot:
        obj = v.get("object")
        if "devices" in v:
            (robot_q, robot_v), (dev_q, dev_v) = v["joints"], v["devices"]
            object_q, object_v = kitchen_objects(dev_q, dev_v, v["kettle"])
            return Snapshot(
                stamp_ns=stamp_ns,
                ee=np.asarray(v["ee"], dtype=float),
                robot_q=np.asarray(robot_q, dtype=float),
                robot_v=np.asarray(robot_v, dtype=float),
                ee_target=np.asarray(v["ee_target"], dtype=float),
                object_q=object_q,
                object_v=object_v,
            )
        return Snapshot(
            stamp_ns=stamp_ns,
            ee=np.asarray(v["ee"], dtype=float),
            fingers=None if v.get("fingers") is None else np.asarray(v["fingers"], dtype=float),
            object_pos=None if obj is None else np.asarray(obj[0], dtype=float),
            object_quat=None if obj is None else np.asarray(obj[1], dtype=float),
            bin_pos=None if v.get("bin") is None else np.asarray(v["bin"], dtype=float),
        )


def _quat_angular_velocity(q0: np.ndarray, q1: np.ndarray, dt: float) -> np.ndarray:
    """Body-frame angular velocity (as MuJoCo's free-joint qvel) turning xyzw q0 into q1 in dt."""
    x0, y0, z0, w0 = q0
    # q0^-1 * q1 (Hamilton product, xyzw)
    x1, y1, z1, w1 = q1
    cx, cy, cz, cw = -x0, -y0, -z0, w0
    rx = cw * x1 + cx * w1 + cy * z1 - cz * y1
    ry = cw * y1 - cx * z1 + cy * w1 + cz * x1
    rz = cw * z1 + cx * y1 - cy * x1 + cz * w1
    rw = cw * w1 - cx * x1 - cy * y1 - cz * z1
    if rw < 0:
        rx, ry, rz, rw = -rx, -ry, -rz, -rw
    v = np.array([rx, ry, rz])
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return np.zeros(3)
    angle = 2.0 * np.arctan2(s, rw)
    return v / s * angle / dt


class ObservationBuilder:
    """The environment's observation dict of a Snapshot and a desired goal.

    ``fixed_velocity``: when not None, every velocity entry is this constant instead of a
    finite difference (the paper feeds small fixed velocities on hardware, where
    differentiated poses are noisy).
    """

    def __init__(
        self, task: str, layout: MazeLayout | None = None, fixed_velocity: float | None = None
    ) -> None:
        check_task(task)
        self.task = task
        self.layout = layout
        self.fixed_velocity = fixed_velocity
        self._prev: Snapshot | None = None

    def reset(self) -> None:
        self._prev = None

    def achieved(self, s: Snapshot) -> np.ndarray:
        if self.task in ("maze", "reach"):
            return s.ee.copy()
        if self.task == "kitchen":
            if s.object_q is None:
                raise ValueError("task kitchen needs the device joints (/lgr2/kitchen/devices)")
            return s.object_q[KITCHEN_GOAL_INDEX].copy()
        if s.object_pos is None:
            raise ValueError(f"task {self.task} needs the object pose")
        return s.object_pos.copy()

    def _velocities(self, s: Snapshot) -> np.ndarray:
        """[block linear (3), block angular (3), gripper (3)] as in the env's observation."""
        if self.fixed_velocity is not None:
            return np.full(9, float(self.fixed_velocity))
        p = self._prev
        if p is None or p.object_pos is None or s.stamp_ns <= p.stamp_ns:
            return np.zeros(9)
        dt = (s.stamp_ns - p.stamp_ns) * 1e-9
        lin = (s.object_pos - p.object_pos) / dt
        ang = _quat_angular_velocity(p.object_quat, s.object_quat, dt)
        grip = (s.ee - p.ee) / dt
        return np.concatenate([lin, ang, grip])

    def _kitchen(self, s: Snapshot) -> np.ndarray:
        """[ee, ee target, robot q, robot v, object q, object v]: the kitchen env's layout."""
        parts = (s.ee_target, s.robot_q, s.robot_v, s.object_q, s.object_v)
        if any(p is None for p in parts):
            raise ValueError("task kitchen needs the joint states, the ee target, the devices and the kettle")
        robot_v, object_v = s.robot_v, s.object_v
        if self.fixed_velocity is not None:
            robot_v = np.full(robot_v.shape, float(self.fixed_velocity))
            object_v = np.full(object_v.shape, float(self.fixed_velocity))
        return np.concatenate([s.ee, s.ee_target, s.robot_q, robot_v, s.object_q, object_v])

    def build(self, s: Snapshot, desired_goal: np.ndarray) -> dict[str, np.ndarray]:
        """Observation dict; a new stamp advances the finite-difference memory."""
        goal = np.asarray(desired_goal, dtype=float)
        if self.task == "maze":
            if self.layout is None:
                raise ValueError("the maze observation needs the maze layout (/lgr2/maze_layout)")
            obs = np.concatenate([s.ee, self.layout.grid.reshape(-1).astype(np.float64)])
        elif self.task == "kitchen":
            obs = self._kitchen(s)
        else:
            if s.object_pos is None or s.fingers is None:
                raise ValueError(f"task {self.task} needs the object pose and the finger state")
            vel = self._velocities(s)
            obs = np.concatenate([s.ee, s.object_pos, s.object_pos - s.ee, s.fingers, vel])
            if self.task == "bin":
                if s.bin_pos is None:
                    raise ValueError("task bin needs the bin pose")
                obs = np.concatenate([obs, s.bin_pos])
        if self._prev is None or s.stamp_ns > self._prev.stamp_ns:
            self._prev = s
        return {"observation": obs, "achieved_goal": self.achieved(s), "desired_goal": goal.copy()}


_ARRAY_FIELDS = tuple(f.name for f in dataclasses.fields(Snapshot) if f.name != "stamp_ns")


def snapshot_is_finite(s: Snapshot) -> bool:
    """Every array the snapshot has is finite. Per tick on the control path, so it reads the
    fields in place (``dataclasses.astuple`` deep-copies each array: ~70 us a tick)."""
    for name in _ARRAY_FIELDS:
        v = getattr(s, name)
        if v is not None and not np.isfinite(v).all():
            return False
    return True
