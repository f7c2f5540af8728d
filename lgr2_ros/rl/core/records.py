"""What runs print and record: strict JSON (no NaN), and which policy ran.

``dumps`` writes a non-finite number (an empty mean, a rate over zero seconds) as ``null``:
Python's ``NaN`` / ``Infinity`` are not JSON and break other readers. ``policy_identity``
names a policy for summaries and bags: its folder, its algorithm and the SHA-256 of its
``metadata.json`` (which lists the SHA-256 of every weights file and holds the normaliser,
so it pins what the policy does), or "expert" for the scripted expert. No torch here: the
evaluate node imports it.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

EXPERT = "expert"
POLICY_METADATA = "metadata.json"


def finite(value: Any) -> Any:
    """``value`` with every non-finite float (at any depth) replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    if hasattr(value, "item") and getattr(value, "shape", None) == ():  # numpy scalars
        return finite(value.item())
    return value


def dumps(value: Any, **kw: Any) -> str:
    """``json.dumps`` that writes NaN and infinities as null (strict JSON)."""
    return json.dumps(finite(value), allow_nan=False, **kw)


def policy_identity(spec: str | Path) -> dict[str, Any]:
    """``{"policy", "algorithm", "policy_sha256"}`` of an exported policy folder or of "expert".

    A folder whose metadata cannot be read keeps its path with null algorithm and checksum
    (the nodes that load it refuse it with the reason).
    """
    if str(spec) == EXPERT:
        return {"policy": EXPERT, "algorithm": EXPERT, "policy_sha256": None}
    path = Path(spec) / POLICY_METADATA
    try:
        raw = path.read_bytes()
        meta = json.loads(raw)
    except (OSError, ValueError):
        return {"policy": str(spec), "algorithm": None, "policy_sha256": None}
    algorithm = meta.get("algorithm") if isinstance(meta, dict) else None
    return {"policy": str(spec), "algorithm": algorithm, "policy_sha256": hashlib.sha256(raw).hexdigest()}
