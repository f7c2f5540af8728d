"""The kitchen on the ROS graph: its joint-space topics rebuild the env's own observation, the
graph's cores drive it as the in-process rollout does, and a lockstep bringup reproduces an
in-process evaluation of the same policy on the same seeds."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from ros_helpers import ROOT

import lgr2_ros.envs as lgr2_envs
from lgr2_msgs_py import convert, data, names
from lgr2_ros.envs.limits import CommandLimiter, LimitConfig
from lgr2_ros.graph.bridge import SimBridgeCore
from lgr2_ros.graph.controller import ControllerCore
from lgr2_ros.graph.planner import PlannerCore
from lgr2_ros.graph.policies import make_high_level, make_low_level
from lgr2_ros.graph.state import (
    KITCHEN_GOAL_INDEX,
    ObservationBuilder,
    Snapshot,
    TickAssembler,
    required_inputs,
    split_kitchen_objects,
)
from lgr2_ros.world.tasks import spec

KITCHEN = spec("kitchen")


@pytest.fixture(scope="module")
def env():
    e = lgr2_envs.make("kitchen", width=32, height=24).unwrapped
    yield e
    e.close()


@pytest.fixture(scope="module")
def untrained(tmp_path_factory) -> str:
    """A real two-level LGR2 kitchen policy, exported untrained by the project's own export path."""
    from lgr2_ros.rl.algos.registry import algorithm_class
    from lgr2_ros.rl.core.config import Config

    folder = tmp_path_factory.mktemp("kitchen") / "policy"
    e = lgr2_envs.make("kitchen", width=16, height=16)
    algo = algorithm_class("lgr2")(e, "kitchen", Config(hidden=32, layers=2, demo_episodes=0), seed=0)
    algo.export(folder, {"steps": 0})
    e.close()
    return str(folder)


def _through_topics(s: Snapshot, order: np.random.Generator) -> list[tuple[str, object]]:
    """A bridge snapshot as the subscribers rebuild it: each topic's message and back, shuffled."""
    t = s.stamp_ns
    dev_q, dev_v, (pos, quat, lin, ang) = split_kitchen_objects(s.object_q, s.object_v)
    arm = convert.joints_to_msg(data.Joints(t, names.KITCHEN_ARM_JOINTS, s.robot_q, s.robot_v))
    dev = convert.joints_to_msg(data.Joints(t, names.KITCHEN_DEVICE_JOINTS, dev_q, dev_v))
    arm.name, arm.position, arm.velocity = arm.name[::-1], arm.position[::-1], arm.velocity[::-1]
    j = convert.joints_from_msg(arm, names.KITCHEN_ARM_JOINTS)  # a driver's own joint order is fine
    d = convert.joints_from_msg(dev, names.KITCHEN_DEVICE_JOINTS)
    kettle = convert.body_from_msg(convert.body_to_msg(data.BodyState(t, pos, quat, lin, ang)))
    values = [
        ("ee", convert.pose_from_msg(convert.pose_to_msg(data.Pose(t, s.ee))).position),
        ("ee_target", convert.point_from_msg(convert.point_to_msg(data.Point(t, s.ee_target))).point),
        ("joints", (j.position, j.velocity)),
        ("devices", (d.position, d.velocity)),
        ("kettle", (kettle.position, kettle.orientation, kettle.linear, kettle.angular)),
    ]
    order.shuffle(values)
    return values


def test_the_contract_names_the_models_joints_and_the_tasks_tick(env) -> None:
    m = env.model
    joints = [m.joint(i).name for i in range(m.njnt)]
    assert [n.removeprefix("robot:") for n in joints[:9]] == list(names.KITCHEN_ARM_JOINTS)
    assert joints[9 : 9 + len(names.KITCHEN_DEVICE_JOINTS)] == list(names.KITCHEN_DEVICE_JOINTS)
    assert joints[9 + len(names.KITCHEN_DEVICE_JOINTS) :] == ["kettle"]  # the free body: an Odometry
    assert (KITCHEN.control_dt, KITCHEN.action_scale) == (env.dt, env.action_scale)
    assert KITCHEN.on_graph


def test_the_topics_rebuild_the_envs_observation_exactly(env) -> None:
    """Same seed, same actions: the observation rebuilt from the topics is the env's, to the bit
    (the bridge publishes the env's noisy readings); the achieved goal is the devices' reading,
    within FrankaKitchen's sensor noise of the env's noise-free one."""
    bridge = SimBridgeCore("kitchen", width=32, height=24)
    ref, _ = env.reset(seed=5)
    bridge.reset(5)
    assembler = TickAssembler(required_inputs("kitchen"))
    builder = ObservationBuilder("kitchen")
    rng = np.random.default_rng(0)
    noise = env._object_noise[KITCHEN_GOAL_INDEX]
    worst = np.zeros(3)
    for tick in range(40):
        snaps = [assembler.add(n, bridge.time_ns, v) for n, v in _through_topics(bridge.snapshot(), rng)]
        assert [s is None for s in snaps] == [True] * 4 + [False]  # complete with its last topic only
        obs = builder.build(snaps[-1], env.goal)
        np.testing.assert_array_equal(obs["observation"], ref["observation"], err_msg=f"tick {tick}")
        np.testing.assert_array_equal(obs["desired_goal"], ref["desired_goal"])
        worst = np.maximum(worst, np.abs(obs["achieved_goal"] - ref["achieved_goal"]))
        action = rng.uniform(-1.0, 1.0, 4)
        ref = env.step(action)[0]
        bridge.step(action)
    assert np.all(worst <= noise) and np.any(worst > 0)  # the readings are noisy, the truth is not
    assert bridge.time_ns - bridge.episode["stamp_ns"] == 40 * round(KITCHEN.control_dt * 1e9)
    fixed = ObservationBuilder("kitchen", fixed_velocity=0.01).build(bridge.snapshot(), env.goal)
    lay = env.obs_layout
    for part in ("robot_qvel", "object_qvel"):
        assert set(fixed["observation"][slice(*lay[part])].tolist()) == {0.01}
    bridge.close()


def _cores_episode(policy: str, seed: int, ticks: int) -> tuple[np.ndarray, np.ndarray | None]:
    """The graph's pure cores in lockstep: the bridge, the planner's subgoal every k ticks and the
    controller's limited command per tick. Returns the final device goal joints and the first tick
    the planner reported success (None: never)."""
    bridge = SimBridgeCore("kitchen", width=32, height=24)
    ep = bridge.reset(seed)
    high, k = make_high_level(policy, "kitchen", KITCHEN.k if policy == "expert" else 0)
    planner = PlannerCore("kitchen", k or KITCHEN.k, high, ObservationBuilder("kitchen"))
    limits = LimitConfig(dt=KITCHEN.control_dt, action_scale=KITCHEN.action_scale)
    controller = ControllerCore(
        make_low_level(policy, "kitchen"), CommandLimiter(limits), ObservationBuilder("kitchen")
    )
    planner.set_goal(np.array(ep["goal"]), KITCHEN.tolerance)
    controller.reset()
    hit = None
    for tick in range(ticks):
        s = bridge.snapshot()
        step = planner.on_tick(s)
        if step.success and hit is None:
            hit = tick
        action, reasons = controller.on_tick(s, step.subgoal)
        assert not reasons, reasons  # the kitchen's commands are within every limit
        bridge.step(action)
    final = bridge.env.data.qpos[bridge.env._goal_qadr].copy()
    bridge.close()
    return final, hit


def _in_process_episode(env, policy_obj, seed: int, ticks: int) -> tuple[np.ndarray, int | None]:
    obs, _ = env.reset(seed=seed)
    policy_obj.reset()
    hit = None
    for tick in range(ticks):
        if hit is None and KITCHEN.goal_error(obs["achieved_goal"], obs["desired_goal"]) <= KITCHEN.tolerance:
            hit = tick
        obs = env.step(policy_obj.act(obs))[0]
    return env.data.qpos[env._goal_qadr].copy(), hit


def test_the_graphs_cores_run_the_kitchen_expert_as_in_process(env) -> None:
    """The scripted expert through the planner and controller cores opens the microwave and turns
    the knob as it does in-process (it reads the devices' noisy angles there, so within a margin)."""
    from lgr2_ros.envs.experts import make_expert

    final, hit = _cores_episode("expert", 2, 200)
    ref, ref_hit = _in_process_episode(env, make_expert(env), 2, 200)
    assert hit is not None and ref_hit is not None and abs(hit - ref_hit) <= 2, (hit, ref_hit)
    assert KITCHEN.goal_error(final, env.goal) <= KITCHEN.tolerance
    np.testing.assert_allclose(final, ref, atol=0.02)


def test_the_evaluators_instruction_comes_back_as_the_goal_and_success_is_per_sub_task() -> None:
    from lgr2_ros.graph.episodes import instruction_for
    from lgr2_ros.graph.policies import PassThroughPlanner
    from lgr2_ros.language import translate

    for goal in ([-0.75, -0.88, -0.01], [-1.234, -0.5, -0.0045]):
        text = instruction_for("kitchen", {"goal": goal})
        assert translate("kitchen", text, "rules").goal == goal, text
    planner = PlannerCore("kitchen", KITCHEN.k, PassThroughPlanner(), ObservationBuilder("kitchen"))
    planner.set_goal(np.array([-0.75, -0.88, -0.01]), KITCHEN.tolerance)
    object_q = np.zeros(21)
    object_q[KITCHEN_GOAL_INDEX] = [-0.5, -0.63, -0.01]  # each sub-task 0.25 off: 0.35 in all
    state = dict(robot_q=np.zeros(9), robot_v=np.zeros(9), ee_target=np.zeros(3), object_v=np.zeros(20))
    step = planner.on_tick(Snapshot(1, np.zeros(3), object_q=object_q, **state))
    assert step.success and step.distance == pytest.approx(0.25)
    np.testing.assert_array_equal(step.subgoal, [-0.75, -0.88, -0.009])  # clipped to the slide's range


def test_the_graphs_cores_run_an_exported_policy_exactly_as_in_process(env, untrained) -> None:
    from lgr2_ros.rl.algos.registry import load_policy

    policy = untrained
    final, hit = _cores_episode(policy, 1, 60)
    ref, ref_hit = _in_process_episode(env, load_policy(policy, task="kitchen"), 1, 60)
    np.testing.assert_array_equal(final, ref)
    assert hit == ref_hit


def _bringup(tmp_path, *extra: str, timeout: float = 240) -> dict:
    r = subprocess.run(
        [sys.executable, "-m", "lgr2_ros.cli", "bringup", "--task", "kitchen", *extra],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    logs = "".join(p.read_text()[-2000:] for p in (tmp_path / "logs").glob("*.log"))
    assert r.returncode == 0, r.stderr[-3000:] + logs
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_lockstep_evaluation_reproduces_the_in_process_rollout_and_its_bag_report(
    env, untrained, tmp_path
) -> None:
    """An exported two-level policy on seeds 3 and 4: the graph's episodes are the in-process
    rollouts of the same policy on the same seeds (every gripper position to the bit, the device
    angles within the sensors' noise), and the bag's report draws the device angles."""
    from lgr2_ros.bagio.report import figure, read_bag
    from lgr2_ros.rl.algos.registry import load_policy

    bag = tmp_path / "bag"
    args = ["--mode", "lockstep", "--policy", untrained, "--evaluate", "2", "--seed", "3"]
    summary = _bringup(tmp_path, *args, "--bag", str(bag), "--log-dir", str(tmp_path / "logs"))
    assert summary["episodes"] == 2 and summary["policy"] == untrained
    contents = read_bag(bag)
    policy = load_policy(untrained, task="kitchen")
    for ep, seed in zip(contents.episodes, (3, 4), strict=True):
        obs, _ = env.reset(seed=seed)
        policy.reset()
        ee, truth = [obs["observation"][:3]], [obs["achieved_goal"]]
        for _ in range(len(ep.data.ee) - 1):
            obs = env.step(policy.act(obs))[0]
            ee.append(obs["observation"][:3])
            truth.append(obs["achieved_goal"])
        assert len(ep.data.ee) == KITCHEN.horizon  # no success: the whole episode
        assert float(np.ptp(np.asarray(ee), axis=0).max()) > 0.05  # the policy moved the arm
        off = np.flatnonzero(np.any(np.asarray(ep.data.ee) != np.asarray(ee), axis=1))
        assert off.size == 0, f"seed {seed}: the gripper differs from tick {off[:1]} on ({off.size} ticks)"
        np.testing.assert_allclose(np.asarray(ep.data.achieved), np.asarray(truth), atol=1e-4)
        assert ep.metrics["success"] is False
    fig = figure(contents)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["angle [rad]", "slide [mm]"] * 2, labels


def test_a_realtime_graph_runs_the_kitchen_expert_to_the_goal(tmp_path) -> None:
    """Realtime at the kitchen's 12.5 Hz: the scripted expert opens the microwave and turns the knob."""
    summary = _bringup(
        tmp_path, "--mode", "realtime", "--evaluate", "1", "--seed", "6", "--log-dir", str(tmp_path / "logs")
    )
    assert summary["episodes"] == 1 and summary["success_rate"] == 1.0, summary
    assert 8.0 < summary["time_to_success_s"] < KITCHEN.horizon * KITCHEN.control_dt
