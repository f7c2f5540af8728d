"""Build the table of policies/README.md from each shipped policy's metadata.json.

Every ``policies/<task>/<algo>/metadata.json`` gives one row (folders sorted); the table sits
between the marker comments START and END in the README, and the prose around them is left as
written. Only values read from metadata.json appear in the table; a field a folder does not
record prints as MISSING.

    python scripts/policies_readme.py           # rewrite the table in place
    python scripts/policies_readme.py --check   # exit 1, naming the first differing folder,
                                                # when the README disagrees with the metadata
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

START = "<!-- policies-table:start -->"
END = "<!-- policies-table:end -->"
MISSING = "—"
HEADER = (
    "folder",
    "task",
    "algorithm",
    "kind",
    "seed",
    "preset",
    "training steps",
    "demonstration",
    "evaluation success (trainer)",
    "fresh-episode success",
    "training command",
)
HEADER_ROW = "header"
POLICIES = Path(__file__).resolve().parents[1] / "policies"


class MarkerError(ValueError):
    """The README lacks the table's marker comments, or has them out of order."""


def _cell(value: Any) -> str:
    """A value as one table cell: MISSING for None, no line breaks, pipes escaped."""
    if value is None or value == "":
        return MISSING
    return " ".join(str(value).split()).replace("|", "\\|")


def _number(value: Any) -> str | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return f"{value:,}" if isinstance(value, int) else f"{value:g}"


def _percent(value: Any) -> str | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return f"{round(100 * value, 1):g} %"


def _success(value: Any, episodes: Any = None, seed: Any = None) -> str | None:
    """``100 %``, ``99 % of 100 episodes`` or ``99 % of 100 episodes (seed 2000000)``."""
    text = _percent(value)
    if text is None:
        return None
    if _number(episodes) is not None:
        text += f" of {episodes} episode" + ("" if episodes == 1 else "s")
    if _number(seed) is not None:
        text += f" (seed {seed})"
    return text


def _demonstration(demo: Any) -> str | None:
    if not isinstance(demo, dict) or _number(demo.get("episodes")) is None:
        return None
    text = f"{demo['episodes']} episode" + ("" if demo["episodes"] == 1 else "s")
    if _number(demo.get("start_prob")) is not None:
        text += f", start prob {demo['start_prob']:g}"
    return text


def _fresh(meta: dict[str, Any]) -> str | None:
    """The ``fresh_eval`` entry: ``{"success": ..., "episodes": ..., "seed": ...}``."""
    fresh = meta.get("fresh_eval")
    if not isinstance(fresh, dict):
        return None
    return _success(fresh.get("success"), fresh.get("episodes"), fresh.get("seed"))


def _command(meta: dict[str, Any]) -> str | None:
    command = meta.get("command")
    if isinstance(command, list):
        command = " ".join(str(part) for part in command)
    return f"`{command}`" if isinstance(command, str) and command.strip() else None


def render_row(folder: str, meta: dict[str, Any]) -> str:
    """One table row for the policy folder ``folder`` (``<task>/<algo>``) from its metadata."""
    cells = [
        f"`{folder}`",
        meta.get("task"),
        meta.get("algorithm"),
        meta.get("kind"),
        _number(meta.get("seed")),
        meta.get("preset"),
        _number(meta.get("training_steps")),
        _demonstration(meta.get("demonstration")),
        _success(meta.get("eval_success"), meta.get("eval_episodes")),
        _fresh(meta),
        _command(meta),
    ]
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def read_metadata(policies_dir: Path) -> list[tuple[str, dict[str, Any]]]:
    """(``<task>/<algo>``, metadata) for every ``<task>/<algo>/metadata.json``, sorted by folder."""
    found = []
    for path in sorted(policies_dir.glob("*/*/metadata.json")):
        folder = path.parent.relative_to(policies_dir).as_posix()
        try:
            meta = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: cannot read metadata ({exc})") from exc
        if not isinstance(meta, dict):
            raise ValueError(f"{path}: metadata is not a JSON object")
        found.append((folder, meta))
    return found


def render_table(policies_dir: Path) -> str:
    """The whole Markdown table, header included, ending with a newline."""
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += [render_row(folder, meta) for folder, meta in read_metadata(policies_dir)]
    return "\n".join(lines) + "\n"


def _bounds(readme_text: str) -> tuple[int, int]:
    """Where the table starts (after START's line) and ends (at END) in ``readme_text``."""
    start, end = readme_text.find(START), readme_text.find(END)
    if start < 0 or end < 0:
        missing = [m for m, i in ((START, start), (END, end)) if i < 0]
        noun = "marker" if len(missing) == 1 else "markers"
        raise MarkerError(f"README has no {' and '.join(missing)} {noun}; add both around the policies table")
    if end < start:
        raise MarkerError(f"README has {END} before {START}")
    return start + len(START), end


def extract(readme_text: str) -> str:
    """The table now between the markers, without the blank lines around it."""
    start, end = _bounds(readme_text)
    return readme_text[start:end].strip("\n") + "\n"


def splice(readme_text: str, table: str) -> str:
    """``readme_text`` with the text between the markers replaced by ``table``."""
    start, end = _bounds(readme_text)
    return readme_text[:start] + "\n" + table.strip("\n") + "\n" + readme_text[end:]


def first_difference(current: str, rendered: str) -> str | None:
    """The first folder whose row differs between two tables (HEADER_ROW for the header), or None."""
    now, want = current.strip("\n").splitlines(), rendered.strip("\n").splitlines()
    if now[:2] != want[:2]:
        return HEADER_ROW
    rows_now, rows_want = now[2:], want[2:]
    for i in range(max(len(rows_now), len(rows_want))):
        a = rows_now[i] if i < len(rows_now) else None
        b = rows_want[i] if i < len(rows_want) else None
        if a != b:
            return _folder_of(b if b is not None else a)
    return None


def _folder_of(row: str | None) -> str:
    cells = (row or "").strip().strip("|").split("|")
    return cells[0].strip().strip("`") if cells and cells[0].strip() else "an unnamed row"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies-dir", type=Path, default=POLICIES, help="default: %(default)s")
    parser.add_argument("--readme", type=Path, default=None, help="default: <policies-dir>/README.md")
    parser.add_argument(
        "--check", action="store_true", help="change nothing; exit 1 if the table disagrees with metadata"
    )
    args = parser.parse_args(argv)
    readme: Path = args.readme or args.policies_dir / "README.md"
    try:
        text = readme.read_text(encoding="utf-8")
        table = render_table(args.policies_dir)
        current = extract(text)
    except (OSError, ValueError) as exc:
        print(f"{readme}: {exc}", file=sys.stderr)
        return 1
    if args.check:
        folder = first_difference(current, table)
        if folder is None:
            return 0
        what = "the table's header" if folder == HEADER_ROW else f"the row for {folder}"
        print(
            f"{readme}: {what} disagrees with the metadata.json files; run python scripts/policies_readme.py",
            file=sys.stderr,
        )
        return 1
    new = splice(text, table)
    if new != text:
        readme.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
