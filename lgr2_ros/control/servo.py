"""The standard arm command of a limited action: MoveIt Servo's twist and a gripper value, and back.

The action's xyz part moves the gripper target by ``a * action_scale`` metres per control
period, a Cartesian velocity ``v = a * action_scale / dt`` in m/s (Servo's ``command_in_type:
speed_units``); the gripper value is the action's own, -1 closed .. +1 open. The controller
sends the limiter's velocity (``CommandLimiter.velocity``). Where the limiter clamped speed or
acceleration its action *is* ``v * dt / action_scale``, so ``action_of_twist`` gives it back bit
for bit; an unclamped action passes the limiter as the policy gave it, and about a fifth of
float64 actions are the image of no float64 twist under that map: those come back within two
units in the last place (at most 2.2e-16 of an action unit, 1.1e-17 m of target offset).
"""

from __future__ import annotations

import numpy as np

from lgr2_ros.envs.limits import CommandLimiter
from lgr2_ros.world import workspace as ws

# The controller's and the bridge's ``command_interface``: /lgr2/gripper_cmd, or twist + gripper.
COMMAND_INTERFACES = ("lgr2", "servo")


def check_interface(interface: str) -> str:
    if interface not in COMMAND_INTERFACES:
        raise ValueError(
            f"command_interface must be one of {', '.join(COMMAND_INTERFACES)}, got {interface!r}"
        )
    return interface


def twist_of_action(
    action: np.ndarray, dt: float = ws.CONTROL_DT, action_scale: float = ws.ACTION_SCALE
) -> np.ndarray:
    """The linear velocity (m/s) that moves the action's offset in one control period."""
    return np.asarray(action, dtype=float)[:3] * action_scale / dt


def action_of_twist(
    linear: np.ndarray, grip: float, dt: float = ws.CONTROL_DT, action_scale: float = ws.ACTION_SCALE
) -> np.ndarray:
    """The action ``[dx, dy, dz, grip]`` of a velocity held for one control period."""
    v = np.asarray(linear, dtype=float).reshape(3)
    return np.array([*(v * dt / action_scale), float(grip)])


def servo_twist(limiter: CommandLimiter, action: np.ndarray) -> np.ndarray:
    """The twist (m/s) of ``action``, the command ``limiter`` returned last.

    The limiter's own velocity where it gives the action back exactly (where the limiter clamped,
    its action is that velocity per control period); else, for an action it passed on as the
    policy gave it (or one it did not return), ``twist_of_action``.
    """
    c = limiter.config
    v = np.array(limiter.velocity, dtype=float)
    a = np.asarray(action, dtype=float)
    if np.array_equal(action_of_twist(v, a[3], c.dt, c.action_scale), a):
        return v
    return twist_of_action(a, c.dt, c.action_scale)


def twist_problem(frame_id: str, angular: np.ndarray, expected_frame: str) -> str | None:
    """Why the simulator cannot obey a twist (another frame, a rotation), or None."""
    if frame_id != expected_frame:
        return f"twist in frame {frame_id!r}: the simulator obeys twists in {expected_frame!r} only"
    if np.any(np.asarray(angular) != 0.0):
        return f"twist with angular velocity {np.asarray(angular).tolist()}: the gripper does not rotate"
    return None


class TwistGripperJoin:
    """Lockstep: the twist answering a tick, joined with the gripper command sent with it.

    std_msgs/Float64MultiArray has no header, so a gripper command cannot name its tick. The
    controller sends each answer's gripper command just before its twist (and none with a
    watchdog stop); DDS orders samples within a topic, not across topics, so the join holds a
    twist until a gripper command has come since the last step, whichever arrived first.
    """

    def __init__(self, grip: float = 1.0) -> None:
        self.grip = float(grip)
        self.reset()

    def reset(self) -> None:
        """Forget a held twist and whether a gripper command came (a new episode); keep the grip."""
        self._fresh = False
        self._held: tuple[int, np.ndarray] | None = None

    def gripper(self, grip: float) -> None:
        self.grip, self._fresh = float(grip), True

    def twist(self, stamp_ns: int, linear: np.ndarray) -> None:
        self._held = (int(stamp_ns), np.asarray(linear, dtype=float).reshape(3))

    def holds(self, stamp_ns: int | None) -> bool:
        """A twist for ``stamp_ns`` waits for its gripper command."""
        return self._held is not None and self._held[0] == stamp_ns and not self._fresh

    def take(
        self, dt: float = ws.CONTROL_DT, action_scale: float = ws.ACTION_SCALE
    ) -> tuple[int, np.ndarray] | None:
        """The stamp and action of a complete answer (twist and gripper command), once; else None."""
        if self._held is None or not self._fresh:
            return None
        stamp, linear = self._held
        self._held, self._fresh = None, False
        return stamp, action_of_twist(linear, self.grip, dt, action_scale)
