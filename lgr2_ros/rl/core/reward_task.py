"""Which task a ``RewardParams`` record serves: one check for every consumer of reward parameters.

A record names the task it was translated for. The algorithms' r_phi (``rl.algos.l2r``),
``lgr2 train`` / ``lgr2 evaluate`` and the planner and evaluate nodes accept it only for
that task, as policies are accepted only for theirs (``policy_io.check_task``). A variant of a
task takes that task's records (``TaskSpec.variant_of``): maze parameters serve the easy maze.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lgr2_ros.language import RewardParams

from lgr2_ros.world.tasks import TASKS


class RewardParamsError(ValueError):
    """Reward parameters that cannot serve here: unreadable, invalid, or made for another task."""


def reward_task(task: str) -> str:
    """The task whose reward parameters ``task`` takes (itself, but "maze" for the easy maze)."""
    return TASKS[task].base if task in TASKS else task


def check_reward_task(params: RewardParams | Mapping[str, Any], task: str) -> None:
    """Raise ``RewardParamsError`` naming both tasks unless ``params`` (a record or its JSON
    object) were made for ``task``."""
    if isinstance(params, Mapping):
        made_for = params.get("task")
    elif hasattr(params, "task"):
        made_for = params.task
    else:
        raise RewardParamsError(f"reward params must be a JSON object, got {type(params).__name__}")
    if made_for != reward_task(task):
        raise RewardParamsError(f"reward params were made for task {made_for!r}, not {task!r}")


def load_reward_params(source: str | Path | Mapping[str, Any], task: str) -> RewardParams:
    """A validated ``RewardParams`` for ``task`` from a JSON file's path or a mapping.

    Every failure (unreadable file, not JSON, invalid record, another task) is one
    ``RewardParamsError`` line that names the file.
    """
    from lgr2_ros.language import RewardParams, TranslationError

    where = "" if isinstance(source, Mapping) else f"{source}: "
    if isinstance(source, Mapping):
        data: Any = dict(source)
    else:
        try:
            text = Path(source).read_text()
        except OSError as e:
            raise RewardParamsError(f"{where}cannot read reward params ({e.strerror or e})") from None
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise RewardParamsError(f"{where}reward params are not JSON ({e})") from None
    try:
        check_reward_task(data, task)
        return RewardParams.from_dict(data)  # from_dict re-validates: a hand-edited file is not trusted
    except (RewardParamsError, TranslationError) as e:
        raise RewardParamsError(f"{where}{e}") from None
