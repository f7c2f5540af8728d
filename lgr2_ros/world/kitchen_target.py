"""The kitchen arm's Cartesian target rule: how a ``[dx, dy, dz]`` command moves the target.

The target is the Cartesian controller's memory (observation entries 3:6 of the kitchen): each
command offsets it by ``delta``, it stays inside the box ``EE_LOW..EE_HIGH`` around the microwave
and stove, and at most ``lead`` metres per axis ahead of the measured hand, so pushing against
the door or the panel cannot wind it up. The environment applies it every step; an arm driver
that holds such a target applies the same rule and publishes the target it holds (the graph's
``/lgr2/ee_target``), so the observation a policy sees has one source.
"""

from __future__ import annotations

import numpy as np

# The end-effector target is kept inside this world box (covers microwave, stove and start pose).
EE_LOW = np.array([-1.10, -0.10, 1.55])
EE_HIGH = np.array([0.30, 0.75, 2.50])


def next_target(
    target: np.ndarray,
    ee: np.ndarray,
    delta: np.ndarray,
    lead: float,
    low: np.ndarray = EE_LOW,
    high: np.ndarray = EE_HIGH,
) -> np.ndarray:
    """The target after a command: ``target + delta`` clipped to the box, then to ``lead`` of ``ee``."""
    moved = np.clip(np.asarray(target, dtype=float) + delta, low, high)
    ee = np.asarray(ee, dtype=float)
    return ee + np.clip(moved - ee, -lead, lead)
