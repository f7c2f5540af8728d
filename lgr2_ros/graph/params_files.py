"""The shipped parameter files (config/*.yaml, ros2 param file format) and how a launcher reads them.

``config/lgr2.yaml`` holds what every task shares, ``config/<task>.yaml`` what differs per task;
a later file overrides an earlier one, and the graph-level choices (``graph_params``) override
both. A file's top-level keys are node names (``controller`` or ``/controller``) or ``/**`` (every
node), each with a ``ros__parameters`` mapping. Pure Python (PyYAML, no rclpy), so the launch
file can use it under ros2 launch.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from lgr2_ros.graph.defaults import NODE_DEFAULTS, check_value

COMMON = "lgr2.yaml"
_HERE = Path(__file__).resolve()
# the source checkout (or an editable install), a colcon / setup.py install prefix, a venv
_CANDIDATES = (
    _HERE.parents[2] / "config",
    *((_HERE.parents[5] / "share" / "lgr2_ros" / "config",) if len(_HERE.parents) > 5 else ()),
    Path(sys.prefix) / "share" / "lgr2_ros" / "config",
)


def config_dir() -> Path:
    """Where the shipped files are: the first candidate holding ``lgr2.yaml``."""
    for d in _CANDIDATES:
        if (d / COMMON).is_file():
            return d
    raise FileNotFoundError(f"no {COMMON} in {', '.join(map(str, _CANDIDATES))}")


def shipped_files(task: str) -> list[Path]:
    """The common file, then the task's file when there is one."""
    d = config_dir()
    return [d / COMMON, *([d / f"{task}.yaml"] if (d / f"{task}.yaml").is_file() else [])]


# parameters every rclpy node declares itself, which a file may set too
_RCLPY_PARAMS = {"use_sim_time": False}


def read(path: Path | str) -> dict[str, dict[str, Any]]:
    """``{node or "**": {name: value}}`` of one file, every name declared and every value valid.

    Raises ValueError naming the file and what is wrong with it.
    """
    import yaml

    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ValueError(f"{path}: {e}") from None
    if not isinstance(doc, Mapping):
        raise ValueError(f"{path}: expected '<node>: ros__parameters: {{...}}' entries")
    out: dict[str, dict[str, Any]] = {}
    for key, body in doc.items():
        node = str(key).lstrip("/")
        if node != "**" and node not in NODE_DEFAULTS:
            raise ValueError(f"{path}: unknown node {key!r} (nodes: {', '.join(NODE_DEFAULTS)}, /**)")
        if not isinstance(body, Mapping) or set(body) != {"ros__parameters"}:
            raise ValueError(f"{path}: {key}: expected a single 'ros__parameters' mapping")
        params = body["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise ValueError(f"{path}: {key}: ros__parameters must be a mapping")
        for name, value in params.items():
            for target in NODE_DEFAULTS if node == "**" else (node,):
                if name in _RCLPY_PARAMS:
                    why = None if type(value) is bool else f"{target}.{name}: expected true or false"
                else:
                    why = check_value(target, name, value)
                if why:
                    raise ValueError(f"{path}: {why}")
        out.setdefault(node, {}).update(params)
    return out


def load(paths: Iterable[Path | str]) -> dict[str, dict[str, Any]]:
    """Each node's parameters from ``paths`` in order (a later file wins; ``/**`` first per file)."""
    merged: dict[str, dict[str, Any]] = {}
    for path in paths:
        entries = read(path)
        for node in NODE_DEFAULTS:
            values = {**entries.get("**", {}), **entries.get(node, {})}
            if values:
                merged.setdefault(node, {}).update(values)
    return merged


def with_files(files: Mapping[str, Mapping[str, Any]], graph: Mapping[str, Mapping[str, Any]]) -> dict:
    """The graph's nodes (``graph_params``, in its order) with the files' values under their own."""
    return {node: {**files.get(node, {}), **params} for node, params in graph.items()}
