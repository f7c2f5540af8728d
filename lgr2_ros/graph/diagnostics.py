"""What a node says on /diagnostics each period, as plain data (no ROS).

Parts, each a ``data.Diagnostic`` named "<node>: <part>" with the node as hardware_id:

- ``loop`` (nodes that tick): ticks per second over the last period, and the node's own
  values (the bridge's latency p99, the controller's watchdog stops). STALE when the node
  has ticked before but not in the last period.
- ``input``: the last rejected input (the last ``bad_input``/``rejected``/``bad_command``
  status event's message); WARN when one came in the last period.
- a node's own work part where it has no loop (the language node's ``translation``: counts of
  instructions by outcome and the last translation's duration).
- ``contract``: foreign publishers on the topics the node subscribes to whose type differs
  from the contract's or whose reliability/durability cannot match the subscription; WARN
  naming each problem.
"""

from __future__ import annotations

from dataclasses import dataclass

from lgr2_msgs_py import data

# status events that mean an input was refused
REJECTION_EVENTS = ("bad_input", "rejected", "bad_command")


class RateMeter:
    """Events per second between successive readings of a monotonically growing count."""

    def __init__(self) -> None:
        self._last: tuple[int, float] | None = None

    def rate(self, count: int, now: float) -> float:
        last, self._last = self._last, (count, now)
        if last is None or now <= last[1]:
            return 0.0
        return (count - last[0]) / (now - last[1])


@dataclass
class Rejection:
    """The last refused input: which status event, its message, and when (monotonic s)."""

    event: str = ""
    message: str = ""
    at: float | None = None


@dataclass(frozen=True)
class Peer:
    """A publisher seen on a subscribed topic: who, its type, and why its QoS cannot match (or "")."""

    node: str
    topic_type: str
    qos_problem: str = ""


def loop_part(
    node: str, hz: float, ticks: int, period: float, extra: dict[str, str] | None = None
) -> data.Diagnostic:
    values = {"tick_hz": f"{hz:.2f}", "ticks": str(ticks), **(extra or {})}
    if ticks > 0 and hz == 0.0:
        return data.Diagnostic(f"{node}: loop", data.STALE, f"no tick in the last {period:g} s", node, values)
    return data.Diagnostic(f"{node}: loop", data.OK, f"{hz:.1f} ticks/s", node, values)


def input_part(node: str, last: Rejection, now: float, period: float) -> data.Diagnostic:
    values = {"last_rejection": last.message, "last_rejection_event": last.event}
    if last.at is None:
        return data.Diagnostic(f"{node}: input", data.OK, "no input refused", node, values)
    age = now - last.at
    values["last_rejection_age_s"] = f"{age:.1f}"
    level = data.WARN if age <= period else data.OK
    return data.Diagnostic(f"{node}: input", level, f"{last.event}: {last.message}", node, values)


def contract_problems(topic: str, expected_type: str, peers: list[Peer]) -> list[str]:
    """One sentence per foreign publisher on ``topic`` that cannot feed this node's subscription."""
    out = []
    for p in peers:
        if p.topic_type != expected_type:
            out.append(f"{topic}: {p.node} publishes {p.topic_type}, the contract says {expected_type}")
        elif p.qos_problem:
            out.append(f"{topic}: {p.node}'s QoS cannot match this node's subscription: {p.qos_problem}")
    return out


def contract_part(node: str, topics: int, problems: list[str]) -> data.Diagnostic:
    values = {"topics_checked": str(topics), "problems": str(len(problems))}
    values.update({f"problem_{i}": p for i, p in enumerate(problems)})
    if problems:
        return data.Diagnostic(f"{node}: contract", data.WARN, "; ".join(problems), node, values)
    return data.Diagnostic(f"{node}: contract", data.OK, "every publisher matches the contract", node, values)


def work_part(
    node: str, part: str, counts: dict[str, int], values: dict[str, str] | None = None
) -> data.Diagnostic:
    """A node's work in counts (e.g. instructions accepted / rejected), OK: refusals show in ``input``."""
    summary = ", ".join(f"{n} {k}" for k, n in counts.items())
    return data.Diagnostic(
        f"{node}: {part}",
        data.OK,
        summary,
        node,
        {**{k: str(n) for k, n in counts.items()}, **(values or {})},
    )
