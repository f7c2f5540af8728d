"""The standard arm command's pure core: action <-> MoveIt Servo twist, gripper value, lockstep join."""

from __future__ import annotations

import numpy as np
import pytest

from lgr2_ros.control.servo import (
    TwistGripperJoin,
    action_of_twist,
    check_interface,
    servo_twist,
    twist_of_action,
    twist_problem,
)
from lgr2_ros.envs.limits import CommandLimiter, LimitConfig
from lgr2_ros.world import workspace as ws


def test_the_twist_is_the_offset_per_control_period_in_m_per_s() -> None:
    # one action unit is ACTION_SCALE (0.05 m) of offset per CONTROL_DT (0.04 s): 1.25 m/s
    assert (ws.ACTION_SCALE, ws.CONTROL_DT) == (0.05, 0.04)
    np.testing.assert_allclose(
        twist_of_action(np.array([1.0, -0.4, 0.2, -1.0])), [1.25, -0.5, 0.25], rtol=1e-15
    )
    np.testing.assert_allclose(action_of_twist(np.array([1.25, -0.5, 0.25]), -1.0), [1.0, -0.4, 0.2, -1.0])
    assert action_of_twist(np.zeros(3), 0.3)[3] == 0.3  # the gripper value passes through as it is


def test_the_limiters_twist_gives_its_action_back_bit_for_bit_where_it_clamped() -> None:
    """What the lockstep bridge rebuilds from a twist is what the lgr2 command carries: exactly
    where the limiter clamped, within two units in the last place where it passed the action on."""
    rng = np.random.default_rng(0)
    limiter = CommandLimiter(LimitConfig(max_speed=0.7, max_accel=12.0))
    reasons_seen: set[str] = set()
    inexact_unclamped = unclamped = 0
    for i in range(4000):
        if i % 2:  # anywhere, mostly clamped
            raw = rng.uniform(-3.0, 3.0, 4)
        else:  # near the current velocity, mostly passed on as it is
            near = limiter.velocity * ws.CONTROL_DT / ws.ACTION_SCALE
            raw = np.append(near + rng.uniform(-0.05, 0.05, 3), rng.uniform(-1.0, 1.0))
        if i % 97 == 0:
            raw[1] = np.nan
        if i % 500 == 0:
            limiter.configure(max_speed=float(rng.uniform(0.1, 1.5)))
        action, reasons = limiter.limit(raw)
        reasons_seen |= set(reasons)
        twist = servo_twist(limiter, action)
        back = action_of_twist(twist, action[3])
        np.testing.assert_allclose(twist, twist_of_action(action), rtol=1e-15, atol=1e-300)
        if {"speed", "accel", "nan"} & set(reasons):
            np.testing.assert_array_equal(back, action)
        else:
            unclamped += 1
            inexact_unclamped += not np.array_equal(back, action)
            assert np.all(np.abs(back - action) <= 2 * np.spacing(np.abs(action)))
    assert {"range", "speed", "accel", "nan"} <= reasons_seen  # every clamp was exercised
    assert unclamped > 500 and 0 < inexact_unclamped < unclamped  # about half: 1 - 0.8**3
    stop = limiter.stop()
    assert servo_twist(limiter, stop).tolist() == [0.0, 0.0, 0.0]


def test_an_action_the_limiter_did_not_return_gets_its_own_twist() -> None:
    limiter = CommandLimiter()
    limiter.limit(np.array([0.5, 0.0, 0.0, 1.0]))
    other = np.array([0.0, 0.2, 0.0, -1.0])
    np.testing.assert_allclose(servo_twist(limiter, other), [0.0, 0.25, 0.0], rtol=1e-15)


def test_what_the_simulator_cannot_obey_is_named() -> None:
    assert twist_problem("base_link", np.zeros(3), "base_link") is None
    assert "frame 'tool0'" in twist_problem("tool0", np.zeros(3), "base_link")
    assert "does not rotate" in twist_problem("base_link", np.array([0.0, 0.0, 0.1]), "base_link")
    with pytest.raises(ValueError, match="command_interface must be one of lgr2, servo, got 'twist'"):
        check_interface("twist")


def test_the_join_steps_on_a_twist_and_the_gripper_value_sent_with_it_in_either_order() -> None:
    j = TwistGripperJoin()
    assert j.take() is None
    j.gripper(-1.0)  # the usual order: the gripper value, then the twist
    assert j.take() is None
    j.twist(40, np.array([1.25, 0.0, 0.0]))
    stamp, action = j.take()
    assert stamp == 40
    np.testing.assert_allclose(action, [1.0, 0.0, 0.0, -1.0])
    assert j.take() is None  # once
    j.twist(80, np.array([0.0, 0.0, -1.25]))  # the twist overtook its gripper value
    assert j.holds(80) and not j.holds(40) and j.take() is None
    j.gripper(0.5)
    assert not j.holds(80)
    stamp, action = j.take()
    assert stamp == 80
    np.testing.assert_allclose(action, [0.0, 0.0, -1.0, 0.5])


def test_a_reset_forgets_a_held_twist_and_a_gripper_value_of_the_last_episode() -> None:
    j = TwistGripperJoin()
    j.gripper(-1.0)  # the last answer of an episode that the reset cut short
    j.reset()
    j.twist(120, np.zeros(3))
    assert j.holds(120) and j.take() is None
    j.reset()
    assert not j.holds(120)
    j.gripper(1.0)
    assert j.take() is None and j.grip == 1.0
