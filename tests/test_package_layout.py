"""The ament_python install layout: what `ros2 run lgr2_ros <exe>` and colcon rely on."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def install_prefix(tmp_path_factory) -> Path:
    prefix = tmp_path_factory.mktemp("prefix")
    build = tmp_path_factory.mktemp("build")
    subprocess.run(
        [
            sys.executable,
            "setup.py",
            "-q",
            "build",
            "--build-base",
            str(build),
            "egg_info",
            "--egg-base",
            str(build),
            "install",
            "--single-version-externally-managed",
            "--prefix",
            str(prefix),
            "--record",
            str(build / "rec"),
        ],
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    return prefix


NODE_EXECUTABLES = ("sim_bridge", "perception", "language", "planner", "controller", "evaluate")


@pytest.mark.parametrize("name", ["lgr2", *NODE_EXECUTABLES])
def test_executables_land_in_lib_package(install_prefix: Path, name: str) -> None:
    exe = install_prefix / "lib" / "lgr2_ros" / name
    assert exe.is_file()
    assert exe.stat().st_mode & 0o111
    assert f"'console_scripts', '{name}'" in exe.read_text()
    if name != "lgr2":
        site = next(install_prefix.glob("lib/python3*/site-packages"))
        entry_points = next(site.glob("lgr2_ros*.egg-info/entry_points.txt")).read_text()
        assert f"{name} = lgr2_ros.nodes.{name}:main" in entry_points


def test_launch_file_is_installed_and_valid_python(install_prefix: Path) -> None:
    import ast

    launch = install_prefix / "share" / "lgr2_ros" / "launch" / "lgr2.launch.py"
    assert launch.is_file()
    tree = ast.parse(launch.read_text())
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description" for n in tree.body)


def test_share_has_marker_manifest_prompts_and_assets(install_prefix: Path) -> None:
    share = install_prefix / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "lgr2_ros").is_file()
    assert (share / "lgr2_ros" / "package.xml").is_file()
    assets = share / "lgr2_ros" / "lgr2_ros" / "envs" / "assets"
    assert {"maze.xml", "pick_place.xml", "bin.xml", "fetch_frame_scene.xml"} <= {
        p.name for p in assets.iterdir()
    }
    site = next(install_prefix.glob("lib/python3*/site-packages"))
    assert (site / "lgr2_ros" / "envs" / "assets" / "pick_place.xml").is_file()


def test_package_xml_is_format_3_ament_python() -> None:
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "lgr2_ros"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root.iter("exec_depend")}
    assert {
        "rclpy",
        "std_msgs",
        "geometry_msgs",
        "sensor_msgs",
        "std_srvs",
        "rosgraph_msgs",
        "diagnostic_msgs",
        "python3-numpy",
    } <= deps


def test_parameter_files_are_installed(install_prefix: Path) -> None:
    config = install_prefix / "share" / "lgr2_ros" / "config"
    assert {"lgr2.yaml", "pick_place.yaml", "maze.yaml", "bin.yaml"} <= {p.name for p in config.iterdir()}
    assert (config / "lgr2.yaml").read_text() == (ROOT / "config" / "lgr2.yaml").read_text()
