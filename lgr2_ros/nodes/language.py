"""language: /lgr2/instruction -> RewardParams (latched) and the goal (latched), with status.

Translation runs on a worker thread so a slow model backend never blocks the node; each
instruction gets a sequence number and only the newest one's result is published: a new
instruction preempts the current one (the planner drops its goal when it sees it). A
rejected instruction publishes ``rejected`` with the reason and nothing else; an instruction
longer than ``names.MAX_INSTRUCTION_BYTES`` is rejected so, untranslated.
"""

from __future__ import annotations

import json
import threading
import time
from collections import Counter

from geometry_msgs.msg import PointStamped
from std_msgs.msg import String

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_topic
from lgr2_ros.graph import diagnostics as diag
from lgr2_ros.language import TranslationError, translate
from lgr2_ros.nodes._common import Lgr2Node, main_of
from lgr2_ros.world.maze_layout import MazeLayout


class Language(Lgr2Node):
    def __init__(self) -> None:
        super().__init__("language")
        self.task, self.backend = self.param("task"), self.param("backend")
        self.layout: MazeLayout | None = None
        self._seq = 0
        self._lock = threading.Lock()
        self._outcomes: Counter[str] = Counter()
        self._last_ms: float | None = None
        self.params_pub = self.create_publisher(String, names.REWARD_PARAMS, for_topic(names.REWARD_PARAMS))
        self.goal_pub = self.create_publisher(PointStamped, names.GOAL, for_topic(names.GOAL))
        self.create_subscription(
            String, names.INSTRUCTION, self._on_instruction, for_topic(names.INSTRUCTION)
        )
        self.create_subscription(String, names.MAZE_LAYOUT, self._on_layout, for_topic(names.MAZE_LAYOUT))

    def diagnostics(self) -> list[data.Diagnostic]:
        """Adds ``translation``: instructions by outcome, the backend, the last translation's time."""
        with self._lock:
            counts = {k: self._outcomes[k] for k in ("received", "accepted", "rejected", "preempted")}
            last = self._last_ms
        values = {"backend": self.backend, "last_translation_ms": "" if last is None else f"{last:.1f}"}
        return [*super().diagnostics(), diag.work_part(self.get_name(), "translation", counts, values)]

    def _outcome(self, kind: str) -> None:
        self._outcomes[kind] += 1  # under self._lock

    def _on_layout(self, msg: String) -> None:
        try:
            self.layout = MazeLayout.from_dict(data.load_json("maze_layout", msg.data)["layout"])
        except (ValueError, KeyError, TypeError, json.JSONDecodeError) as e:
            self.status("bad_input", f"maze layout: {e}", level=1)

    def _on_instruction(self, msg: String) -> None:
        with self._lock:
            self._seq += 1
            seq = self._seq
            self._outcome("received")
        size = len(msg.data.encode("utf-8", "surrogatepass"))
        if size > names.MAX_INSTRUCTION_BYTES:
            with self._lock:
                self._outcome("rejected")
                self.status(
                    "rejected",
                    f"the instruction is {size} bytes long; the limit is {names.MAX_INSTRUCTION_BYTES}",
                    level=1,
                    instruction=msg.data[:80] + "...",
                    reason="InstructionTooLong",
                    bytes=size,
                )
            return
        threading.Thread(target=self._translate, args=(seq, msg.data), daemon=True).start()

    def _translate(self, seq: int, text: str) -> None:
        t0 = time.monotonic()
        try:
            params = translate(self.task, text, self.backend, layout=self.layout)
        except TranslationError as e:
            with self._lock:
                self._last_ms = 1e3 * (time.monotonic() - t0)
                self._outcome("rejected")
                if seq == self._seq:
                    self.status("rejected", str(e), level=1, instruction=text, reason=type(e).__name__)
            return
        with self._lock:
            self._last_ms = 1e3 * (time.monotonic() - t0)
            if seq != self._seq:
                self._outcome("preempted")
                self.status("preempted", "a newer instruction arrived first", instruction=text)
                return
            self._outcome("accepted")
            self.params_pub.publish(convert.string_msg(params.to_json()))
            goal = params.goal if params.goal_source == "instruction" else None
            if goal is not None:  # the kitchen's g* is joint values, labelled by its frame
                frame = names.KITCHEN_GOAL_FRAME if self.task == "kitchen" else names.WORLD_FRAME
                self.goal_pub.publish(convert.point_to_msg(data.Point(self.now_ns(), goal, frame)))
            notes = "; ".join(params.warnings)
            self.status(
                "accepted",
                f"goal {goal} tolerance {params.tolerance:g}" + (f"; warnings: {notes}" if notes else ""),
                level=1 if notes else 0,
                instruction=text,
                goal=json.dumps(params.goal),
                warnings=json.dumps(list(params.warnings)),
            )


def main(args: list[str] | None = None) -> int:
    return main_of(Language, args)


if __name__ == "__main__":
    raise SystemExit(main())
