"""The evaluator's pure parts: an instruction in words for an episode's goal, and the tick budget."""

from __future__ import annotations

from typing import Any

from lgr2_ros.world.tasks import spec


def instruction_for(task: str, episode: dict[str, Any]) -> str:
    """What a person would type for this episode (the language stage turns it back into g*)."""
    x, y, z = episode["goal"]
    if task == "pick_place":
        return f"pick up the block and hold it at x {x:.3f}, y {y:.3f}, z {z:.3f}"
    if task == "bin":
        bx, by = episode["bin"][:2]
        return f"put the block in the bin at x {bx:.3f}, y {by:.3f}"
    if task == "maze":
        return f"move the gripper to x {x:.3f}, y {y:.3f}"
    if task == "kitchen":  # joint values: door and knob in rad, the burner slide in m
        return (
            f"open the microwave to {x:.3f} rad and turn the bottom burner knob to {y:.3f} rad, "
            f"slide {z:.4f} m"
        )
    raise ValueError(f"no instruction template for task {task!r}")


def max_ticks(task: str) -> int:
    """The episode length k x n."""
    return spec(task).horizon
