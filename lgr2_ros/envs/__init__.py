"""The LGR2 tasks (and reach, and the easy maze) as gymnasium goal environments, registered on import.

Ids and episode lengths come from ``lgr2_ros.world.tasks``; the classes behind them are named here.
"""

from __future__ import annotations

import gymnasium as gym

from lgr2_ros.world.tasks import TASKS

ENTRY_POINTS: dict[str, str] = {
    "maze": "lgr2_ros.envs.maze:MazeEnv",
    "pick_place": "lgr2_ros.envs.pick_place:PickPlaceEnv",
    "bin": "lgr2_ros.envs.bin:BinEnv",
    "kitchen": "lgr2_ros.envs.kitchen:KitchenEnv",
    "reach": "lgr2_ros.envs.pick_place:ReachEnv",
    "easy_maze": "lgr2_ros.envs.maze:EasyMazeEnv",
}

for _spec in TASKS.values():
    if _spec.gym_id not in gym.registry:
        gym.register(id=_spec.gym_id, entry_point=ENTRY_POINTS[_spec.name], max_episode_steps=_spec.horizon)


def env_id(task: str) -> str:
    """A short task name or any registered gymnasium id (e.g. ``FetchReach-v4``)."""
    return TASKS[task].gym_id if task in TASKS else task


def make(task: str, **kwargs: object) -> gym.Env:
    """``gymnasium.make`` by task name (maze, pick_place, bin, kitchen, reach, easy_maze) or by a
    gymnasium id; gymnasium-robotics' Fetch ids register on demand (for reference benchmarks)."""
    gid = env_id(task)
    if gid.startswith("Fetch"):
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
    elif gid not in gym.registry:
        raise ValueError(f"unknown task {task!r}; tasks are {', '.join(TASKS)}")
    return gym.make(gid, **kwargs)


def horizon(env: gym.Env) -> int:
    """Episode length from the TimeLimit registration (every goal task here has one)."""
    steps = env.spec.max_episode_steps if env.spec is not None else None
    if not steps:
        raise ValueError(f"{env} has no TimeLimit; the episode replay buffer needs a fixed horizon")
    return int(steps)
