"""One table of node defaults: the nodes, ``lgr2 bringup`` and the launch file all read it.

Pure: no ROS. The launch file runs here against stand-ins for ``launch`` / ``launch_ros``
(not installed from the PyPI wheels) that record what it declares and starts.
"""

from __future__ import annotations

import argparse
import ast
import importlib.util
import sys
import types
from dataclasses import fields
from pathlib import Path
from typing import Any

import pytest
import yaml

from lgr2_ros.cli import bringup
from lgr2_ros.graph import params_files
from lgr2_ros.graph.defaults import (
    NODE_DEFAULTS,
    PARAM_INFO,
    TASKS,
    GraphChoices,
    check_value,
    choices_from_strings,
    graph_params,
    launch_arguments,
)
from lgr2_ros.graph.supervisor import NODES

ROOT = Path(__file__).resolve().parent.parent
LAUNCH_FILE = ROOT / "launch" / "lgr2.launch.py"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    bringup.add_arguments(parser)
    return parser


def _bringup_params(*argv: str) -> dict[str, dict[str, Any]]:
    return graph_params(bringup.choices(_parser().parse_args(["--task", "pick_place", *argv])))


def _shipped(task: str) -> list[str]:
    return [str(f) for f in params_files.shipped_files(task)]


# -- stand-ins for the launch API, recording what the launch file does -----------------------------
class _Recorded:
    def __init__(self, *args: Any, **kw: Any) -> None:
        self.args, self.kw = args, kw


class _LaunchConfiguration:
    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: Any) -> str:
        return context.launch_configurations[self.name]


def _load_launch_file(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    launch = types.ModuleType("launch")
    launch.__path__ = []
    launch.LaunchDescription = type("LaunchDescription", (_Recorded,), {})
    actions = types.ModuleType("launch.actions")
    for name in ("DeclareLaunchArgument", "OpaqueFunction", "Shutdown"):
        setattr(actions, name, type(name, (_Recorded,), {}))
    context = types.ModuleType("launch.launch_context")
    context.LaunchContext = object
    substitutions = types.ModuleType("launch.substitutions")
    substitutions.LaunchConfiguration = _LaunchConfiguration
    launch_ros = types.ModuleType("launch_ros")
    launch_ros.__path__ = []
    ros_actions = types.ModuleType("launch_ros.actions")
    ros_actions.Node = type("Node", (_Recorded,), {})
    for module in (launch, actions, context, substitutions, launch_ros, ros_actions):
        monkeypatch.setitem(sys.modules, module.__name__, module)
    spec = importlib.util.spec_from_file_location("lgr2_launch_under_test", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _launch(monkeypatch: pytest.MonkeyPatch, **overrides: str) -> tuple[dict[str, str], dict[str, Any]]:
    """The launch file's declared arguments, and the nodes it starts with ``overrides`` given."""
    ld = _load_launch_file(monkeypatch).generate_launch_description()
    entities = ld.args[0]
    declared = {
        e.args[0]: e.kw["default_value"] for e in entities if type(e).__name__ == "DeclareLaunchArgument"
    }
    (opaque,) = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    ctx = types.SimpleNamespace(launch_configurations={**declared, **overrides})
    nodes = {n.kw["executable"]: n for n in opaque.kw["function"](ctx)}
    return declared, nodes


# -- the table --------------------------------------------------------------------------------------
def test_every_node_has_a_row_and_the_graph_choices_default_to_it() -> None:
    assert set(NODE_DEFAULTS) == set(NODES)
    d = GraphChoices()
    for node in ("sim_bridge", "planner", "controller", "language", "perception", "evaluate"):
        assert NODE_DEFAULTS[node]["task"] == d.task
    for key in ("mode", "seed", "camera_rate_hz", "width", "height", "rt_priority"):
        assert NODE_DEFAULTS["sim_bridge"][key] == getattr(d, key), key
    for node in ("planner", "controller"):
        assert (NODE_DEFAULTS[node]["policy"], NODE_DEFAULTS[node]["poses"]) == (d.policy, d.poses)
    assert NODE_DEFAULTS["controller"]["watchdog_timeout"] == d.watchdog_timeout
    assert NODE_DEFAULTS["controller"]["rt_priority"] == d.rt_priority
    assert NODE_DEFAULTS["language"]["backend"] == d.backend
    assert NODE_DEFAULTS["evaluate"]["bag"] == d.bag
    assert NODE_DEFAULTS["evaluate"]["seed"] == d.seed
    for node in ("sim_bridge", "controller"):  # the two ends of the arm command agree
        assert NODE_DEFAULTS[node]["command_interface"] == d.command_interface
        for key in ("servo_twist_topic", "gripper_command_topic", "servo_frame"):
            assert NODE_DEFAULTS[node][key] == NODE_DEFAULTS["controller"][key], (node, key)


def test_every_node_declares_its_row_of_the_table() -> None:
    """Each node class passes only its name to Lgr2Node, which declares the table's row."""
    for node in NODES:
        tree = ast.parse((ROOT / "lgr2_ros" / "nodes" / f"{node}.py").read_text())
        assigned = {
            t.id for n in ast.walk(tree) if isinstance(n, ast.Assign) for t in n.targets if hasattr(t, "id")
        }
        assert "DEFAULTS" not in assigned, node
        inits = [
            n
            for n in ast.walk(tree)
            if isinstance(n, ast.Call)
            and isinstance(n.func, ast.Attribute)
            and n.func.attr == "__init__"
            and isinstance(n.func.value, ast.Call)
            and getattr(n.func.value.func, "id", "") == "super"
        ]
        assert [(ast.literal_eval(c.args[0]), len(c.args), c.keywords) for c in inits] == [(node, 1, [])]


# -- bringup ---------------------------------------------------------------------------------------
def test_bringup_option_defaults_are_the_graph_choices() -> None:
    parser = _parser()
    args = parser.parse_args(["--task", "maze"])
    d = GraphChoices()
    named = [f.name for f in fields(GraphChoices) if f.name not in ("task", "sim")]
    assert {n: getattr(args, n) for n in named} == {n: getattr(d, n) for n in named}
    assert bringup.choices(args) == GraphChoices(task="maze")
    with pytest.raises(SystemExit):  # the task is required
        parser.parse_args([])


def test_bringup_parameters_are_the_ones_it_always_gave() -> None:
    nodes = _bringup_params("--mode", "lockstep", "--evaluate", "2", "--bag", "/tmp/b", "--seed", "3")
    assert nodes == {
        "sim_bridge": {
            "task": "pick_place",
            "seed": 3,
            "mode": "lockstep",
            "camera_rate_hz": 0.0,
            "width": 640,
            "height": 480,
            "start_paused": True,
            "rt_priority": 0,
        },
        "language": {"task": "pick_place", "backend": "rules"},
        "planner": {"task": "pick_place", "policy": "expert", "poses": "ground_truth", "use_sim_time": True},
        "controller": {
            "task": "pick_place",
            "policy": "expert",
            "poses": "ground_truth",
            "watchdog_timeout": 0.0,
            "subgoal_sync": "stamp",
            "rt_priority": 0,
            "use_sim_time": True,
        },
        "evaluate": {"task": "pick_place", "episodes": 2, "seed": 3, "bag": "/tmp/b", "use_sim_time": True},
    }
    assert list(nodes) == ["sim_bridge", "language", "planner", "controller", "evaluate"]  # start order
    assert "evaluate" not in _bringup_params()
    with_cameras = _bringup_params("--perception")
    assert with_cameras["perception"] == {"task": "pick_place", "use_sim_time": True}
    assert with_cameras["sim_bridge"]["camera_rate_hz"] == 5.0  # perception needs images
    assert _bringup_params("--perception", "--camera-rate", "2")["sim_bridge"]["camera_rate_hz"] == 2.0


@pytest.mark.parametrize(
    ("mode", "watchdog", "subgoal_sync"), [("lockstep", 0.0, "stamp"), ("realtime", 0.25, "latest")]
)
def test_the_lockstep_rule_in_bringup(mode: str, watchdog: float, subgoal_sync: str) -> None:
    ctl = _bringup_params("--mode", mode, "--watchdog-timeout", "0.25")["controller"]
    assert (ctl["watchdog_timeout"], ctl["subgoal_sync"]) == (watchdog, subgoal_sync)
    assert isinstance(ctl["watchdog_timeout"], float)
    realtime_default = _bringup_params()["controller"]
    assert (realtime_default["watchdog_timeout"], realtime_default["subgoal_sync"]) == (0.1, "latest")


def test_the_kitchens_graph_ticks_at_its_own_period() -> None:
    """12.5 Hz (the file), a command outlives one tick, a realtime watchdog at least two ticks."""
    kitchen = params_files.load(params_files.shipped_files("kitchen"))
    assert (kitchen["sim_bridge"]["rate_hz"], kitchen["sim_bridge"]["cmd_timeout"]) == (12.5, 0.2)
    args = _parser().parse_args(["--task", "kitchen"])
    assert graph_params(bringup.choices(args))["controller"]["watchdog_timeout"] == pytest.approx(0.16)
    args = _parser().parse_args(["--task", "kitchen", "--watchdog-timeout", "0.5"])
    assert graph_params(bringup.choices(args))["controller"]["watchdog_timeout"] == 0.5
    args = _parser().parse_args(["--task", "kitchen", "--watchdog-timeout", "0"])
    assert graph_params(bringup.choices(args))["controller"]["watchdog_timeout"] == 0.0


def test_the_command_interface_goes_to_controller_and_bridge_alike(tmp_path, monkeypatch) -> None:
    servo = _bringup_params("--command-interface", "servo", "--mode", "lockstep")
    assert servo["controller"]["command_interface"] == servo["sim_bridge"]["command_interface"] == "servo"
    assert {n for n, p in servo.items() if "command_interface" in p} == {"controller", "sim_bridge"}
    default = _bringup_params()
    assert not any("command_interface" in p for p in default.values())  # a file may choose it
    mine = tmp_path / "servo.yaml"
    mine.write_text(
        "".join(
            f"{n}:\n  ros__parameters:\n    command_interface: servo\n" for n in ("controller", "sim_bridge")
        )
    )
    nodes = bringup.node_params(_parser().parse_args(["--task", "maze", "--params-file", str(mine)]))
    assert nodes["controller"]["command_interface"] == nodes["sim_bridge"]["command_interface"] == "servo"
    _, launched = _launch(monkeypatch, command_interface="servo")
    realtime = _bringup_params("--command-interface", "servo")
    for node in ("controller", "sim_bridge"):
        assert launched[node].kw["parameters"][-1] == realtime[node], node
    with pytest.raises(ValueError, match="command_interface:='twist': one of lgr2, servo"):
        choices_from_strings({"command_interface": "twist"})
    with pytest.raises(SystemExit):
        _parser().parse_args(["--task", "maze", "--command-interface", "twist"])


# -- the launch file --------------------------------------------------------------------------------
def test_the_launch_file_takes_its_arguments_and_nodes_from_the_table() -> None:
    tree = ast.parse(LAUNCH_FILE.read_text())
    imported = {
        a.name
        for n in ast.walk(tree)
        if isinstance(n, ast.ImportFrom) and n.module == "lgr2_ros.graph.defaults"
        for a in n.names
    }
    assert {"launch_arguments", "graph_params", "choices_from_strings"} <= imported
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.Dict) and len(n.keys) > 3]  # no own table


def test_the_launch_file_declares_every_graph_choice_with_bringups_defaults(monkeypatch) -> None:
    declared, nodes = _launch(monkeypatch)
    assert declared == launch_arguments()
    assert set(declared) == {f.name for f in fields(GraphChoices)}
    args = _parser().parse_args(["--task", declared["task"]])
    for name, text in declared.items():
        if name != "sim":
            assert choices_from_strings({name: text}) == GraphChoices(**{name: getattr(args, name)}), name
    assert declared["sim"] == "true" and declared["perception"] == "false"
    assert set(nodes) == {"sim_bridge", "language", "planner", "controller"}
    for node, params in _bringup_params().items():
        assert nodes[node].kw["parameters"] == [*_shipped("pick_place"), params], node
        assert nodes[node].kw["package"] == "lgr2_ros"


@pytest.mark.parametrize(
    ("mode", "watchdog", "subgoal_sync"), [("lockstep", 0.0, "stamp"), ("realtime", 0.1, "latest")]
)
def test_the_lockstep_rule_in_the_launch_file(
    monkeypatch, mode: str, watchdog: float, subgoal_sync: str
) -> None:
    _, nodes = _launch(monkeypatch, mode=mode, seed="7", rt_priority="20")
    (*files, ctl) = nodes["controller"].kw["parameters"]
    assert files == _shipped("pick_place")
    assert (ctl["watchdog_timeout"], ctl["subgoal_sync"]) == (watchdog, subgoal_sync)
    (*_, bridge) = nodes["sim_bridge"].kw["parameters"]
    assert (bridge["mode"], bridge["seed"], bridge["rt_priority"]) == (mode, 7, 20)
    assert ctl == _bringup_params("--mode", mode, "--seed", "7", "--rt-priority", "20")["controller"]


def test_hardware_and_evaluation_through_the_launch_file(monkeypatch) -> None:
    _, nodes = _launch(monkeypatch, sim="false", perception="true", poses="perceived")
    assert set(nodes) == {"perception", "language", "planner", "controller"}  # the arm driver's place
    assert nodes["controller"].kw["parameters"][-1]["use_sim_time"] is False
    assert nodes["perception"].kw["parameters"] == [
        *_shipped("pick_place"),
        {"task": "pick_place", "use_sim_time": False},
    ]
    _, nodes = _launch(monkeypatch, evaluate="2")
    assert nodes["sim_bridge"].kw["parameters"][-1]["start_paused"] is True
    ev = nodes["evaluate"].kw
    assert ev["parameters"] == [
        *_shipped("pick_place"),
        {"task": "pick_place", "episodes": 2, "seed": 0, "use_sim_time": True},
    ]  # no ""
    assert type(ev["on_exit"][0]).__name__ == "Shutdown"


def test_bad_launch_values_are_named() -> None:
    with pytest.raises(ValueError, match="seed:='x': expected an integer"):
        choices_from_strings({"seed": "x"})
    with pytest.raises(ValueError, match="perception:='yes': expected true or false"):
        choices_from_strings({"perception": "yes"})
    with pytest.raises(ValueError, match="mode:='fast': one of realtime, lockstep"):
        choices_from_strings({"mode": "fast"})
    assert choices_from_strings({"perception": "True", "camera_rate_hz": "2"}) == GraphChoices(
        perception=True, camera_rate_hz=2.0
    )


def test_the_table_imports_neither_rclpy_nor_torch() -> None:
    """What the launch file imports under ros2 launch stays light."""
    import subprocess

    code = (
        "import sys, lgr2_ros.graph.defaults; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'torch', 'mujoco')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


# -- descriptors and the shipped parameter files ---------------------------------------------------
def test_every_parameter_is_described_and_its_default_is_valid() -> None:
    for node, row in NODE_DEFAULTS.items():
        assert set(PARAM_INFO[node]) == set(row), node
        for name, value in row.items():
            info = PARAM_INFO[node][name]
            assert info.description, (node, name)
            assert check_value(node, name, value) is None, (node, name)
            if type(value) in (int, float) and name not in ("extrinsics",):
                assert info.lo is not None and info.lo <= value <= info.hi, (node, name)
    # what a change needs a restart for is read-only; the live limits are not
    assert all(PARAM_INFO[n]["task"].read_only for n in NODE_DEFAULTS)
    assert PARAM_INFO["sim_bridge"]["mode"].read_only and PARAM_INFO["controller"]["policy"].read_only
    assert not any(
        PARAM_INFO["controller"][k].read_only for k in ("max_speed", "max_accel", "watchdog_timeout")
    )
    assert not PARAM_INFO["sim_bridge"]["seed"].read_only  # the evaluator and the gym adapter set it


def test_the_shipped_parameter_files_hold_declared_names_with_valid_values() -> None:
    d = params_files.config_dir()
    shipped = sorted(d.glob("*.yaml"))
    assert {p.name for p in shipped} == {"lgr2.yaml", *(f"{t}.yaml" for t in TASKS)}
    for path in shipped:
        doc = yaml.safe_load(path.read_text())
        for key, body in doc.items():
            assert set(body) == {"ros__parameters"}, (path.name, key)
            node = key.lstrip("/")
            for target in NODE_DEFAULTS if node == "**" else [node]:
                for name, value in body["ros__parameters"].items():
                    assert check_value(target, name, value) is None, (
                        path.name,
                        check_value(target, name, value),
                    )
    common = params_files.read(d / "lgr2.yaml")
    for node, values in common.items():  # the common file holds the nodes' own defaults
        assert values == {k: NODE_DEFAULTS[node][k] for k in values}, node
    for task in TASKS:
        merged = params_files.load(params_files.shipped_files(task))
        assert {node: merged[node]["task"] for node in NODE_DEFAULTS} == dict.fromkeys(NODE_DEFAULTS, task)


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("controller:\n  ros__parameters:\n    max_sped: 1.0\n", "controller has no parameter 'max_sped'"),
        ("controller:\n  ros__parameters:\n    max_speed: 1\n", "is not of type float"),
        ("controller:\n  ros__parameters:\n    max_speed: 50.0\n", "out of range"),
        ("sim_bridge:\n  ros__parameters:\n    mode: fast\n", "is not one of realtime, lockstep"),
        ("arm:\n  ros__parameters:\n    x: 1\n", "unknown node 'arm'"),
        ("/**:\n  ros__parameters:\n    k: 3\n", "has no parameter 'k'"),
    ],
)
def test_a_bad_parameter_file_is_refused_with_the_reason(tmp_path, text: str, why: str) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(ValueError, match=why):
        params_files.read(bad)
    with pytest.raises(SystemExit, match=why):
        bringup.check(_parser().parse_args(["--task", "pick_place", "--params-file", str(bad)]))


def test_bringup_starts_the_nodes_with_the_files_under_its_options(tmp_path) -> None:
    nodes = bringup.node_params(_parser().parse_args(["--task", "maze", "--mode", "lockstep"]))
    assert nodes["controller"]["max_speed"] == 1.0 and nodes["controller"]["task"] == "maze"
    assert nodes["controller"]["watchdog_timeout"] == 0.0  # the lockstep rule is the options'
    assert nodes["sim_bridge"]["cmd_timeout"] == 0.1 and list(nodes) == list(_bringup_params())
    mine = tmp_path / "mine.yaml"
    mine.write_text(
        "controller:\n  ros__parameters:\n    max_speed: 0.4\n    task: bin\n"
        "/**:\n  ros__parameters:\n    use_sim_time: false\n"
    )
    args = _parser().parse_args(["--task", "pick_place", "--params-file", str(mine)])
    ctl = bringup.node_params(args)["controller"]
    assert ctl["max_speed"] == 0.4  # the file's
    assert ctl["task"] == "pick_place" and ctl["use_sim_time"] is True  # the options win
    assert "max_accel" not in ctl  # only the given file: the node's own default
