"""r_phi: vectorised, equal to the task's sparse reward by default, dense terms as documented."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lgr2_ros.language import RewardFunction, translate, translate_program

RNG = np.random.default_rng(0)


def _near(goal: list[float], n: int, scale: float) -> np.ndarray:
    return np.asarray(goal) + RNG.normal(0.0, scale, size=(n, 3))


@pytest.mark.parametrize(
    ("task", "instruction"),
    [
        ("maze", "go to the bottom right room"),
        ("pick_place", "hold the block at x 1.3 y 0.8 z 0.6"),
        ("bin", "put the block in the bin at x 1.2 y 0.7"),
    ],
)
def test_default_is_the_sparse_task_reward_and_batch_equals_per_sample(task: str, instruction: str) -> None:
    p = translate(task, instruction)
    f = RewardFunction(p)
    ag = _near(p.goal, 500, p.tolerance)
    r = f(ag)
    d = np.linalg.norm(ag - np.asarray(p.goal), axis=1)
    assert r.shape == (500,) and r.dtype == np.float32
    np.testing.assert_array_equal(r, -(d > p.tolerance).astype(np.float32))
    assert 0 < (r == 0).sum() < 500  # both outcomes occur
    np.testing.assert_array_equal(r, np.array([f(a) for a in ag]))
    np.testing.assert_array_equal(f.success(ag), d <= p.tolerance)


def test_goal_conditioned_form_for_her_relabels() -> None:
    p = translate("pick_place", "hold the block at x 1.3 y 0.8 z 0.6")
    f = RewardFunction(p)
    ag = _near(p.goal, 200, 0.1)
    hindsight = ag[RNG.permutation(200)]
    d = np.linalg.norm(ag - hindsight, axis=1)
    np.testing.assert_array_equal(f(ag, hindsight), -(d > 0.05).astype(np.float32))
    np.testing.assert_array_equal(f(ag, ag), np.zeros(200, np.float32))
    np.testing.assert_array_equal(f(ag, np.asarray(p.goal)), f(ag))


def test_kitchen_success_is_per_sub_task_as_franka_kitchen_scores_it() -> None:
    f = RewardFunction(translate("kitchen", "open the microwave and turn the knob"))
    goal = np.array([-0.75, -0.88, -0.01])
    both_close = goal + np.array([0.29, 0.29 * 0.6, 0.29 * 0.8])  # each sub-task within 0.3, norm 0.41
    microwave_off = goal + np.array([0.31, 0.0, 0.0])
    knob_off = goal + np.array([0.0, 0.31, 0.0])
    r = f(np.stack([goal, both_close, microwave_off, knob_off]))
    np.testing.assert_array_equal(r, [0, 0, -1, -1])
    np.testing.assert_allclose(f.distance(both_close[None]), [0.29])


def test_random_bin_needs_the_environment_goal() -> None:
    f = RewardFunction(translate("bin", "put the block in the bin"))
    with pytest.raises(ValueError, match="pass goal=desired_goal"):
        f(np.zeros((1, 3)))
    bins = np.array([[1.2, 0.7, 0.425], [1.4, 0.9, 0.425]])
    np.testing.assert_array_equal(f(bins[[0, 0]], bins), [0, -1])


def test_dense_distance_term() -> None:
    p = translate_program("pick_place", "set_Distance_Weight(2)\nset_Gripper_Pos(1.3, 0.8, 0.6)")
    f = RewardFunction(p)
    ag = np.array([[1.3, 0.8, 0.6], [1.3, 0.8, 0.63], [1.3, 0.8, 0.5]])
    np.testing.assert_allclose(f(ag), [0.0, -0.06, -1.2], atol=1e-6)


def test_waypoint_term_is_the_distance_left_along_the_path() -> None:
    program = (
        "set_Waypoint_Weight(1)\n"
        "set_Gripper_Pos(1.1, 0.5, 0.5)\nset_Gripper_Pos(1.3, 0.5, 0.5)\nset_Gripper_Pos(1.3, 0.7, 0.5)"
    )
    f = RewardFunction(translate_program("pick_place", program))
    pts = np.array(
        [
            [1.1, 0.5, 0.5],  # at the first waypoint: the whole path (0.4) is left
            [1.2, 0.5, 0.5],  # half-way along the first leg: 0.3
            [1.3, 0.5, 0.5],  # at the corner: 0.2
            [1.3, 0.7, 0.5],  # at the goal: 0
            [1.2, 0.55, 0.5],  # nearest path point + what is left: 0.1 to the second leg, then 0.15
        ]
    )
    np.testing.assert_allclose(f.togo(pts), [0.4, 0.3, 0.2, 0.0, 0.25], atol=1e-9)
    np.testing.assert_allclose(f(pts), [-1.4, -1.3, -1.2, 0.0, -1.25], atol=1e-6)
    # Progress along the route always raises the reward (the term is a potential to the goal).
    corner = [1.3, 0.5, 0.5]
    legs = [np.linspace([1.1, 0.5, 0.5], corner, 20), np.linspace(corner, [1.3, 0.7, 0.5], 20)]
    route = np.concatenate(legs)
    assert np.all(np.diff(f.togo(route)) <= 1e-12)
    # HER: the hindsight goal replaces the last path point only.
    np.testing.assert_allclose(f.togo(pts[:1], np.array([[1.3, 0.5, 0.5]])), [0.2], atol=1e-9)


def test_without_waypoints_togo_is_the_distance() -> None:
    p = translate("pick_place", "x 1.3 y 0.8 z 0.6")
    f = RewardFunction(dataclasses.replace(p, waypoint_weight=1.0))
    ag = _near(p.goal, 50, 0.1)
    np.testing.assert_allclose(f.togo(ag), np.linalg.norm(ag - p.goal, axis=1))


def test_shapes_are_checked() -> None:
    f = RewardFunction(translate("pick_place", "x 1.3 y 0.8 z 0.6"))
    assert f(np.array([1.3, 0.8, 0.6])).shape == ()
    assert f(np.zeros((4, 5, 3))).shape == (4, 5)
    with pytest.raises(ValueError, match="has shape"):
        f(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="goal has shape"):
        f(np.zeros((4, 3)), np.zeros((4, 4)))


def test_large_batches_are_vectorised() -> None:
    p = translate_program(
        "pick_place",
        "set_Waypoint_Weight(1)\nset_Distance_Weight(1)\nset_Gripper_Pos(1.1, 0.5, 0.5)\n"
        "set_Gripper_Pos(1.3, 0.5, 0.5)\nset_Gripper_Pos(1.3, 0.7, 0.5)",
    )
    f = RewardFunction(p)
    ag = _near(p.goal, 100_000, 0.1)
    r = f(ag, ag[::-1])
    assert r.shape == (100_000,) and np.isfinite(r).all()


def _maze_obs(layout, grip: list[float]) -> np.ndarray:
    return np.concatenate([grip, layout.grid.reshape(-1)])


def test_maze_route_and_reach_terms_read_the_walls_of_each_sample() -> None:
    """Two samples with the same points and different walls score differently: the route goes
    round the wall that stands between them, and a subgoal behind it (or too far) scores as the
    gripper's own position minus 1, below staying put."""
    from lgr2_ros.world.maze_layout import MazeLayout
    from lgr2_ros.world.maze_route import Mazes

    f = RewardFunction(
        translate("maze", "go to the bottom right room through the gates, subgoals within 20 cm")
    )
    walled = MazeLayout(11, 11, wall_col=5, wall_row=8, gates=((7, 5), (9, 5), (8, 2), (8, 7)))
    open_ = MazeLayout(11, 11, wall_col=8, wall_row=8, gates=((2, 8), (9, 8), (8, 2), (8, 9)))
    grip, goal = walled.cell_center(2, 3), walled.cell_center(2, 7)  # 0.18 m apart across col 5
    grip3, goal3 = [*grip, 0.42], [*goal, 0.42]
    obs = np.stack([_maze_obs(walled, grip3), _maze_obs(open_, grip3)])
    ag = np.array([goal3, goal3])
    r = f(ag, np.array([goal3, goal3]), obs=obs)
    route = Mazes.from_obs(obs[:1]).route_distance(np.array([goal3]), np.array([goal3]))
    assert route[0] == 0.0
    start = np.array([grip3, grip3])
    r_start = f(start, np.array([goal3, goal3]), obs=obs)  # staying put
    detour = Mazes.from_obs(obs).route_distance(start, np.array([goal3, goal3]))
    assert detour[0] > 0.3 and detour[1] == pytest.approx(np.linalg.norm(np.subtract(grip, goal)))
    np.testing.assert_allclose(r_start, -1.0 - detour, rtol=1e-6)
    # Open: the goal is in sight and within reach: success. Walled: behind the wall, so it scores
    # as staying put minus 1.
    np.testing.assert_allclose(r, [r_start[0] - 1.0, 0.0], rtol=1e-6)
    far = np.array([[*open_.cell_center(9, 0), 0.42]])  # in sight but 0.35 m from the gripper
    r_far = f(far, np.array([goal3]), obs=obs[1:])
    np.testing.assert_allclose(r_far, r_start[1] - 1.0, rtol=1e-6)


def test_maze_route_terms_need_the_observation() -> None:
    f = RewardFunction(translate("maze", "go to the bottom right room through the gates"))
    assert f.needs_obs and not RewardFunction(translate("maze", "go to the bottom right room")).needs_obs
    with pytest.raises(ValueError, match="pass obs="):
        f(np.zeros((2, 3)), np.zeros((2, 3)))
