"""A constant-velocity Kalman filter over the perceived block position, stepped at every state tick.

Why: raw detections come at the camera rate, late (the image is processed while the graph ticks
on), noisy, and not at all once the gripper hides the block. The filter

* predicts at every state tick (``tick``), not only on camera frames, so a consumer joining the
  latest perceived pose to its tick gets a current estimate, and ``estimate(lead_s)`` forecasts
  ``lead_s`` ahead (a consumer answers the next tick with what was published on this one);
* takes a late detection (``measure`` with the image's stamp, older than the newest tick) at the
  tick it belongs to and replays the ticks since (they are kept, ``TrackerConfig.history``);
* while the fingers are closed on the block near the estimate, moves the block with the gripper
  at the offset it last had (``attached``): detections, when there are any, correct that offset;
* rejects a detection whose innovation fails the chi-square gate, and restarts from the
  detections after ``reinit_after`` rejections in a row (the block was knocked away or dropped);
* reports the 3 x 3 position covariance of every estimate.

Positions are world metres, stamps nanoseconds; no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lgr2_ros.world import workspace as ws

OUTCOMES = ("accepted", "rejected", "initialised", "too_old")  # what became of a detection


@dataclass(frozen=True)
class TrackerConfig:
    """Noise model and thresholds; the defaults are the sim camera's measured error model."""

    meas_sigma: float = 0.004  # m per axis, detection noise with the gripper away from the block
    meas_sigma_near: float = 0.008  # m per axis, within near_radius of the gripper (partly hidden)
    near_radius: float = 0.06  # m
    accel_sigma: float = 0.05  # m/s^2, white-noise acceleration of a free block, gripper away
    accel_sigma_near: float = 3.0  # m/s^2, with the gripper within near_radius (it may push it)
    attached_sigma: float = 0.01  # m/sqrt(s), random walk of the grasp offset
    init_sigma: float = 0.01  # m, position spread after (re)initialisation
    init_vel_sigma: float = 0.1  # m/s, velocity spread after (re)initialisation
    gate: float = 16.27  # chi-square, 3 dof, p = 0.001: a detection beyond is an outlier
    reinit_after: int = 2  # rejected detections in a row that restart the filter on the detection
    grasp_opening: tuple[float, float] = (2 * ws.BLOCK_HALF - 0.008, 2 * ws.BLOCK_HALF + 0.004)
    grasp_radius: float = 0.03  # m, estimate to gripper for "the fingers are closed on the block"
    coast_s: float = 0.1  # s without a detection (not held) after which the block is taken to rest
    history: int = 64  # ticks kept for late detections (2.6 s at 25 Hz)
    pending: int = 8  # detections newer than the newest tick kept until their tick comes

    def __post_init__(self) -> None:
        positive = ("meas_sigma", "meas_sigma_near", "accel_sigma", "accel_sigma_near", "init_sigma")
        positive += ("init_vel_sigma", "gate")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"TrackerConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("attached_sigma", "near_radius", "grasp_radius", "coast_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"TrackerConfig.{name} must be >= 0, got {getattr(self, name)}")
        if self.reinit_after < 1 or self.history < 2 or self.pending < 0:
            raise ValueError("TrackerConfig: reinit_after >= 1, history >= 2 and pending >= 0 are needed")
        lo, hi = self.grasp_opening
        if not 0 <= lo < hi:
            raise ValueError(f"TrackerConfig.grasp_opening must be 0 <= lo < hi, got {self.grasp_opening}")


@dataclass(frozen=True)
class Estimate:
    """The block at ``stamp_ns``: position, velocity, position covariance, and how it was made."""

    stamp_ns: int
    position: np.ndarray  # (3,) m
    velocity: np.ndarray  # (3,) m/s
    covariance: np.ndarray  # (3, 3) m^2
    attached: bool  # moved with the gripper (the fingers closed on it)
    age_s: float  # since the last accepted detection


@dataclass
class _State:
    x: np.ndarray  # [p (3), v (3)]
    p: np.ndarray  # 6 x 6
    attached: bool = False
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))  # block - gripper, when attached
    rejections: int = 0
    last_update_ns: int = 0

    def copy(self) -> _State:
        x, p, o = self.x.copy(), self.p.copy(), self.offset.copy()
        return _State(x, p, self.attached, o, self.rejections, self.last_update_ns)


@dataclass
class _Tick:
    stamp_ns: int
    ee: np.ndarray
    fingers: np.ndarray
    detections: list[np.ndarray] = field(default_factory=list)
    outcomes: list[str] = field(default_factory=list)  # of each detection, at the last replay
    state: _State | None = None  # after this tick's prediction and detections


class BlockTracker:
    """The filter; feed it ``tick`` (state) and ``measure`` (detections) in arrival order."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self._ticks: list[_Tick] = []
        self._pending: list[tuple[int, np.ndarray]] = []
        self._retired = dict.fromkeys(OUTCOMES, 0)  # outcomes of ticks no longer kept

    def reset(self) -> None:
        """Forget the block (a new episode: it is somewhere else)."""
        self._retire(len(self._ticks))
        self._pending.clear()

    @property
    def counts(self) -> dict[str, int]:
        """How many detections were accepted, rejected, started the filter or came too late."""
        out = dict(self._retired)
        for t in self._ticks:
            for o in t.outcomes:
                out[o] += 1
        return out

    def _retire(self, n: int) -> None:
        for t in self._ticks[:n]:
            for o in t.outcomes:
                self._retired[o] += 1
        del self._ticks[:n]

    @property
    def initialised(self) -> bool:
        return bool(self._ticks) and self._ticks[-1].state is not None

    # -- inputs --------------------------------------------------------------------------------
    def tick(self, stamp_ns: int, ee: np.ndarray, fingers: np.ndarray) -> None:
        """A state tick: gripper position and finger openings of ``stamp_ns``. A repeated or older
        stamp is ignored (a re-sent tick); the filter predicts to it and applies pending detections."""
        ee, fingers = _finite("ee", ee, 3), _finite("fingers", fingers, 2)
        if self._ticks and stamp_ns <= self._ticks[-1].stamp_ns:
            return
        t = _Tick(int(stamp_ns), ee, fingers)
        self._ticks.append(t)
        self._retire(max(0, len(self._ticks) - self.config.history))
        due = [d for d in self._pending if d[0] <= stamp_ns]
        self._pending = [d for d in self._pending if d[0] > stamp_ns]
        for stamp, z in due:
            self._nearest_tick(stamp).detections.append(z)
        self._replay(len(self._ticks) - 1)

    def measure(self, stamp_ns: int, position: np.ndarray) -> str:
        """A detection of the block stamped with its image; returns what became of it:
        ``applied`` (at its tick; gated there), ``pending`` (its tick has not come yet) or
        ``too_old`` (older than the kept ticks)."""
        z = _finite("position", position, 3)
        if not self._ticks or stamp_ns > self._ticks[-1].stamp_ns:
            self._pending.append((int(stamp_ns), z))
            if len(self._pending) > self.config.pending:
                self._retired["too_old"] += len(self._pending) - self.config.pending
                self._pending = self._pending[len(self._pending) - self.config.pending :]
            return "pending"
        if stamp_ns < self._ticks[0].stamp_ns:
            self._retired["too_old"] += 1
            return "too_old"
        tick = self._nearest_tick(int(stamp_ns))
        tick.detections.append(z)
        self._replay(self._ticks.index(tick))
        return "applied"

    # -- output --------------------------------------------------------------------------------
    def estimate(self, lead_s: float = 0.0) -> Estimate | None:
        """The block at the newest tick plus ``lead_s``; None before the first detection. A held
        block is forecast with the gripper's velocity; a free one stays where it is (its velocity,
        from sparse noisy detections of a block that stops when let go, forecasts worse than none)."""
        if not self.initialised:
            return None
        tick = self._ticks[-1]
        s = tick.state
        assert s is not None
        ahead = lead_s if s.attached else 0.0
        pos, vel = s.x[:3] + s.x[3:] * ahead, s.x[3:].copy()
        # the spread of a forecast with an uncertain velocity (held: correlated with the position)
        cross = ahead * (s.p[:3, 3:] + s.p[3:, :3])
        p = s.p[:3, :3] + cross + lead_s**2 * s.p[3:, 3:]
        age = (tick.stamp_ns - s.last_update_ns) * 1e-9 + lead_s
        return Estimate(tick.stamp_ns + round(lead_s * 1e9), pos, vel, (p + p.T) / 2, s.attached, age)

    # -- the filter ----------------------------------------------------------------------------
    def _nearest_tick(self, stamp_ns: int) -> _Tick:
        return min(self._ticks, key=lambda t: abs(t.stamp_ns - stamp_ns))

    def _replay(self, start: int) -> None:
        """Recompute the states from tick ``start`` on (its predecessor's state is kept)."""
        prev = self._ticks[start - 1] if start > 0 else None
        state = prev.state.copy() if prev is not None and prev.state is not None else None
        for i in range(start, len(self._ticks)):
            t = self._ticks[i]
            if state is not None and prev is not None:
                self._predict(state, prev, t)
            t.outcomes = []
            for z in t.detections:
                if state is None:
                    state = self._initial(z, t.stamp_ns)
                    t.outcomes.append("initialised")
                else:
                    t.outcomes.append(self._update(state, t, z))
            t.state = None if state is None else state.copy()
            prev = t

    def _initial(self, z: np.ndarray, stamp_ns: int) -> _State:
        c = self.config
        p = np.diag([c.init_sigma**2] * 3 + [c.init_vel_sigma**2] * 3)
        return _State(np.concatenate([z, np.zeros(3)]), p, last_update_ns=stamp_ns)

    def _closed(self, fingers: np.ndarray) -> bool:
        lo, hi = self.config.grasp_opening
        return lo <= float(np.sum(fingers)) <= hi

    def _predict(self, s: _State, prev: _Tick, t: _Tick) -> None:
        c = self.config
        dt = (t.stamp_ns - prev.stamp_ns) * 1e-9
        near = float(np.linalg.norm(s.x[:3] - prev.ee)) <= c.grasp_radius
        if not s.attached and near and self._closed(t.fingers):
            s.attached, s.offset = True, s.x[:3] - prev.ee  # grasped: it goes with the gripper now
        if s.attached and self._closed(t.fingers):
            s.x = np.concatenate([t.ee + s.offset, (t.ee - prev.ee) / dt])
            s.p[:3, :3] += np.eye(3) * c.attached_sigma**2 * dt
            s.p[:3, 3:] = s.p[3:, :3] = 0.0
            s.p[3:, 3:] = np.eye(3) * (c.attached_sigma / dt) ** 2
            return
        if s.attached:  # released or slipped: it stops with the fingers, somewhere near
            s.attached, s.x[3:] = False, 0.0
            s.p[:3, :3] += np.eye(3) * c.meas_sigma_near**2
        if (t.stamp_ns - s.last_update_ns) * 1e-9 > c.coast_s:
            s.x[3:] = 0.0  # unseen for a while: it has come to rest, most likely on the table
        f = np.eye(6)
        f[:3, 3:] = np.eye(3) * dt
        near = float(np.linalg.norm(s.x[:3] - t.ee)) < c.near_radius
        accel = c.accel_sigma_near if near else c.accel_sigma
        q1 = np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]]) * accel**2
        s.x = f @ s.x
        s.p = f @ s.p @ f.T + np.kron(q1, np.eye(3))
        if s.x[2] < ws.WORK_Z:  # resting on the table, not falling through it
            s.x[2], s.x[5] = ws.WORK_Z, max(0.0, s.x[5])

    def _update(self, s: _State, t: _Tick, z: np.ndarray) -> str:
        c = self.config
        near = float(np.linalg.norm(z - t.ee)) < c.near_radius
        r = np.eye(3) * (c.meas_sigma_near if near else c.meas_sigma) ** 2
        y = z - s.x[:3]
        sm = s.p[:3, :3] + r
        d2 = float(y @ np.linalg.solve(sm, y))
        if d2 > c.gate:
            s.rejections += 1
            if s.rejections < c.reinit_after and not s.attached:
                return "rejected"  # one stray detection (held: the block is not where it is carried)
            fresh = self._initial(z, t.stamp_ns)
            s.x, s.p, s.attached, s.rejections, s.last_update_ns = fresh.x, fresh.p, False, 0, t.stamp_ns
            return "initialised"
        k = s.p[:, :3] @ np.linalg.inv(sm)
        s.x = s.x + k @ y
        s.p = (np.eye(6) - k @ np.hstack([np.eye(3), np.zeros((3, 3))])) @ s.p
        s.p = (s.p + s.p.T) / 2
        s.rejections, s.last_update_ns = 0, t.stamp_ns
        if s.attached:
            s.offset = s.x[:3] - t.ee
        return "accepted"


def _finite(name: str, v: np.ndarray, n: int) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be {n} finite numbers, got {v!r}")
    return a
