"""policies/README.md's table is what scripts/policies_readme.py renders from the metadata.json files."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
POLICIES = ROOT / "policies"
SCRIPT = ROOT / "scripts" / "policies_readme.py"


def _load_script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("policies_readme", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


pr = _load_script()


def _copy_metadata(dest: Path) -> list[str]:
    """Copy every policies/<task>/<algo>/metadata.json (only those) under ``dest``; the folders."""
    folders = []
    for path in sorted(POLICIES.glob("*/*/metadata.json")):
        folder = path.parent.relative_to(POLICIES).as_posix()
        (dest / folder).mkdir(parents=True)
        shutil.copyfile(path, dest / folder / "metadata.json")
        folders.append(folder)
    return folders


@pytest.fixture
def policies(tmp_path: Path) -> Path:
    """A copy of the shipped metadata with a README whose table the script has rendered."""
    root = tmp_path / "policies"
    assert _copy_metadata(root)
    (root / "README.md").write_text(f"# prose\n\n{pr.START}\n{pr.END}\n\nmore prose\n", encoding="utf-8")
    assert pr.main(["--policies-dir", str(root)]) == 0
    return root


def test_committed_table_matches_the_committed_metadata() -> None:
    table = pr.extract((POLICIES / "README.md").read_text(encoding="utf-8"))
    rendered = pr.render_table(POLICIES)
    assert table == rendered, (
        f"policies/README.md disagrees with the metadata at {pr.first_difference(table, rendered)}; "
        "run python scripts/policies_readme.py"
    )
    assert pr.main(["--check"]) == 0


def test_table_has_one_row_per_folder_with_the_metadata_values() -> None:
    rows = pr.render_table(POLICIES).splitlines()[2:]
    folders = sorted(p.parent.relative_to(POLICIES).as_posix() for p in POLICIES.glob("*/*/metadata.json"))
    assert [row.split("|")[1].strip().strip("`") for row in rows] == folders
    for row, folder in zip(rows, folders, strict=True):
        meta = json.loads((POLICIES / folder / "metadata.json").read_text(encoding="utf-8"))
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        assert cells[1:4] == [meta["task"], meta["algorithm"], meta["kind"]]
        assert cells[4] == str(meta["seed"])
        assert cells[6] == f"{meta['training_steps']:,}"


def test_render_keeps_the_prose_around_the_markers(policies: Path) -> None:
    text = (policies / "README.md").read_text(encoding="utf-8")
    assert text.startswith(f"# prose\n\n{pr.START}\n| folder |")
    assert text.endswith(f"|\n{pr.END}\n\nmore prose\n")
    assert pr.splice(text, pr.render_table(policies)) == text


def test_check_fails_on_drift_and_names_the_folder(
    policies: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert pr.main(["--policies-dir", str(policies), "--check"]) == 0
    path = policies / "pick_place" / "l2r" / "metadata.json"
    meta = json.loads(path.read_text(encoding="utf-8"))
    meta["eval_success"] = 0.5
    path.write_text(json.dumps(meta), encoding="utf-8")
    capsys.readouterr()
    assert pr.main(["--policies-dir", str(policies), "--check"]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "pick_place/l2r" in err and "pick_place/lgr2" not in err


def test_check_from_the_command_line_exits_1_on_drift(policies: Path) -> None:
    path = policies / "maze" / "lgr2" / "metadata.json"
    meta = json.loads(path.read_text(encoding="utf-8"))
    meta["seed"] = meta["seed"] + 1
    path.write_text(json.dumps(meta), encoding="utf-8")
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--policies-dir", str(policies), "--check"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 1
    assert "maze/lgr2" in done.stderr
    assert pr.main(["--policies-dir", str(policies)]) == 0
    assert pr.main(["--policies-dir", str(policies), "--check"]) == 0


def test_check_names_a_folder_the_table_lacks(policies: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (policies / "zz_task" / "algo").mkdir(parents=True)
    (policies / "zz_task" / "algo" / "metadata.json").write_text('{"task": "zz_task"}', encoding="utf-8")
    assert pr.main(["--policies-dir", str(policies), "--check"]) == 1
    assert "zz_task/algo" in capsys.readouterr().err


def test_missing_fields_render_as_a_dash(tmp_path: Path) -> None:
    (tmp_path / "reach" / "sac").mkdir(parents=True)
    (tmp_path / "reach" / "sac" / "metadata.json").write_text(
        json.dumps({"task": "reach", "algorithm": "sac"}), encoding="utf-8"
    )
    row = pr.render_table(tmp_path).splitlines()[2]
    cells = [c.strip() for c in row.strip().strip("|").split("|")]
    assert cells[:3] == ["`reach/sac`", "reach", "sac"]
    assert cells[3:] == [pr.MISSING] * (len(pr.HEADER) - 3)


def test_recorded_fresh_evaluation_and_command_are_rendered(tmp_path: Path) -> None:
    (tmp_path / "maze" / "lgr2").mkdir(parents=True)
    meta = {
        "eval_success": 0.75,
        "eval_episodes": 20,
        "fresh_eval": {"success": 0.99, "episodes": 100, "seed": 2_000_000},
        "command": ["lgr2", "train", "--task", "maze"],
    }
    (tmp_path / "maze" / "lgr2" / "metadata.json").write_text(json.dumps(meta), encoding="utf-8")
    cells = [c.strip() for c in pr.render_table(tmp_path).splitlines()[2].strip().strip("|").split("|")]
    assert cells[8] == "75 % of 20 episodes"
    assert cells[9] == "99 % of 100 episodes (seed 2000000)"
    assert cells[10] == "`lgr2 train --task maze`"


@pytest.mark.parametrize(
    "text",
    [
        "# no markers\n",
        f"only the start\n{pr.START}\n",
        f"only the end\n{pr.END}\n",
        f"{pr.END}\n{pr.START}\n",
    ],
    ids=["none", "no-end", "no-start", "reversed"],
)
def test_missing_markers_are_a_clear_error(
    text: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(pr.MarkerError, match=r"marker|before"):
        pr.splice(text, "| table |\n")
    root = tmp_path / "policies"
    _copy_metadata(root)
    (root / "README.md").write_text(text, encoding="utf-8")
    for argv in (["--policies-dir", str(root)], ["--policies-dir", str(root), "--check"]):
        assert pr.main(argv) == 1
        assert "README has" in capsys.readouterr().err
    assert (root / "README.md").read_text(encoding="utf-8") == text
