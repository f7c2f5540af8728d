"""Camera frames in, one pose per object and frame out: the perception node's bookkeeping (no ROS).

``FramePairer`` pairs the colour and the depth image of one stamp, whichever comes first: two
topics give no order, and a reliable reader gets a re-sent frame again. ``FramePoses`` is what
a frame publishes when consumers wait for the pose of their own camera tick (``perception_sync``
``stamp``): the detection, or without one (the gripper hides the block) the newest pose of the
episode re-stamped with the frame, marked held, so that no tick waits forever.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class FramePairer:
    """Colour and depth images by stamp; a pair is handed out once, older halves are dropped."""

    KINDS = ("color", "depth")

    def __init__(self, keep: int = 4) -> None:
        if keep < 1:
            raise ValueError(f"keep must be >= 1, got {keep}")
        self.keep = keep
        self._halves: dict[str, dict[int, object]] = {k: {} for k in self.KINDS}

    def add(self, kind: str, stamp_ns: int, image: object) -> tuple[object, object] | None:
        """(colour, depth) of ``stamp_ns`` once both are in, else None."""
        if kind not in self.KINDS:
            raise ValueError(f"kind must be one of {self.KINDS}, got {kind!r}")
        halves = self._halves[kind]
        halves[stamp_ns] = image
        for old in sorted(halves)[: -self.keep]:
            del halves[old]
        color, depth = self._halves["color"], self._halves["depth"]
        if stamp_ns not in color or stamp_ns not in depth:
            return None
        pair = color.pop(stamp_ns), depth.pop(stamp_ns)
        for h in (color, depth):
            for old in [s for s in h if s < stamp_ns]:
                del h[old]
        return pair

    def reset(self) -> None:
        for h in self._halves.values():
            h.clear()


@dataclass(frozen=True)
class FramePose:
    stamp_ns: int
    position: np.ndarray  # (3,) world
    held: bool  # not detected in this frame: the newest detection of the episode, re-stamped
    detected_ns: int  # the stamp of the frame it was detected in


class FramePoses:
    """One pose per object for every frame: its detection, else the episode's newest one held."""

    def __init__(self, objects: tuple[str, ...]) -> None:
        self.objects = objects
        self._last: dict[str, tuple[int, np.ndarray]] = {}
        self.held_frames = dict.fromkeys(objects, 0)

    def reset(self) -> None:
        """A new episode: the objects are elsewhere, nothing is held over from before."""
        self._last.clear()

    def frame(self, stamp_ns: int, found: dict[str, np.ndarray]) -> dict[str, FramePose]:
        """The poses of a frame: every detection, and each of ``objects`` not found but seen
        this episode held over; one neither found nor seen this episode is left out."""
        out: dict[str, FramePose] = {}
        for name in dict.fromkeys((*self.objects, *found)):
            if name in found:
                pos = np.asarray(found[name], dtype=float)
                if name in self.objects:
                    self._last[name] = (stamp_ns, pos)
                out[name] = FramePose(stamp_ns, pos, False, stamp_ns)
            elif name in self._last:
                seen, pos = self._last[name]
                self.held_frames[name] += 1
                out[name] = FramePose(stamp_ns, pos, True, seen)
        return out
