"""The maze_layout observation encoding: the numbers it hands the networks are the generator's
wall lines and gates, bad grids are refused by row, and an agent using it acts on raw observations."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.core.obs_encoding import ObsEncoding
from lgr2_ros.rl.core.sac import SACAgent
from lgr2_ros.world.maze_layout import MazeLayout
from lgr2_ros.world.maze_route import Mazes

SIDE = 11
OBS_DIM = 3 + SIDE * SIDE


def _layouts(n: int, seed: int = 0) -> list[MazeLayout]:
    rng = np.random.default_rng(seed)
    return [MazeLayout.random(rng, SIDE, SIDE) for _ in range(n)]


def _obs(layouts: list[MazeLayout], seed: int = 1) -> np.ndarray:
    grip = np.random.default_rng(seed).uniform(0.5, 1.2, (len(layouts), 3))
    return np.concatenate([grip, np.stack([m.grid.reshape(-1) for m in layouts])], axis=1).astype(np.float32)


def test_features_are_the_gripper_the_wall_lines_and_the_gates_in_cycle_order() -> None:
    layouts = _layouts(40)
    obs = _obs(layouts)
    out = ObsEncoding("maze_layout", OBS_DIM)(obs)
    assert out.shape == (40, 13) and out.dtype == np.float32
    np.testing.assert_array_equal(out[:, :3], obs[:, :3])
    for row, m in zip(out, layouts, strict=True):
        crossing = m.cell_center(m.wall_row, m.wall_col)
        np.testing.assert_allclose(row[3:5], crossing, atol=1e-6)
        lower, upper, left, right = m.gates  # MazeLayout.random's order
        cycle = [lower, right, upper, left]  # BL-BR, BR-TR, TR-TL, TL-BL
        np.testing.assert_allclose(row[5:].reshape(4, 2), [m.cell_center(*g) for g in cycle], atol=1e-6)


def test_leading_axes_and_tensors_keep_their_form() -> None:
    obs = _obs(_layouts(6)).reshape(2, 3, OBS_DIM)
    enc = ObsEncoding("maze_layout", OBS_DIM)
    flat = enc(obs.reshape(6, OBS_DIM))
    np.testing.assert_array_equal(enc(obs), flat.reshape(2, 3, 13))
    for i in range(6):  # one row at a time (acting) gives the batch's numbers
        np.testing.assert_array_equal(enc(obs.reshape(6, OBS_DIM)[i]), flat[i])
    t = enc(torch.from_numpy(obs))
    assert isinstance(t, torch.Tensor)
    np.testing.assert_array_equal(t.numpy(), flat.reshape(2, 3, 13))


def test_raw_hands_back_its_input() -> None:
    obs = _obs(_layouts(2))
    assert ObsEncoding("raw", OBS_DIM)(obs) is obs
    assert ObsEncoding("raw", OBS_DIM).dim == OBS_DIM


def test_a_grid_that_is_not_a_four_room_layout_is_refused_by_row() -> None:
    layouts = _layouts(5)
    obs = _obs(layouts)
    m = layouts[3]
    gate = m.gates[0]
    obs[3, 3 + gate[0] * SIDE + gate[1]] = 1.0  # one gate walled up
    obs[4, 3:] = 0.0  # an empty grid (what an all-zero absorbing state would carry)
    with pytest.raises(ValueError, match=r"observation row 3 \(of 5; 2 bad\)"):
        ObsEncoding("maze_layout", OBS_DIM)(obs)
    assert Mazes.from_obs(obs).four_room().tolist() == [True, True, True, False, False]
    for _ in range(2):  # acting on one bad observation refuses it every time, not once
        with pytest.raises(ValueError, match=r"observation row 0 \(of 1; 1 bad\)"):
            ObsEncoding("maze_layout", OBS_DIM)(obs[3])


def test_only_a_maze_observation_can_be_encoded() -> None:
    with pytest.raises(ValueError, match="needs the maze observation"):
        ObsEncoding("maze_layout", 20)  # pick_place
    with pytest.raises(ValueError, match="unknown obs_encoding"):
        ObsEncoding("walls", OBS_DIM)
    with pytest.raises(ValueError, match="obs_encoding must be one of"):
        make_config("cpu", {"obs_encoding": "walls"})
    with pytest.raises(ValueError, match="width 124"):
        ObsEncoding("maze_layout", OBS_DIM)(np.zeros((2, 125), np.float32))


def test_an_agent_encodes_raw_observations_before_normalising() -> None:
    cfg = make_config("cpu", {"hidden": 16, "layers": 2, "bf16": False, "obs_encoding": "maze_layout"})
    agent = SACAgent(OBS_DIM, 3, 4, cfg)
    assert agent.actor.trunk[0].in_features == 13 + 3
    obs = _obs(_layouts(8))
    goal = np.random.default_rng(2).uniform(0.5, 1.2, (8, 3)).astype(np.float32)
    agent.update_normalizers(obs, goal)
    enc = ObsEncoding("maze_layout", OBS_DIM)(obs).astype(np.float64)
    np.testing.assert_allclose(agent.obs_norm.mean, enc.mean(0), rtol=1e-6)
    expected = torch.cat(
        [
            agent.obs_norm.normalize(torch.from_numpy(enc).float()),
            agent.goal_norm.normalize(torch.from_numpy(goal)),
        ],
        -1,
    )
    torch.testing.assert_close(agent.inputs(obs, goal), expected)
    torch.testing.assert_close(agent.inputs(torch.from_numpy(obs), goal), expected)
    assert agent.act(obs, goal, deterministic=True).shape == (8, 4)
