"""Scripted expert for the kitchen task: open the microwave, then turn the bottom-burner knob.

It reads only the observation dict (end-effector xyz, joint values of the door and knob)
plus fixed geometry of the kitchen taken from the MuJoCo model once: the door hinge and
handle, and the knob's centre, axis and bar. Every target is recomputed from the current
door/knob angle, so the script is closed loop and copes with the start-state noise:

1. grasp the microwave handle near its top (approach along +y half open, then close);
2. pull it along the door's arc, always a little ahead of the measured door angle;
3. release, slide back off the handle, rise, swing across in front of the robot;
4. push the side of the knob bar's lower half with the closed fingers along the knob's
   circle, again a little ahead of the measured knob angle, until the knob reaches its goal
   angle (commands never go past a stop angle, so the knob does not overshoot the band);
5. back off and hold still.

If the handle slips out of the gripper while pulling, the script goes back to step 1. The
script finishes in about 165 of the 289 steps at ``action_scale`` 0.03.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from gymnasium_robotics.envs.franka_kitchen import franka_env

from lgr2_ros.envs.kitchen import DEFAULT_ACTION_SCALE, KITCHEN_MODEL, KitchenEnv

OPEN, CLOSE = 1.0, -1.0
# Stop angles relative to the desired goal (default -0.75 door, -0.88 knob; tolerance 0.3). The
# door is let go 0.05 short (it coasts ~0.03 on): the arm reaches the handle only up to about
# -0.75 even at the bar's top. Knob commands never go more than KNOB_OVERSHOOT past its goal.
MICRO_MARGIN = 0.05
KNOB_OVERSHOOT = 0.05
PULL_LEAD = 0.15
PULL_SPEED = 0.5
HALF_OPEN = 0.5
PUSH_LEAD = 0.50
PUSH_SPEED = 0.5
PREGRASP_BACK = 0.10
RETREAT_BACK = 0.07
# Where the closed fingers push the knob bar: radius from the knob axis, offset behind the bar's
# centre line along the direction of motion (bar half-width 0.014 + fingertip half-thickness
# 0.016 = touching; the start point keeps 2 cm clear), and the EE site's distance in front of the
# knob body along its axis (the fingertips then overlap the bar by ~2 cm).
PUSH_RADIUS = 0.035
PUSH_BEHIND = 0.030
START_BEHIND = 0.050
PUSH_DEPTH = 0.080
PANEL_CLEAR = 0.17
SLIP_DIST = 0.05
VIA_XY = (-0.45, 0.35)
# Grasp the handle bar near its top end (just below the upper stub): the arm reaches further
# there than at the bar's middle, which it needs for the last part of the door's arc.
GRASP_HEIGHT = 0.085


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation of ``v`` about the unit ``axis`` by ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * np.dot(axis, v) * (1.0 - c)


class KitchenExpert:
    """Closed-loop waypoint script; ``act`` maps an observation dict to a 4-d action."""

    def __init__(
        self, source: KitchenEnv | mujoco.MjModel | None = None, action_scale: float | None = None
    ) -> None:
        """``source``: the env (its model and ``action_scale`` are used) or just its model;
        without one the expert reads the same geometry from FrankaKitchen-v1's MJCF.
        ``action_scale`` overrides the env's (default 0.03, the env's default)."""
        if isinstance(source, KitchenEnv):
            model, scale = source.model, source.action_scale
        elif source is None:
            model = mujoco.MjModel.from_xml_path(
                os.path.join(os.path.dirname(franka_env.__file__), KITCHEN_MODEL)
            )
            scale = DEFAULT_ACTION_SCALE
        else:
            model, scale = source, DEFAULT_ACTION_SCALE
        self.action_scale = scale if action_scale is None else action_scale
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        door = model.body("microdoorroot").id
        self._hinge = data.xpos[door].copy()
        self._hinge_axis = data.xmat[door].reshape(3, 3) @ model.jnt_axis[model.joint("microwave").id]
        self._handle_arm = data.site_xpos[model.site("microhandle_site").id] - self._hinge
        self._handle_arm += GRASP_HEIGHT * self._hinge_axis
        knob = model.body("knob 2").id
        knob_rot = data.xmat[knob].reshape(3, 3)
        self._knob = data.xpos[knob].copy()
        self._knob_axis = knob_rot @ model.jnt_axis[model.joint("knob_Joint_2").id]
        self._bar0 = knob_rot[:, 1].copy()
        self.reset()

    def reset(self) -> None:
        self.phase = "pregrasp"
        self._timer = 0
        self._hold = np.zeros(3)

    def handle(self, door_angle: float) -> np.ndarray:
        """World position of the grasp point on the handle bar when the door is at ``door_angle``."""
        return self._hinge + _rotate(self._handle_arm, self._hinge_axis, door_angle)

    def push_point(self, knob_angle: float, behind: float = PUSH_BEHIND) -> np.ndarray:
        """End-effector position touching the lower half of the knob bar on the side that turns
        the knob towards negative angles (the lower half is clear of the light switch and the
        upper knobs, which the hand would hit next to the upper half)."""
        lower = -_rotate(self._bar0, self._knob_axis, knob_angle)
        motion = -np.cross(self._knob_axis, lower)
        return self._knob + PUSH_RADIUS * lower - behind * motion + PUSH_DEPTH * self._knob_axis

    def _goto(self, ee: np.ndarray, target: np.ndarray, grip: float, speed: float = 1.0) -> np.ndarray:
        """Action towards ``target``; the whole step is scaled (not clipped per axis) so the
        motion keeps its direction, which matters when following the door's arc."""
        step = (target - ee) / self.action_scale
        peak = np.abs(step).max()
        if peak > speed:
            step *= speed / peak
        return np.append(step, grip)

    def _next(self, phase: str, ee: np.ndarray) -> None:
        self.phase = phase
        self._timer = 0
        self._hold = ee.copy()

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        ee = np.asarray(obs["observation"][:3], dtype=float)
        door, knob = float(obs["achieved_goal"][0]), float(obs["achieved_goal"][1])
        door_goal, knob_goal = float(obs["desired_goal"][0]), float(obs["desired_goal"][1])
        back = np.array([0.0, -1.0, 0.0])
        self._timer += 1
        p = self.phase
        if p == "pregrasp":
            target = self.handle(door) + PREGRASP_BACK * back
            if np.linalg.norm(target - ee) < 0.015:
                self._next("approach", ee)
            return self._goto(ee, target, OPEN)
        if p == "approach":
            target = self.handle(door)
            if np.linalg.norm(target - ee) < 0.01 or self._timer > 15:
                self._next("grasp", ee)
            return self._goto(ee, target, HALF_OPEN)
        if p == "grasp":
            if self._timer > 6:
                self._next("pull", ee)
            return self._goto(ee, self.handle(door), CLOSE)
        if p == "pull":
            if door <= door_goal + MICRO_MARGIN:
                self._next("release", ee)
            elif np.linalg.norm(self.handle(door) - ee) > SLIP_DIST:
                self._next("pregrasp", ee)
            return self._goto(ee, self.handle(door - PULL_LEAD), CLOSE, PULL_SPEED)
        if p == "release":
            if self._timer > 4:
                self._next("retreat", ee)
            return self._goto(ee, self._hold, OPEN)
        if p == "retreat":
            # Slide straight back along the fingers until they are clear of the handle.
            if self._hold[1] - ee[1] > RETREAT_BACK - 0.01 or self._timer > 12:
                self._next("rise", ee)
            return self._goto(ee, self._hold + RETREAT_BACK * back, OPEN)
        start = self.push_point(0.0, START_BEHIND)
        clear = start + (PANEL_CLEAR - PUSH_DEPTH) * self._knob_axis
        if p == "rise":
            target = np.array([ee[0], ee[1], clear[2]])
            if abs(target[2] - ee[2]) < 0.02:
                self._next("via", ee)
            return self._goto(ee, target, CLOSE)
        if p == "via":
            # Swing across in front of the robot, not close to its base where the elbow folds.
            target = np.array([VIA_XY[0], VIA_XY[1], clear[2]])
            if np.linalg.norm(target - ee) < 0.04:
                self._next("knob_pre", ee)
            return self._goto(ee, target, CLOSE)
        if p == "knob_pre":
            if np.linalg.norm(clear - ee) < 0.015:
                self._next("knob_approach", ee)
            return self._goto(ee, clear, CLOSE)
        if p == "knob_approach":
            if np.linalg.norm(start - ee) < 0.01 or self._timer > 15:
                self._next("push", ee)
            return self._goto(ee, start, CLOSE)
        if p == "push":
            if knob <= knob_goal:
                self._next("knob_retreat", ee)
            # Press ahead of the bar, but never command far past the goal: no overshoot.
            stop = knob_goal - KNOB_OVERSHOOT
            return self._goto(ee, self.push_point(max(knob - PUSH_LEAD, stop)), CLOSE, PUSH_SPEED)
        if p == "knob_retreat":
            target = self._hold + RETREAT_BACK * back
            if np.linalg.norm(target - ee) < 0.02:
                self._next("done", ee)
            return self._goto(ee, target, CLOSE)
        return np.array([0.0, 0.0, 0.0, CLOSE])
