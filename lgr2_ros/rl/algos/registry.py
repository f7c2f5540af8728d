"""Which module serves which algorithm and which exported policy kind.

Both tables name ``module:Class`` and import on first use, so ``lgr2 train --algo sac`` never
imports the hierarchy and loading a flat policy never pulls in the hierarchical one.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from lgr2_ros.rl.algos.base import Algorithm
from lgr2_ros.rl.core.policy_io import PolicyLoadError, check_task, read_metadata

ALGORITHMS: dict[str, str] = {
    "sac": "lgr2_ros.rl.algos.sac_her:SACHER",
    "l2r": "lgr2_ros.rl.algos.l2r:L2R",
    "lgr2": "lgr2_ros.rl.algos.lgr2:LGR2",
    "lgr2_no_her": "lgr2_ros.rl.algos.lgr2:LGR2NoHER",
    "hier": "lgr2_ros.rl.algos.hier:HIER",
    "hac": "lgr2_ros.rl.algos.hac:HAC",
    "dac": "lgr2_ros.rl.algos.dac:DAC",
}

# An exported folder's ``kind`` -> the class whose ``from_folder(folder, meta)`` loads it.
POLICY_KINDS: dict[str, str] = {
    "flat": "lgr2_ros.rl.core.policy_io:FlatPolicy",
    "hierarchical": "lgr2_ros.rl.algos.hierarchy:HierarchicalPolicy",
}


def _resolve(target: str) -> type:
    module_name, cls_name = target.split(":")
    return getattr(importlib.import_module(module_name), cls_name)


def register_algorithm(name: str, target: str) -> None:
    """Add an algorithm ("module:Class") without editing this file, e.g. from a plug-in."""
    ALGORITHMS[name] = target


def algorithm_class(name: str) -> type[Algorithm]:
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; choose from {sorted(ALGORITHMS)}")
    return _resolve(ALGORITHMS[name])


def load_policy(folder: str | Path, env=None, task: str | None = None):
    """Load an exported policy; checks format, checksums, task name and the env's dimensions."""
    folder = Path(folder)
    meta = read_metadata(folder)
    check_task(meta, env, task)
    target = POLICY_KINDS.get(meta["kind"])
    if target is None:
        raise PolicyLoadError(
            f"{folder}: unknown policy kind {meta['kind']!r} (known: {sorted(POLICY_KINDS)})"
        )
    return _resolve(target).from_folder(folder, meta)
