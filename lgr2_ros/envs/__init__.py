"""The four LGR2 tasks (plus reach) as gymnasium goal environments, registered on import."""

from __future__ import annotations

import gymnasium as gym

# id -> (entry point, max episode steps = k x n from DESIGN.md section 4)
TASKS: dict[str, tuple[str, str, int]] = {
    "maze": ("lgr2/Maze-v0", "lgr2_ros.envs.maze:MazeEnv", 15 * 15),
    "pick_place": ("lgr2/PickPlace-v0", "lgr2_ros.envs.pick_place:PickPlaceEnv", 7 * 7),
    "bin": ("lgr2/Bin-v0", "lgr2_ros.envs.bin:BinEnv", 8 * 8),
    "kitchen": ("lgr2/Kitchen-v0", "lgr2_ros.envs.kitchen:KitchenEnv", 17 * 17),
    "reach": ("lgr2/Reach-v0", "lgr2_ros.envs.pick_place:ReachEnv", 50),
}

for _task, (_id, _entry, _steps) in TASKS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, max_episode_steps=_steps)


def make(task: str, **kwargs: object) -> gym.Env:
    """``gymnasium.make`` by task name (maze, pick_place, bin, kitchen, reach)."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; tasks are {', '.join(TASKS)}")
    return gym.make(TASKS[task][0], **kwargs)
