"""House rules that keep the pure cores free of ROS."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ROS_ALLOWED = (ROOT / "lgr2_ros" / "nodes", ROOT / "lgr2_msgs_py")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_only_nodes_and_the_msgs_package_import_rclpy() -> None:
    offenders = [
        str(p.relative_to(ROOT))
        for p in (ROOT / "lgr2_ros").rglob("*.py")
        if not any(p.is_relative_to(a) for a in ROS_ALLOWED) and "rclpy" in _imports(p)
    ]
    assert offenders == []


def test_every_cli_command_module_and_bench_exists() -> None:
    import importlib.util

    from lgr2_ros.bench import BENCHES
    from lgr2_ros.cli import COMMANDS

    missing = [m for m, _ in COMMANDS.values() if importlib.util.find_spec(m) is None]
    missing += [m for m in BENCHES.values() if importlib.util.find_spec(m) is None]
    assert missing == []
