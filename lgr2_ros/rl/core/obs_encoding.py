"""Observation encodings: a fixed rewrite of the raw observation that an agent's networks see.

``raw`` hands the networks the environment's observation as it is. ``maze_layout`` is for the
maze, whose observation carries its layout as a square grid of wall cells (121 of them at
11 x 11) after the gripper xyz. Every layout the generator makes is fixed by its two wall lines
and four gates (``maze_layout.MazeLayout``), so the encoding replaces the cells by those ten
numbers in metres, in the frame the gripper and the goals are in. A network then compares the
gripper and the goal with a wall line or a gate by subtraction, instead of first learning
where 121 cells put the walls from the layouts it has seen.

The rewrite has no parameters. It is applied where observations enter an agent (acting,
updates, normaliser statistics) and in the exported policies, so the replay buffers, r_phi and
the ROS topics keep the raw observation.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import torch

from lgr2_ros.world.maze_route import GRID_START, Mazes, grid_side

ENCODINGS = ("raw", "maze_layout")
_LAYOUT_FEATURES = 2 + 4 * 2  # wall_x, wall_y, four gate centres (x, y)


@dataclass(frozen=True)
class ObsEncoding:
    """``name`` applied to raw observations of width ``obs_dim``; ``dim`` is the encoded width."""

    name: str
    obs_dim: int

    def __post_init__(self) -> None:
        if self.name not in ENCODINGS:
            raise ValueError(f"unknown obs_encoding {self.name!r}; choose from {list(ENCODINGS)}")
        if self.name == "maze_layout":
            try:
                grid_side(self.obs_dim)
            except ValueError as exc:
                raise ValueError(f"obs_encoding maze_layout needs the maze observation: {exc}") from exc

    @property
    def dim(self) -> int:
        return GRID_START + _LAYOUT_FEATURES if self.name == "maze_layout" else self.obs_dim

    def __call__(self, obs: np.ndarray | torch.Tensor) -> np.ndarray | torch.Tensor:
        """Encoded observations (..., dim); ``raw`` returns its input itself, tensors included."""
        if self.name == "raw":
            return obs
        x = np.asarray(obs, np.float32)
        if x.shape[-1] != self.obs_dim:
            raise ValueError(f"expected observations of width {self.obs_dim}, got shape {x.shape}")
        flat = x.reshape(-1, self.obs_dim)
        # acting sees one episode's grid tick after tick: remembered; batches are parsed in one pass
        one = flat.shape[0] == 1
        layout = _one_layout(flat[0, GRID_START:].tobytes())[None] if one else _layouts(flat)
        out = np.concatenate([flat[:, :GRID_START], layout], axis=1).reshape(*x.shape[:-1], self.dim)
        return torch.from_numpy(out) if isinstance(obs, torch.Tensor) else out


def _layouts(flat: np.ndarray) -> np.ndarray:
    """(N, 10) float32 wall lines and gates of maze observations (N, obs_dim); bad grids raise."""
    mazes = Mazes.from_obs(flat)
    bad = np.flatnonzero(~mazes.four_room())
    if bad.size:
        raise ValueError(
            f"obs_encoding maze_layout: the wall grid of observation row {int(bad[0])} "
            f"(of {flat.shape[0]}; {bad.size} bad) is not a four-room layout of one wall column, "
            "one wall row and four gates"
        )
    lines = np.stack([mazes.wall_x, mazes.wall_y], axis=1)
    return np.concatenate([lines, mazes.gates.reshape(-1, 8)], axis=1).astype(np.float32)


@functools.lru_cache(maxsize=64)
def _one_layout(grid: bytes) -> np.ndarray:
    """``_layouts`` of one float32 grid, remembered: a policy acting tick by tick sees the same
    layout for a whole episode, and parsing it costs more than the actor's forward pass."""
    cells = np.frombuffer(grid, np.float32)
    out = _layouts(np.concatenate([np.zeros(GRID_START, np.float32), cells])[None])[0]
    out.flags.writeable = False
    return out
