"""Training for the camera: the block as perception reports it, and randomized dynamics.

On the ROS graph with ``poses: perceived`` a policy sees the block through the camera: a
position only (perception fits no orientation, so the block's angular velocity reads 0),
updated at the camera rate, some ticks late, off by a few millimetres (more with the gripper
near the block), held at its last value while the fingers hide it (or moved with the gripper, as perception's
tracker does), and seen through a camera
whose extrinsics carry a hand-eye calibration's error. ``SimToReal`` gives an environment's
observations the same faults, and randomizes the dynamics a real arm differs in (block mass
and friction, servo gains, control-period jitter), so a policy can be trained for them
(``Config.sim_to_real``) or measured against them (``lgr2 evaluate --sim-to-real``).

The reward and the achieved goal stay the simulator's truth: HER relabels with what really
happened, as the paper's sim-to-real training does. Every option is off by default.
Velocities are finite differences of the reported poses between ticks, the way the graph's
observation builder makes them, or ``fixed_velocity`` everywhere (the paper's hardware trick).
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

# the stream of this wrapper's draws, apart from the env's and the agent's
_STREAM = 0x5172
TASKS = ("pick_place", "bin", "reach")
ARM_ACTUATORS = ("grip_x", "grip_y", "grip_z")


@dataclass(frozen=True)
class SimToRealOptions:
    """What differs from the simulator's truth; the defaults change nothing."""

    camera_every: int = 1  # a new block estimate every N ticks (25 Hz control: 2 for a 15 Hz camera)
    latency_ticks: int = 0  # an estimate shows the block as it was N ticks before
    latency_ticks_max: int = 0  # > latency_ticks: each episode draws N from U{latency_ticks..this}
    block_noise_m: float = 0.0  # per-axis std of an estimate's error, gripper far from the block
    block_noise_near_m: float = 0.0  # the same with the gripper within near_m of the block
    block_bias_near_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # mean error, gripper near (xyz)
    near_m: float = 0.06
    occlusion_radius_m: float = 0.0  # the estimate holds while the gripper is this close (0: never)
    hidden_follows_gripper: bool = False  # a hidden block moves with the gripper (perception's tracker)
    bin_noise_m: float = 0.0  # per-axis std of the bin estimate's error
    zero_block_angvel: bool = False  # perception gives no orientation: angular velocity reads 0
    extrinsics_m: float = 0.0  # per-episode std of the camera position error (per axis)
    extrinsics_deg: float = 0.0  # per-episode std of the camera rotation error (per axis)
    mass_scale: tuple[float, float] = (1.0, 1.0)  # block mass x U(lo, hi) per episode
    friction_scale: tuple[float, float] = (1.0, 1.0)  # block sliding friction x U(lo, hi)
    gain_scale: tuple[float, float] = (1.0, 1.0)  # arm servo stiffness and damping x U(lo, hi)
    substep_jitter: int = 0  # each control period lasts n_substeps + U{-j..j} substeps
    fixed_velocity: float | None = None  # every velocity entry this constant (use_fixed_velocity)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SimToRealOptions:
        """The options of a mapping (``Config.sim_to_real``); unknown keys and bad values refused."""
        known = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ValueError(f"unknown sim_to_real option(s) {unknown}; options are {sorted(known)}")
        typed: dict[str, Any] = {}
        for key, value in values.items():
            default = known[key].default
            try:
                if isinstance(default, tuple):
                    v = tuple(float(x) for x in value)
                    if len(v) != len(default):
                        raise ValueError
                elif isinstance(default, bool):
                    if not isinstance(value, bool):
                        raise ValueError
                    v = value
                elif isinstance(default, int):
                    if isinstance(value, bool) or int(value) != value:
                        raise ValueError
                    v = int(value)
                elif value is None:
                    v = None
                else:
                    v = float(value)
            except (TypeError, ValueError):
                want = f"{len(default)} numbers" if isinstance(default, tuple) else type(default).__name__
                raise ValueError(f"sim_to_real option {key!r} must be {want}, got {value!r}") from None
            typed[key] = v
        return cls(**typed)

    def __post_init__(self) -> None:
        if self.camera_every < 1 or self.latency_ticks < 0 or self.substep_jitter < 0:
            raise ValueError("camera_every must be >= 1, latency_ticks and substep_jitter >= 0")
        if self.latency_ticks_max and self.latency_ticks_max < self.latency_ticks:
            raise ValueError(
                f"latency_ticks_max ({self.latency_ticks_max}) must be 0 (a fixed latency) or at least "
                f"latency_ticks ({self.latency_ticks})"
            )
        stds = (self.block_noise_m, self.block_noise_near_m, self.bin_noise_m, self.extrinsics_m)
        if min(stds) < 0 or self.extrinsics_deg < 0 or self.near_m < 0 or self.occlusion_radius_m < 0:
            raise ValueError("noise, extrinsics errors and distances must be >= 0")
        for name in ("mass_scale", "friction_scale", "gain_scale"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(f"{name} must be (lo, hi) with 0 < lo <= hi, got {(lo, hi)}")

    @property
    def changes_observation(self) -> bool:
        dyn = {"mass_scale", "friction_scale", "gain_scale", "substep_jitter"}
        return any(getattr(self, f.name) != f.default for f in dataclasses.fields(self) if f.name not in dyn)

    @property
    def randomizes_dynamics(self) -> bool:
        return (
            self.mass_scale != (1.0, 1.0)
            or self.friction_scale != (1.0, 1.0)
            or self.gain_scale != (1.0, 1.0)
            or self.substep_jitter > 0
        )


def _rotation(rng: np.random.Generator, std_deg: float) -> np.ndarray:
    """A small random rotation matrix: per-axis angles ~ N(0, std_deg)."""
    angles = np.deg2rad(rng.normal(0.0, std_deg, 3)) if std_deg > 0 else np.zeros(3)
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, angles / max(np.linalg.norm(angles), 1e-12), np.linalg.norm(angles))
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


class SimToReal(gym.Wrapper):
    """``env`` whose observations carry perception's faults and whose dynamics are randomized.

    Draws come from the reset's seed (a seeded episode is the same episode again, also after
    a resumed run), else from the wrapper's own stream.
    """

    def __init__(self, env: gym.Env, options: SimToRealOptions) -> None:
        super().__init__(env)
        u = env.unwrapped
        task = getattr(u, "task_name", type(u).__name__)
        if task not in TASKS:
            raise ValueError(f"sim_to_real models a camera on the block: tasks {TASKS}, not {task}")
        self.opts = options
        self.layout = {k: slice(*v) for k, v in u.obs_layout.items()}
        self.dt = u.n_substeps * u.model.opt.timestep
        m = u.model
        block = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "block")
        self._block_body = block
        self._block_geoms = np.flatnonzero(m.geom_bodyid == block)
        self._arm = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in ARM_ACTUATORS])
        self._nominal = {
            "mass": float(m.body_mass[block]),
            "inertia": m.body_inertia[block].copy(),
            "friction": m.geom_friction[self._block_geoms, 0].copy(),
            "gain": m.actuator_gainprm[self._arm, 0].copy(),
            "bias": m.actuator_biasprm[self._arm, 1:3].copy(),
            "substeps": int(u.n_substeps),
        }
        self._unseeded = np.random.default_rng(_STREAM)
        self._rng = self._unseeded
        self._history: deque[np.ndarray] = deque(maxlen=options.latency_ticks + 1)
        self._tick = 0
        self._estimate = np.zeros(3)
        self._offset = np.zeros(3)  # estimate - gripper at the last camera estimate
        self._bin_estimate = np.zeros(3)
        self._previous: np.ndarray | None = None  # the last observation handed out (finite differences)
        self._camera = (np.eye(3), np.zeros(3), np.zeros(3))  # rotation error, camera position, shift

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self._rng = self._unseeded if seed is None else np.random.default_rng([seed, _STREAM])
        self._randomize_dynamics()
        obs, info = self.env.reset(seed=seed, options=options)
        o = self.opts
        cam = self.env.unwrapped.camera_info().position
        self._camera = (_rotation(self._rng, o.extrinsics_deg), cam, self._rng.normal(0.0, o.extrinsics_m, 3))
        latency = o.latency_ticks
        if o.latency_ticks_max > latency:  # one latency per episode, as a camera pipeline keeps its lag
            latency = int(self._rng.integers(latency, o.latency_ticks_max + 1))
        self._history = deque(maxlen=latency + 1)
        self._tick = 0
        self._previous = None
        return self._observe(obs, first=True), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        u = self.env.unwrapped
        j = self.opts.substep_jitter
        if j:
            u.n_substeps = self._nominal["substeps"] + int(self._rng.integers(-j, j + 1))
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._tick += 1
        return self._observe(obs), reward, terminated, truncated, info

    def close(self) -> None:
        u = self.env.unwrapped
        u.n_substeps = self._nominal["substeps"]
        super().close()

    # -- the faults ---------------------------------------------------------------------------
    def _randomize_dynamics(self) -> None:
        if not self.opts.randomizes_dynamics:
            return
        o, m, n = self.opts, self.env.unwrapped.model, self._nominal
        mass = self._rng.uniform(*o.mass_scale)
        m.body_mass[self._block_body] = n["mass"] * mass
        m.body_inertia[self._block_body] = n["inertia"] * mass
        m.geom_friction[self._block_geoms, 0] = n["friction"] * self._rng.uniform(*o.friction_scale)
        gain = self._rng.uniform(*o.gain_scale)
        m.actuator_gainprm[self._arm, 0] = n["gain"] * gain
        m.actuator_biasprm[self._arm, 1:3] = n["bias"] * gain

    def _seen(self, p: np.ndarray) -> np.ndarray:
        """Where a camera with a calibration error places a world point ``p``."""
        rot, cam, shift = self._camera
        return rot @ (p - cam) + cam + shift

    def _observe(self, obs: dict[str, np.ndarray], first: bool = False) -> dict[str, np.ndarray]:
        o, lay = self.opts, self.layout
        if not o.changes_observation:
            return obs
        x = obs["observation"].copy()
        grip, block = x[lay["gripper_pos"]], x[lay["block_pos"]].copy()
        self._history.append(block)
        near = float(np.linalg.norm(block - grip)) <= o.near_m
        hidden = o.occlusion_radius_m > 0 and float(np.linalg.norm(block - grip)) <= o.occlusion_radius_m
        if first or (self._tick % o.camera_every == 0 and not hidden):
            std = o.block_noise_near_m if near else o.block_noise_m
            bias = np.asarray(o.block_bias_near_m) if near else np.zeros(3)
            self._estimate = self._seen(self._history[0]) + bias + self._rng.normal(0.0, std, 3)
            self._offset = self._estimate - grip
        elif hidden and o.hidden_follows_gripper:
            self._estimate = grip + self._offset
        if (first or self._tick % o.camera_every == 0) and "bin_pos" in lay:
            truth = x[lay["bin_pos"]]
            self._bin_estimate = self._seen(truth) + self._rng.normal(0.0, o.bin_noise_m, 3)
        x[lay["block_pos"]] = self._estimate
        x[lay["block_rel_gripper"]] = self._estimate - grip
        if "bin_pos" in lay:
            x[lay["bin_pos"]] = self._bin_estimate
        self._velocities(x, first)
        self._previous = x
        return {**obs, "observation": x}

    def _velocities(self, x: np.ndarray, first: bool) -> None:
        lay, prev = self.layout, self._previous
        parts = ("block_linvel", "block_angvel", "gripper_vel")
        if self.opts.fixed_velocity is not None:
            for name in parts:
                x[lay[name]] = self.opts.fixed_velocity
            return
        if first or prev is None:
            for name in parts:
                x[lay[name]] = 0.0
            return
        for pos, vel in (("block_pos", "block_linvel"), ("gripper_pos", "gripper_vel")):
            x[lay[vel]] = (x[lay[pos]] - prev[lay[pos]]) / self.dt
        if self.opts.zero_block_angvel:
            x[lay["block_angvel"]] = 0.0
