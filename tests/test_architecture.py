"""House rules: the pure cores stay free of ROS, and dependencies point one way.

The import graph is read from the source with ``ast``: every ``import`` and ``from ... import``
wherever it stands (inside functions and ``TYPE_CHECKING`` blocks included), and every string
literal that names one of our modules (``"lgr2_ros.rl.algos.lgr2:LGR2"`` in a registry is an
import deferred to ``importlib``). Layers, lowest first:

    world, share, lgr2_msgs_py  <-  envs, language  <-  rl.core  <-  rl.algos  <-  rl.training
        <-  graph, control, perception, bagio (the pure ROS cores)  <-  nodes  <-  cli

A module may import its own layer unit and any lower one; the pure cores may import each other.
Beside that, no two siblings of any package (modules or sub-packages) may import each other in
a circle.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ROS_ALLOWED = (ROOT / "lgr2_ros" / "nodes", ROOT / "lgr2_msgs_py")
TOP = ("lgr2_ros", "lgr2_msgs_py")
CORES = {"graph", "control", "perception", "bagio"}
RANK: dict[str, int] = {
    "world": 0,
    "share": 0,
    "argtypes": 0,
    "lgr2_msgs_py": 0,
    "envs": 1,
    "language": 1,
    "rl": 2,
    "rl.core": 2,
    "analysis": 2,  # statistics and the results page: numpy, matplotlib, rliable
    "rl.algos": 3,
    "rl.training": 4,
    **dict.fromkeys(CORES, 5),
    "nodes": 6,
    "cli": 7,
    "": 7,  # lgr2_ros/__init__.py
}
_MODULE_STRING = re.compile(r"^(?:lgr2_ros|lgr2_msgs_py)(?:\.\w+)+(?::\w+)?$")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


def package_sources(root: Path = ROOT) -> dict[str, str]:
    """Module name -> source for every module of our two packages (a package is its __init__)."""
    out = {}
    for top in TOP:
        for path in sorted((root / top).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path.read_text()
    return out


def references(module: str, source: str, known: set[str]) -> set[str]:
    """The modules of ours that ``module`` imports or names, each resolved to a known module."""
    raw: set[str] = set()
    is_package = any(k.startswith(f"{module}.") for k in known)
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            raw |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".") if is_package else module.split(".")[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            raw.add(base)
            raw |= {f"{base}.{a.name}" for a in node.names}
        elif (
            isinstance(node, ast.Constant)
            and isinstance(node.value, str)
            and _MODULE_STRING.match(node.value)
        ):
            raw.add(node.value.split(":")[0])
    out = set()
    for name in raw:
        parts = name.split(".")
        while parts and ".".join(parts) not in known:
            parts.pop()
        if parts and ".".join(parts) != module:
            out.add(".".join(parts))
    return out


def unit(module: str) -> str:
    """The layer of a module: ``rl.core`` for lgr2_ros.rl.core.sac, ``envs`` for lgr2_ros.envs.maze."""
    parts = module.split(".")
    if parts[0] == "lgr2_msgs_py":
        return "lgr2_msgs_py"
    inner = parts[1:]
    if inner[:1] == ["rl"] and len(inner) > 1:
        return f"rl.{inner[1]}"
    return inner[0] if inner else ""


def import_graph(sources: Mapping[str, str]) -> dict[str, set[str]]:
    known = set(sources)
    return {m: references(m, s, known) for m, s in sources.items()}


def back_imports(graph: Mapping[str, set[str]]) -> list[str]:
    """Every import of a higher layer (or a same-rank neighbour that is not a pure core)."""
    bad = []
    for module, targets in sorted(graph.items()):
        mine = unit(module)
        for target in sorted(targets):
            theirs = unit(target)
            if theirs == mine or RANK[theirs] < RANK[mine] or {mine, theirs} <= CORES:
                continue
            bad.append(f"{module} ({mine or 'lgr2_ros'}) imports {target} ({theirs})")
    return bad


def sibling_circles(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """Circles among the children of every package: lgr2_ros.rl.core -> lgr2_ros.rl.algos -> ... -> itself."""
    edges: dict[str, set[str]] = {}
    for module, targets in graph.items():
        for target in targets:
            a, b = module.split("."), target.split(".")
            common = 0
            while common < min(len(a), len(b)) and a[common] == b[common]:
                common += 1
            if common == min(len(a), len(b)):
                continue  # a package and its own descendant: not siblings
            src, dst = ".".join(a[: common + 1]), ".".join(b[: common + 1])
            edges.setdefault(src, set()).add(dst)
    circles, done = [], set()

    def visit(node: str, path: list[str]) -> None:
        if node in path:
            circles.append([*path[path.index(node) :], node])
            return
        if node in done:
            return
        for nxt in sorted(edges.get(node, ())):
            visit(nxt, [*path, node])
        done.add(node)

    for start in sorted(edges):
        visit(start, [])
    return circles


def test_only_nodes_and_the_msgs_package_import_rclpy() -> None:
    offenders = [
        str(p.relative_to(ROOT))
        for p in (ROOT / "lgr2_ros").rglob("*.py")
        if not any(p.is_relative_to(a) for a in ROS_ALLOWED) and "rclpy" in _imports(p)
    ]
    assert offenders == []


def test_every_module_belongs_to_a_layer() -> None:
    assert sorted({unit(m) for m in package_sources()} - set(RANK)) == []


def test_dependencies_point_one_way() -> None:
    assert back_imports(import_graph(package_sources())) == []


def test_no_circle_between_packages_or_modules() -> None:
    assert sibling_circles(import_graph(package_sources())) == []


def test_a_planted_back_import_inside_a_function_is_caught() -> None:
    sources = package_sources()
    sources["lgr2_ros.world.workspace"] += "\n\ndef _late():\n    from lgr2_ros.rl.core import sac\n"
    bad = back_imports(import_graph(sources))
    assert bad == [
        "lgr2_ros.world.workspace (world) imports lgr2_ros.rl.core (rl.core)",
        "lgr2_ros.world.workspace (world) imports lgr2_ros.rl.core.sac (rl.core)",
    ]


def test_a_planted_registry_string_is_an_import() -> None:
    sources = package_sources()
    sources["lgr2_ros.language.errors"] += '\nLATER = {"lgr2": "lgr2_ros.rl.algos.lgr2:LGR2"}\n'
    assert back_imports(import_graph(sources)) == [
        "lgr2_ros.language.errors (language) imports lgr2_ros.rl.algos.lgr2 (rl.algos)"
    ]


def test_a_planted_circle_is_caught() -> None:
    sources = package_sources()
    sources["lgr2_ros.perception.segment"] += "\nimport lgr2_ros.graph.state\n"
    sources["lgr2_ros.graph.state"] += "\nfrom lgr2_ros.perception import segment\n"
    assert back_imports(import_graph(sources)) == []  # cores may import each other, but not in a circle
    circles = sibling_circles(import_graph(sources))
    assert ["lgr2_ros.graph", "lgr2_ros.perception", "lgr2_ros.graph"] in circles


def test_relative_imports_resolve() -> None:
    known = {"lgr2_ros.rl", "lgr2_ros.rl.core", "lgr2_ros.rl.core.sac", "lgr2_ros.rl.core.replay"}
    assert references("lgr2_ros.rl.core.sac", "from .replay import Batch\n", known) == {
        "lgr2_ros.rl.core.replay"
    }
    assert references("lgr2_ros.rl.core", "from . import sac\n", known) == {"lgr2_ros.rl.core.sac"}
    assert references("lgr2_ros.rl.core.sac", "from .. import core\n", known) == {
        "lgr2_ros.rl",
        "lgr2_ros.rl.core",
    }


def test_every_cli_command_module_and_bench_exists() -> None:
    import importlib.util

    from lgr2_ros.cli import COMMANDS
    from lgr2_ros.cli.bench import BENCHES

    missing = [m for m, _ in COMMANDS.values() if importlib.util.find_spec(m) is None]
    missing += [m for m in BENCHES.values() if importlib.util.find_spec(m) is None]
    assert missing == []
