"""The controller's watchdog: which inputs are too old to command on."""

from __future__ import annotations


class Watchdog:
    """Ages of named inputs on a monotonic clock; an input older than its timeout is stale.

    Receipt times, not message stamps, are compared: with use_sim_time a dead simulator
    also stops /clock, and a stamp-based age would then never grow.
    """

    def __init__(self, timeouts: dict[str, float]) -> None:
        self.timeouts = dict(timeouts)
        self._seen: dict[str, float] = {}

    def set_timeout(self, timeout: float) -> None:
        """The same ``timeout`` for every input from now on (<= 0 disables the watchdog)."""
        self.timeouts = dict.fromkeys(self.timeouts, float(timeout))

    def feed(self, name: str, now: float) -> None:
        self._seen[name] = now

    def forget(self, name: str) -> None:
        self._seen.pop(name, None)

    def stale(self, now: float) -> list[str]:
        """Names never seen or older than their timeout (a timeout <= 0 disables that input)."""
        return [
            n for n, t in self.timeouts.items() if t > 0 and (n not in self._seen or now - self._seen[n] > t)
        ]
