"""/diagnostics through real DDS: every node's parts at 1 Hz, and foreign publishers reported."""

from __future__ import annotations

import time

import pytest
from ros_helpers import Probe, wait_for

from lgr2_msgs_py import convert, data, names


@pytest.fixture(scope="module")
def probe():
    p = Probe()
    p.listen(names.DIAGNOSTICS, convert.DiagnosticArray)
    yield p
    p.close()


def _parts(probe: Probe, since: float = 0.0) -> dict[str, list[data.Diagnostic]]:
    """hardware_id -> every part it published after ``since`` (monotonic s)."""
    out: dict[str, list[data.Diagnostic]] = {}
    for t, m in probe.messages(names.DIAGNOSTICS):
        if t >= since:
            for d in convert.diagnostics_from_msg(m):
                out.setdefault(d.hardware_id, []).append(d)
    return out


def _latest(parts: list[data.Diagnostic], part: str) -> data.Diagnostic | None:
    return next((d for d in reversed(parts) if d.name.endswith(f": {part}")), None)


NODES = ("sim_bridge", "planner", "controller", "language")


def test_every_node_of_a_small_graph_publishes_its_parts_each_second(probe, procs) -> None:
    procs.node("sim_bridge", task="reach", mode="realtime", camera_rate_hz=0.0, width=64, height=48)
    procs.node("planner", task="reach")
    procs.node("controller", task="reach", watchdog_timeout=0.0)
    procs.node("language", task="reach")
    wait_for(lambda: set(NODES) <= set(_parts(probe)), 60, "/diagnostics from every node")
    since = time.monotonic()
    got = wait_for(
        lambda: (p := _parts(probe, since)) and set(NODES) <= set(p) and p, 3.0, "a second round within 3 s"
    )
    for node in NODES:
        assert all(d.name.startswith(f"{node}: ") for d in got[node]), got[node]
        assert {d.level for d in got[node]} <= {data.OK, data.WARN, data.ERROR, data.STALE}
        assert "last_rejection" in _latest(got[node], "input").values
        assert "topics_checked" in _latest(got[node], "contract").values
    assert _latest(got["language"], "loop") is None  # it does not tick
    bridge = wait_for(
        lambda: (d := _latest(_parts(probe)["sim_bridge"], "loop")) and float(d.values["tick_hz"]) > 5 and d,
        5,
        "the bridge's tick rate",
    )
    assert {"tick_hz", "ticks", "latency_ms_p99", "latency_samples"} <= set(bridge.values)
    assert "watchdog_stops" in _latest(got["controller"], "loop").values
    assert float(_latest(_parts(probe)["planner"], "loop").values["tick_hz"]) > 0
    for node in NODES:
        assert _latest(got[node], "contract").level == data.OK, _latest(got[node], "contract")


def test_a_foreign_publisher_of_the_wrong_type_or_qos_is_a_warn_of_the_controller(probe, procs) -> None:
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    procs.node("controller", task="reach", watchdog_timeout=0.0)
    wait_for(lambda: "controller" in _parts(probe), 60, "the controller's diagnostics")
    wrong = probe.publisher(names.SUBGOAL, String)
    lossy = probe.node.create_publisher(
        PoseStamped, names.EE_POSE, QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    try:
        since = time.monotonic()

        def warned() -> data.Diagnostic | None:
            d = _latest(_parts(probe, since).get("controller", []), "contract")
            return d if d is not None and d.level == data.WARN and names.EE_POSE in d.message else None

        report = wait_for(warned, 5, "the controller's contract WARN")
        assert report.name == "controller: contract" and report.hardware_id == "controller"
        assert names.SUBGOAL in report.message and "std_msgs/msg/String" in report.message
        assert "geometry_msgs/msg/PointStamped" in report.message
        assert "best effort" in report.message.lower()
        assert report.values["problems"] == "2"
    finally:
        probe.node.destroy_publisher(wrong)
        probe.node.destroy_publisher(lossy)
    since = time.monotonic()
    wait_for(
        lambda: (d := _latest(_parts(probe, since).get("controller", []), "contract")) and d.level == data.OK,
        5,
        "the WARN to clear once the foreign publishers are gone",
    )


def test_the_language_node_counts_its_instructions_by_outcome(probe, procs) -> None:
    procs.node("language", task="pick_place")
    wait_for(lambda: "language" in _parts(probe), 60, "the language node's diagnostics")
    say = probe.publisher(names.INSTRUCTION, convert.String)
    wait_for(lambda: say.get_subscription_count() > 0, 10, "the language node's subscription")
    say.publish(convert.string_msg("hold the block at x 1.3 y 0.8 z 0.6"))

    def counted(accepted: str, received: str) -> data.Diagnostic | None:
        d = _latest(_parts(probe).get("language", []), "translation")
        return (
            d
            if d is not None and (d.values["accepted"], d.values["received"]) == (accepted, received)
            else None
        )

    wait_for(lambda: counted("1", "1"), 10, "the instruction accepted")
    say.publish(convert.string_msg("x" * (names.MAX_INSTRUCTION_BYTES + 1)))  # a newer one preempts: wait
    part = wait_for(lambda: counted("1", "2"), 10, "the oversized one counted")
    assert part.name == "language: translation" and part.level == data.OK
    assert part.values["rejected"] == "1" and part.values["preempted"] == "0"
    assert part.values["backend"] == "rules" and float(part.values["last_translation_ms"]) > 0


def test_the_parts_are_plain_data_built_without_ros() -> None:
    from lgr2_ros.graph import diagnostics as diag

    rate = diag.RateMeter()
    assert rate.rate(0, 10.0) == 0.0 and rate.rate(25, 11.0) == 25.0
    assert diag.loop_part("planner", rate.rate(25, 12.0), 25, 1.0).level == data.STALE
    none = diag.input_part("language", diag.Rejection(), 5.0, 10.0)
    assert none.level == data.OK and none.values["last_rejection"] == ""
    last = diag.Rejection("rejected", "x 3.00 is outside the table", 1.0)
    assert diag.input_part("language", last, 5.0, 10.0).level == data.WARN
    assert diag.input_part("language", last, 20.0, 10.0).level == data.OK
    peers = [
        diag.Peer("/probe", "std_msgs/msg/String"),
        diag.Peer("/arm", "geometry_msgs/msg/PointStamped", "best effort publisher"),
        diag.Peer("/planner", "geometry_msgs/msg/PointStamped"),
    ]
    problems = diag.contract_problems(names.SUBGOAL, "geometry_msgs/msg/PointStamped", peers)
    assert len(problems) == 2 and "/probe publishes std_msgs/msg/String" in problems[0]
    work = diag.work_part("language", "translation", {"received": 2, "rejected": 1}, {"backend": "rules"})
    assert work.message == "2 received, 1 rejected" and work.values == {
        "received": "2",
        "rejected": "1",
        "backend": "rules",
    }
    part = diag.contract_part("controller", 3, problems)
    assert part.level == data.WARN and part.name == "controller: contract" and part.values["problems"] == "2"
