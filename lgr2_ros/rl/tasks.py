"""Task names -> gymnasium environments (ours, or gymnasium-robotics Fetch for comparison)."""

from __future__ import annotations

import gymnasium as gym

TASK_IDS: dict[str, str] = {
    "maze": "lgr2/Maze-v0",
    "pick_place": "lgr2/PickPlace-v0",
    "bin": "lgr2/Bin-v0",
    "kitchen": "lgr2/Kitchen-v0",
    "reach": "lgr2/Reach-v0",
}


def env_id(task: str) -> str:
    """A short task name or any registered gymnasium id (e.g. ``FetchReach-v4``)."""
    return TASK_IDS.get(task, task)


def make_env(task: str, **kwargs) -> gym.Env:
    """Create a task's environment, registering our tasks or the Fetch ones on demand."""
    gid = env_id(task)
    if gid.startswith("lgr2/"):
        import lgr2_ros.envs  # noqa: F401  (registers the lgr2/* ids)
    elif gid.startswith("Fetch"):
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
    return gym.make(gid, **kwargs)


def horizon(env: gym.Env) -> int:
    """Episode length from the TimeLimit registration (every goal task here has one)."""
    steps = env.spec.max_episode_steps if env.spec is not None else None
    if not steps:
        raise ValueError(f"{env} has no TimeLimit; the episode replay buffer needs a fixed horizon")
    return int(steps)


def default_k(horizon_steps: int) -> int:
    """Ticks per subgoal when none is given: round(sqrt(horizon)), DESIGN.md section 4 (maze 15,
    pick_place 7, bin 8, kitchen 17), so both levels face horizons of about sqrt(horizon) decisions."""
    return round(horizon_steps**0.5)
