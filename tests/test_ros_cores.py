"""The pure cores behind the nodes (no ROS): limits, watchdog, ticks, observations, planner, perception."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from lgr2_ros.control.watchdog import Watchdog
from lgr2_ros.envs.limits import CommandLimiter, ControllerLimits, LimitConfig
from lgr2_ros.graph.bridge import LockstepGate, SimBridgeCore
from lgr2_ros.graph.controller import SubgoalPairing
from lgr2_ros.graph.planner import PlannerCore
from lgr2_ros.graph.policies import PassThroughPlanner
from lgr2_ros.graph.state import ObservationBuilder, Snapshot, TickAssembler, snapshot_is_finite


def test_limiter_bounds_speed_and_acceleration_for_any_input() -> None:
    cfg = LimitConfig(max_speed=0.4, max_accel=6.0)
    lim = CommandLimiter(cfg)
    rng = np.random.default_rng(0)
    prev = np.zeros(3)
    for _ in range(500):
        a = rng.normal(0, 30, 4)
        if rng.random() < 0.05:
            a[rng.integers(4)] = rng.choice([np.nan, np.inf, -np.inf])
        out, reasons = lim.limit(a)
        v = out[:3] * cfg.action_scale / cfg.dt
        assert np.all(np.isfinite(out)) and abs(out[3]) <= 1.0
        assert np.linalg.norm(v) <= cfg.max_speed + 1e-9
        if "nan" in reasons:
            assert np.all(v == 0)  # a stop is immediate
        else:
            assert np.linalg.norm(v - prev) <= cfg.max_accel * cfg.dt + 1e-9
        prev = v


def test_limiter_passes_small_commands_unchanged_and_stop_holds_the_gripper() -> None:
    lim = CommandLimiter()
    assert lim.stop().tolist() == [0.0, 0.0, 0.0, 1.0]  # before any command: open, as episodes start
    out, reasons = lim.limit(np.array([0.1, 0.0, -0.1, -1.0]))
    assert reasons == [] and np.allclose(out, [0.1, 0.0, -0.1, -1.0])
    assert lim.stop().tolist() == [0.0, 0.0, 0.0, -1.0]
    with pytest.raises(ValueError, match="max_speed"):
        LimitConfig(max_speed=0.0)


class _Recorder(gym.Env):
    """Records the actions it is stepped with."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Box(-1.0, 1.0, (4,))

    def __init__(self) -> None:
        self.actions: list[np.ndarray] = []

    def reset(self, *, seed=None, options=None):
        return np.zeros(1), {}

    def step(self, action):
        self.actions.append(np.asarray(action))
        return np.zeros(1), 0.0, False, False, {}


def test_controller_limits_ramp_up_to_the_speed_limit_and_start_again_after_reset() -> None:
    cfg = LimitConfig(max_speed=1.0, max_accel=10.0)
    inner = _Recorder()
    env = ControllerLimits(inner, cfg)
    env.reset()
    for _ in range(5):
        env.step(np.array([1.0, 1.0, 1.0, 0.5]))
    speeds = [np.linalg.norm(a[:3]) * cfg.action_scale / cfg.dt for a in inner.actions]
    assert speeds == pytest.approx([0.4, 0.8, 1.0, 1.0, 1.0])  # 0.4 m/s per tick, then the cap
    env.reset()
    env.step(np.array([1.0, 1.0, 1.0, 0.5]))
    assert np.linalg.norm(inner.actions[-1][:3]) * cfg.action_scale / cfg.dt == pytest.approx(0.4)
    assert inner.actions[-1][3] == 0.5


def test_watchdog_reports_stale_and_never_seen_inputs() -> None:
    w = Watchdog({"state": 0.1, "subgoal": 0.1})
    assert w.stale(0.0) == ["state", "subgoal"]
    w.feed("state", 1.0)
    w.feed("subgoal", 1.0)
    assert w.stale(1.09) == []
    assert w.stale(1.11) == ["state", "subgoal"]
    assert Watchdog({"state": 0.0}).stale(5.0) == []


def _state(stamp: int) -> Snapshot:
    return Snapshot(stamp, np.full(3, float(stamp)), None, None, None, None)


def test_controller_core_answers_a_state_it_cannot_observe_with_zero_motion() -> None:
    """A maze tick without the layout: the limiter's stop and the reason, never an exception
    (an exception in a callback ends the node)."""
    from lgr2_ros.graph.controller import ControllerCore
    from lgr2_ros.graph.policies import make_low_level

    core = ControllerCore(
        make_low_level("expert", "maze"),
        CommandLimiter(LimitConfig.for_task("maze")),
        ObservationBuilder("maze"),
    )
    s = Snapshot(1_000_000, np.array([1.1, 0.5, 0.42]))
    action, reasons = core.on_tick(s, np.array([1.3, 0.7, 0.42]))
    assert np.all(action[:3] == 0.0)
    assert len(reasons) == 1 and reasons[0].startswith("observation_error") and "maze layout" in reasons[0]


def test_stamp_pairing_answers_a_tick_only_with_its_own_subgoal() -> None:
    p = SubgoalPairing("stamp", max_lag_ns=15)
    assert p.add_state(_state(10)) is None
    assert p.add_subgoal(20, np.ones(3)) is None  # for a later tick
    s, sg = p.add_subgoal(10, np.zeros(3))
    assert s.stamp_ns == 10 and sg.tolist() == [0, 0, 0]
    s, sg = p.add_state(_state(20))  # its subgoal came first
    assert s.stamp_ns == 20 and sg.tolist() == [1, 1, 1]
    assert p.is_repeat(20) and p.add_state(_state(10)) is None  # older than the answered tick


def test_latest_pairing_answers_at_once_with_a_recent_subgoal_and_waits_without_one() -> None:
    p = SubgoalPairing("latest", max_lag_ns=15)
    assert p.add_state(_state(10)) is None  # no subgoal yet: wait
    s, sg = p.add_subgoal(10, np.zeros(3))
    assert s.stamp_ns == 10
    s, sg = p.add_state(_state(20))  # the planner's subgoal for 20 is not in: use 10's
    assert s.stamp_ns == 20 and sg.tolist() == [0, 0, 0]
    assert p.add_subgoal(20, np.ones(3)) is None  # tick 20 is answered already
    s, sg = p.add_state(_state(30))
    assert sg.tolist() == [1, 1, 1]
    assert p.add_state(_state(60)) is None  # newest subgoal (20) is 40 > 15 old: the goal may be gone
    s, sg = p.add_subgoal(60, np.full(3, 2.0))
    assert s.stamp_ns == 60 and sg.tolist() == [2, 2, 2]
    p.reset()
    assert p.add_state(_state(70)) is None  # a new episode forgets the old subgoal
    for t in range(80, 80 + 10 * 200, 10):  # no planner for 200 ticks: bounded memory
        p.add_state(_state(t))
    assert len(p._states) == SubgoalPairing.PENDING
    with pytest.raises(ValueError, match="subgoal_sync"):
        SubgoalPairing("newest", 15)


def test_a_snapshot_is_finite_only_when_every_array_it_has_is() -> None:
    full = Snapshot(
        1,
        np.zeros(3),
        np.zeros(2),
        np.zeros(3),
        np.array([0.0, 0, 0, 1]),
        np.zeros(3),
        *[np.zeros(n) for n in (9, 9, 3, 21, 20)],
    )
    assert snapshot_is_finite(full) and snapshot_is_finite(Snapshot(1, np.zeros(3)))
    for name in [f.name for f in dataclasses.fields(Snapshot)][1:]:
        for bad in (np.nan, np.inf):
            arr = getattr(full, name).copy()
            arr[-1] = bad
            assert not snapshot_is_finite(dataclasses.replace(full, **{name: arr})), name


def test_tick_assembler_pairs_by_stamp_in_any_order_and_drops_old_ticks() -> None:
    a = TickAssembler(("ee", "object"))
    assert a.add("object", 2, (np.ones(3), np.array([0, 0, 0, 1.0]))) is None
    assert a.add("ee", 1, np.zeros(3)) is None  # half of tick 1
    s = a.add("ee", 2, np.zeros(3))
    assert s is not None and s.stamp_ns == 2 and s.object_pos.tolist() == [1, 1, 1]
    assert a.add("object", 1, (np.ones(3), np.array([0, 0, 0, 1.0]))) is None  # older than the last tick


def test_observation_builder_reproduces_the_environment_layout() -> None:
    for task in ("pick_place", "bin", "maze"):
        bridge = SimBridgeCore(task, width=32, height=24)
        ep = bridge.reset(2)
        from lgr2_ros.world.maze_layout import MazeLayout

        b = ObservationBuilder(task, MazeLayout.from_dict(ep["layout"]) if "layout" in ep else None)
        for _ in range(5):
            bridge.step(np.array([0.3, -0.2, 0.1, -1.0]))
            obs = b.build(bridge.snapshot(), bridge.env.goal)
        ref = bridge.env._get_obs()
        pos = slice(0, 11) if task != "maze" else slice(None)
        np.testing.assert_allclose(obs["observation"][pos], ref["observation"][pos], atol=1e-9)
        if task != "maze":  # velocities are finite differences of poses (as on hardware), not qvel
            vel = obs["observation"][11:20]
            assert np.all(np.isfinite(vel)) and np.sign(vel[6:9]).tolist() == [1.0, -1.0, 1.0]
        np.testing.assert_array_equal(obs["achieved_goal"], ref["achieved_goal"])
        bridge.close()


def test_fixed_velocity_replaces_every_velocity_entry() -> None:
    bridge = SimBridgeCore("pick_place", width=32, height=24)
    bridge.reset(0)
    obs = ObservationBuilder("pick_place", fixed_velocity=0.01).build(bridge.snapshot(), np.zeros(3))
    assert obs["observation"][11:20].tolist() == [0.01] * 9
    bridge.close()


def test_planner_emits_nothing_without_goal_and_a_new_subgoal_every_k_ticks() -> None:
    bridge = SimBridgeCore("reach", width=32, height=24)
    bridge.reset(0)
    p = PlannerCore("reach", 3, PassThroughPlanner(), ObservationBuilder("reach"))
    assert p.on_tick(bridge.snapshot()) is None
    p.set_goal(np.array([1.3, 0.8, 0.5]), 0.05)
    news = []
    for _ in range(7):
        bridge.step(np.zeros(4))
        news.append(p.on_tick(bridge.snapshot()).new)
    assert news == [True, False, False, True, False, False, True]
    again = p.on_tick(bridge.snapshot())  # the same tick re-sent: the same answer, no new count
    assert not again.new
    bridge.close()


def test_lockstep_gate_takes_one_command_per_tick() -> None:
    g = LockstepGate()
    g.publish(40)
    assert not g.accept(80) and g.accept(40) and not g.accept(40)


def test_perception_error_against_ground_truth_in_sim() -> None:
    from lgr2_ros.perception import PerceptionCore

    bridge = SimBridgeCore("bin", width=320, height=240)
    core = PerceptionCore()
    block_err, bin_err = [], []
    for seed in range(8):
        bridge.reset(seed)
        rgb, depth, info = bridge.render()
        found = core.detect(rgb, depth, info.k, *bridge.camera_pose())
        block_err.append(np.linalg.norm(found["object"].position - bridge.env.block_pos))
        bin_err.append(np.linalg.norm(found["bin"].position - bridge.env.bin_pos))
    bridge.close()
    assert np.median(block_err) < 0.008 and max(block_err) < 0.02
    assert np.median(bin_err) < 0.004 and max(bin_err) < 0.01


def test_limits_for_a_task_use_its_control_tick() -> None:
    """lgr2 evaluate --controller-limits and the controller node clamp on the task's own tick: the
    kitchen's period and action scale differ, and the arm tasks' defaults would misjudge its speed."""
    from lgr2_ros.world.tasks import spec

    assert LimitConfig.for_task("pick_place") == LimitConfig()
    kitchen = LimitConfig.for_task("kitchen", max_speed=0.5)
    assert (kitchen.dt, kitchen.action_scale) == (spec("kitchen").control_dt, spec("kitchen").action_scale)
    assert kitchen.dt != LimitConfig().dt and kitchen.max_speed == 0.5
    full = np.array([1.0, 0.0, 0.0, 1.0])  # the full action: 0.375 m/s on the kitchen's tick
    assert CommandLimiter(kitchen).velocity_of(full)[0] == pytest.approx(kitchen.action_scale / kitchen.dt)
