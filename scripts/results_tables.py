"""Write the results tables of README.md and docs/results/*.md from the committed results.

Every table sits between two marker comments in its file,

    <!-- results-table:NAME:start -->
    <!-- results-table:NAME:end -->

and is rendered from the ``summary.csv`` of its results folders by
``lgr2_ros.analysis.tables``: IQM [95 % CI] of the final and the fresh-episode success per
method (stratified bootstrap, REPS resamples from bootstrap seed SEED) and P(lgr2 > method)
with its CI, or the training figures of the same runs. The prose around the markers is left as
written.

    python scripts/results_tables.py           # rewrite every table in place
    python scripts/results_tables.py --check   # change nothing; exit 1 naming the first table
                                               # that differs from what the results give

Any Python runs it: one without rliable hands over to the checkout's .venv.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from lgr2_ros.analysis import tables  # noqa: E402
from lgr2_ros.analysis.runs import ResultsError  # noqa: E402

REPS = 2000  # the committed tables and the check both use these
SEED = 0
REFERENCE = "lgr2"
README_METHODS = ("lgr2", "hac", "l2r", "l2r:goal_explore_eps=0.2", "hier", "lgr2_no_her", "dac")


class MarkerError(ValueError):
    """A file lacks a table's marker comments, or has them out of order."""


def start_marker(name: str) -> str:
    return f"<!-- results-table:{name}:start -->"


def end_marker(name: str) -> str:
    return f"<!-- results-table:{name}:end -->"


@dataclass(frozen=True)
class Table:
    name: str
    file: str  # relative to the root
    folders: tuple[str, ...]  # the results folders it is rendered from, relative to the root
    render: Callable[[Path], str]  # root -> the markdown table


def _settings(root: Path) -> dict[str, tables.Setting]:
    def s(name: str, folder: str, methods=None, **labels: str) -> tables.Setting:
        return tables.Setting(name, root / folder, methods, labels)

    return {
        "maze_raw": s(
            "maze, 300k, raw observation",
            "results/hier_compare_maze",
            l2r="`l2r` (flat SAC+HER on r_phi)",
            hac="`hac` (rerun after the HAC fix, below)",
            dac="`dac` (imitates one scripted maze episode; DAC always takes one)",
            **{"lgr2:subgoal_radius=0.1": "`lgr2`, `subgoal_radius=0.1` (relative subgoals)"},
        ),
        "maze_layout": s("maze, 300k, layout encoding", "results/maze_layout"),
        "pick_place_300k": s(
            "pick_place, 300k (no fresh episodes)",
            "results/hier_compare_pick_place",
            l2r="`l2r` (flat SAC+HER+BC on r_phi)",
        ),
        "pick_place_demo_starts_450k": s(
            "pick_place, 450k, demonstration starts",
            "results/demo_starts_long",
            l2r="`l2r` (flat SAC+HER+BC on r_phi)",
        ),
    }


RELATIVE_074 = "lgr2:subgoal_radius=0.1,subgoal_reach=2.0,high_gamma=0.74"
RELATIVE_09 = "lgr2:subgoal_radius=0.1,subgoal_reach=2.0,high_gamma=0.9"
WALL_CUT = "lgr2:subgoal_reach=2.0"
WALL_CUT_074 = "lgr2:subgoal_reach=2.0,high_gamma=0.74"


def _doc_settings(root: Path) -> dict[str, tables.Setting]:
    """The docs' smaller grids (not in the README's overview): a key, its setting, and the
    method P(method > row) is taken against."""

    def s(name: str, folders: tuple[str, ...], methods=None, **labels: str) -> tables.Setting:
        where = tuple(root / f for f in folders)
        return tables.Setting(name, where[0] if len(where) == 1 else where, methods, labels)

    return {
        "pick_place_demo_starts_300k": s(
            "pick_place, 300k, demonstration starts",
            ("results/demo_starts",),
            ("l2r", "lgr2"),
            l2r="`l2r` (flat SAC+HER+BC on r_phi)",
            lgr2="`lgr2` (default)",
        ),
        "maze_frictionless_600k": s(
            "maze, 600k, frictionless walls",
            ("results/long_runs/maze_frictionless",),
            ("lgr2", "lgr2:subgoal_radius=0.1"),
            lgr2="`lgr2` (default)",
        ),
        "maze_high_gamma_150k": s(
            "maze, 150k, wall cut",
            ("results/maze_high_gamma_150k",),
            (WALL_CUT, WALL_CUT_074),
            **{WALL_CUT: "wall cut (gamma 0.98)", WALL_CUT_074: "wall cut, `high_gamma=0.74`"},
        ),
        "maze_relative_high_gamma": s(
            "maze, 300k, relative + wall cut",
            DOC_FOLDERS["maze_relative_high_gamma"],
            ("lgr2", RELATIVE_074, RELATIVE_09),
            lgr2="`lgr2` default (raw observation, [maze.md](maze.md) table)",
            **{
                RELATIVE_074: "relative + wall cut + `high_gamma=0.74`",
                RELATIVE_09: "relative + wall cut + `high_gamma=0.9`",
            },
        ),
    }


DOC_REFERENCE = {"maze_high_gamma_150k": WALL_CUT_074}


def _doc_success(key: str) -> Callable[[Path], str]:
    ref = DOC_REFERENCE.get(key, REFERENCE)
    return lambda root: tables.setting_table(_doc_settings(root)[key], ref, REPS, SEED)


def _doc_training(key: str) -> Callable[[Path], str]:
    return lambda root: tables.diagnostics_table(_doc_settings(root)[key])


def _layout_vs_raw(root: Path) -> str:
    settings = _settings(root)
    chosen = [
        tables.Setting(settings[k].name, settings[k].folder, ("lgr2",), {"lgr2": "`lgr2` (default options)"})
        for k in ("maze_layout", "maze_raw")
    ]
    return tables.overview_table(chosen, REFERENCE, REPS, SEED, per_seed=True, poi=False)


def _overview(root: Path) -> str:
    chosen = []
    for setting in _settings(root).values():
        have = {run.method for run in tables.setting_runs(setting)}
        methods = tuple(m for m in README_METHODS if m in have)
        chosen.append(tables.Setting(setting.name, setting.folder, methods, {"l2r": "`l2r` (flat, r_phi)"}))
    return tables.overview_table(chosen, REFERENCE, REPS, SEED)


def _success(key: str) -> Callable[[Path], str]:
    return lambda root: tables.setting_table(_settings(root)[key], REFERENCE, REPS, SEED)


def _training(key: str) -> Callable[[Path], str]:
    return lambda root: tables.diagnostics_table(_settings(root)[key])


FOLDERS = {
    "maze_raw": ("results/hier_compare_maze",),
    "maze_layout": ("results/maze_layout",),
    "pick_place_300k": ("results/hier_compare_pick_place",),
    "pick_place_demo_starts_450k": ("results/demo_starts_long",),
}
DOCS = {
    "maze_raw": "docs/results/maze.md",
    "maze_layout": "docs/results/maze.md",
    "pick_place_300k": "docs/results/pick_place.md",
    "pick_place_demo_starts_450k": "docs/results/pick_place.md",
}
DOC_FOLDERS = {
    "pick_place_demo_starts_300k": ("results/demo_starts",),
    "maze_frictionless_600k": ("results/long_runs/maze_frictionless",),
    "maze_high_gamma_150k": ("results/maze_high_gamma_150k",),
    "maze_relative_high_gamma": (
        "results/hier_compare_maze",
        "results/maze_relative_high_gamma",
        "results/maze_relative_high_gamma_09",
    ),
}
DOC_DOCS = {
    "pick_place_demo_starts_300k": "docs/results/pick_place.md",
    "maze_frictionless_600k": "docs/results/hierarchies.md",
    "maze_high_gamma_150k": "docs/results/hierarchies.md",
    "maze_relative_high_gamma": "docs/results/hierarchies.md",
}
TABLES: tuple[Table, ...] = (
    Table("overview", "README.md", tuple(f for fs in FOLDERS.values() for f in fs), _overview),
    *(
        t
        for key in FOLDERS
        for t in (
            Table(key, DOCS[key], FOLDERS[key], _success(key)),
            Table(f"{key}_training", DOCS[key], FOLDERS[key], _training(key)),
        )
    ),
    *(
        t
        for key in DOC_FOLDERS
        for t in (
            Table(key, DOC_DOCS[key], DOC_FOLDERS[key], _doc_success(key)),
            Table(f"{key}_training", DOC_DOCS[key], DOC_FOLDERS[key], _doc_training(key)),
        )
    ),
    Table(
        "maze_layout_vs_raw",
        "docs/results/hierarchies.md",
        FOLDERS["maze_layout"] + FOLDERS["maze_raw"],
        _layout_vs_raw,
    ),
)


def bounds(text: str, name: str) -> tuple[int, int]:
    """Where table ``name`` starts (after its start marker) and ends (at its end marker)."""
    start_m, end_m = start_marker(name), end_marker(name)
    start, end = text.find(start_m), text.find(end_m)
    if start < 0 or end < 0:
        missing = " and ".join(m for m, i in ((start_m, start), (end_m, end)) if i < 0)
        raise MarkerError(f"no {missing}")
    if end < start:
        raise MarkerError(f"{end_m} before {start_m}")
    return start + len(start_m), end


def extract(text: str, name: str) -> str:
    """The table now between ``name``'s markers, without the blank lines around it."""
    start, end = bounds(text, name)
    return text[start:end].strip("\n") + "\n"


def splice(text: str, name: str, table: str) -> str:
    """``text`` with the text between ``name``'s markers replaced by ``table``."""
    start, end = bounds(text, name)
    return text[:start] + "\n" + table.strip("\n") + "\n" + text[end:]


def first_difference(root: Path = ROOT) -> tuple[Table, str] | None:
    """The first table (in TABLES order) whose committed text differs from the rendered one,
    with what is wrong, or None when every table is as the results give it."""
    texts: dict[str, str] = {}
    for table in TABLES:
        if table.file not in texts:
            texts[table.file] = (root / table.file).read_text(encoding="utf-8")
        try:
            current = extract(texts[table.file], table.name)
        except MarkerError as exc:
            return table, str(exc)
        if current != table.render(root):
            return table, f"differs from {', '.join(table.folders)}"
    return None


def write(root: Path = ROOT) -> list[str]:
    """Rewrite every table in place; the files that changed."""
    changed = []
    for file in dict.fromkeys(t.file for t in TABLES):
        path = root / file
        text = new = path.read_text(encoding="utf-8")
        for table in (t for t in TABLES if t.file == file):
            new = splice(new, table.name, table.render(root))
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed.append(file)
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--root", type=Path, default=ROOT, help="the folder holding README.md, docs/ and results/"
    )
    parser.add_argument(
        "--check", action="store_true", help="change nothing; exit 1 if a table differs from the results"
    )
    args = parser.parse_args(argv)
    try:
        if args.check:
            found = first_difference(args.root)
            if found is None:
                return 0
            table, why = found
            print(
                f"{table.file}: table {table.name} {why}; run python scripts/results_tables.py",
                file=sys.stderr,
            )
            return 1
        for file in write(args.root):
            print(f"wrote {file}", file=sys.stderr)
    except (OSError, ValueError, ResultsError) as exc:
        print(f"results_tables: {exc}", file=sys.stderr)
        return 1
    return 0


def _in_venv_if_needed() -> None:
    """The statistics need rliable; a Python without it hands over to the checkout's .venv."""
    venv = ROOT / ".venv"
    python = venv / "bin" / "python"
    if importlib.util.find_spec("rliable") is not None or not python.is_file():
        return
    if Path(sys.prefix).resolve() == venv.resolve() or os.environ.get("RESULTS_TABLES_REEXEC"):
        return
    os.environ["RESULTS_TABLES_REEXEC"] = "1"
    os.execv(str(python), [str(python), str(Path(__file__).resolve()), *sys.argv[1:]])


if __name__ == "__main__":
    _in_venv_if_needed()
    raise SystemExit(main())
