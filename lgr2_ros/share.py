"""Locate the package's share directory (prompts, policies, package.xml).

Run from a source checkout (editable install, tests) it is the checkout itself, so edits
to prompts take effect at once; installed by colcon or ``setup.py install`` it is
``<prefix>/share/lgr2_ros``, found through AMENT_PREFIX_PATH as ``ros2 run`` finds it;
installed with pip it is under ``sys.prefix``.
"""

from __future__ import annotations

import os
import sys
from functools import cache
from pathlib import Path

PACKAGE = "lgr2_ros"


def _candidates() -> list[Path]:
    checkout = Path(__file__).resolve().parent.parent
    out = [checkout] if (checkout / "package.xml").is_file() else []
    roots = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    roots.append(Path(sys.prefix))
    out += [r / "share" / PACKAGE for r in roots]
    return out


@cache
def share_dir() -> Path:
    """The first location holding the package's prompts, searched as described above."""
    env = os.environ.get("LGR2_SHARE_DIR")
    if env:
        return Path(env)
    for c in _candidates():
        if (c / "prompts").is_dir():
            return c
    raise FileNotFoundError(
        f"cannot find the {PACKAGE} share directory (prompts/); looked in "
        + ", ".join(str(c) for c in _candidates())
        + "; set LGR2_SHARE_DIR to override"
    )


def share_path(*parts: str) -> Path:
    return share_dir().joinpath(*parts)
