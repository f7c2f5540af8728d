"""perception: RealSense-style colour + aligned depth + camera_info -> block and bin poses.

The extrinsics (the camera's pose in the world) come from ``extrinsics_source``: ``tf``
(the default: world -> the colour image's frame_id from /tf_static and /tf, as the sim bridge,
a robot_state_publisher or a hand-eye calibration broadcasts them; until the tree has it, the
latched /lgr2/camera_pose, then the ``extrinsics`` parameter), ``topic`` (/lgr2/camera_pose,
until it came the parameter) or ``param`` (the ``extrinsics`` parameter [x, y, z, qx, qy, qz,
qw] only). Each change of the source in use is reported (``extrinsics`` on /lgr2/status).
Perceived poses carry the image stamp. With ``measure_error`` the node compares each detection
with the ground truth of the same stamp (sim only) and reports the running median error on
/lgr2/status. With ``filter: kalman`` the block's pose is the tracker's (perception.tracker)
at every state tick instead of the raw detection (docs/perception.md).

``image_reliability`` is the images' reader QoS: ``best_effort`` (a RealSense driver's stream)
or ``reliable`` (every frame of the sim bridge, whose writers are reliable: lockstep).
``perception_sync`` ``stamp`` (lockstep, for consumers that wait on each camera tick for its
pose) publishes a pose stamped with every frame it processes: the detection, or without one the
episode's newest pose re-stamped (perception.frames; such a frame has no pose on
/lgr2/perceived/object_detection, and the ``frames`` status counts them); with ``filter:
kalman`` the tracker's estimate at the frame's tick, once both are in, instead of each tick's
forecast. ``latest`` publishes detections only (hardware, realtime).
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_image_reader, for_publisher, for_tf_listener, for_topic
from lgr2_ros.graph.state import PERCEPTION_SYNCS, TickAssembler, required_inputs
from lgr2_ros.graph.tf_tree import CameraExtrinsics, Transform
from lgr2_ros.nodes._common import Lgr2Node, main_of
from lgr2_ros.perception import PerceptionCore
from lgr2_ros.perception.frames import FramePairer, FramePoses
from lgr2_ros.perception.tracker import BlockTracker

FILTERS = ("none", "kalman")
UNKNOWN_ROTATION_VARIANCE = 1e6  # rad^2 on the covariance's rotation diagonal: not estimated


class Perception(Lgr2Node):
    def __init__(self) -> None:
        super().__init__("perception")
        ext = list(self.param("extrinsics"))
        if len(ext) == 7:
            fixed: Transform | None = Transform(names.WORLD_FRAME, names.OPTICAL_FRAME, ext[:3], ext[3:])
        elif len(ext) <= 1:
            fixed = None
        else:
            raise ValueError(f"extrinsics must be [x, y, z, qx, qy, qz, qw], got {ext}")
        self.extrinsics = CameraExtrinsics(self.param("extrinsics_source"), fixed)
        self._extrinsics_from: str | None = None
        self.core = PerceptionCore(min_pixels=int(self.param("min_pixels")))
        self.sync = str(self.param("perception_sync"))
        if self.sync not in PERCEPTION_SYNCS:
            raise ValueError(
                f"perception_sync must be one of {', '.join(PERCEPTION_SYNCS)}, got {self.sync!r}"
            )
        self.pairer = FramePairer()
        need = required_inputs(str(self.param("task")))
        self.frame_poses = FramePoses(tuple(n for n in ("object", "bin") if n in need))
        self._unseen_reported = False
        # the last frame processed and what went out stamped with it (a re-send gets it again)
        self._frame_stamp: int | None = None
        self._frame_sent: list[tuple[object, object]] = []
        self._k: np.ndarray | None = None
        self._truth: dict[str, dict[int, np.ndarray]] = {"object": {}, "bin": {}}
        self._errors: dict[str, list[float]] = {"object": [], "bin": []}
        self._frames = 0
        sub = self.create_subscription
        reliability = str(self.param("image_reliability"))
        for topic, kind in ((names.COLOR_IMAGE, "color"), (names.DEPTH_IMAGE, "depth")):
            sub(Image, topic, lambda m, k=kind: self._image(k, m), for_image_reader(topic, reliability))
        sub(CameraInfo, names.CAMERA_INFO, self._info, for_image_reader(names.CAMERA_INFO, reliability))
        if "tf" in self.extrinsics.order:
            for topic in (names.TF_STATIC, names.TF):
                sub(TFMessage, topic, self._tf, for_tf_listener(topic))
        if "topic" in self.extrinsics.order:
            sub(PoseStamped, names.CAMERA_POSE, self._extrinsics, for_topic(names.CAMERA_POSE))
        if self.param("measure_error"):
            sub(
                PoseStamped,
                names.OBJECT_POSE,
                lambda m: self._ground_truth("object", m),
                for_topic(names.OBJECT_POSE),
            )
            sub(
                PoseStamped, names.BIN_POSE, lambda m: self._ground_truth("bin", m), for_topic(names.BIN_POSE)
            )
        self.pubs = {
            "object": self.create_publisher(
                PoseStamped, names.PERCEIVED_OBJECT_POSE, for_publisher(names.PERCEIVED_OBJECT_POSE)
            ),
            "bin": self.create_publisher(
                PoseStamped, names.PERCEIVED_BIN_POSE, for_publisher(names.PERCEIVED_BIN_POSE)
            ),
            "detection": self.create_publisher(
                PoseStamped, names.PERCEIVED_OBJECT_DETECTION, for_publisher(names.PERCEIVED_OBJECT_DETECTION)
            ),
        }
        self._start_filter(sub)

    def _tf(self, msg: TFMessage) -> None:
        try:
            self.extrinsics.add_tf([Transform(**f) for f in convert.tf_from_msg(msg)])
        except ValueError as e:
            self.status("bad_input", f"TF: {e}", level=1)

    def _extrinsics(self, msg: PoseStamped) -> None:
        try:
            p = convert.pose_from_msg(msg)
            self.extrinsics.set_topic(p.position, p.orientation)
        except ValueError as e:
            self.status("bad_input", f"{names.CAMERA_POSE}: {e}", level=1)

    def _info(self, msg: CameraInfo) -> None:
        try:
            self._k = convert.intrinsics_from_msg(msg).k
        except ValueError as e:
            self.status("bad_input", str(e), level=1)

    def _ground_truth(self, name: str, msg: PoseStamped) -> None:
        p = convert.pose_from_msg(msg, check=False)
        truth = self._truth[name]
        truth[p.stamp_ns] = p.position
        for old in sorted(truth)[:-50]:
            del truth[old]

    def _image(self, kind: str, msg: Image) -> None:
        try:
            img = convert.image_from_msg(msg)
        except ValueError as e:
            self.status("bad_input", str(e), level=1)
            return
        pair = self.pairer.add(kind, img.stamp_ns, img)
        if pair is None or self._k is None:
            return  # (without intrinsics a frame waits for its re-send)
        c, d = pair
        if c.stamp_ns == self._frame_stamp:  # a re-sent frame (lockstep): what it gave, again
            for pub, msg in self._frame_sent:
                pub.publish(msg)
            return
        used = self.extrinsics.pose(c.frame_id or names.OPTICAL_FRAME)
        if used is None:
            return
        source, camera = used
        if source != self._extrinsics_from:
            self._extrinsics_from = source
            self.status("extrinsics", f"camera pose of {camera.child!r} from {source}", source=source)
        try:
            found = self.core.detect(c.pixels, d.pixels, self._k, camera.translation, camera.rotation)
        except ValueError as e:
            self.status("bad_input", str(e), level=1)
            return
        self._frame_stamp, self._frame_sent = c.stamp_ns, []
        for name, det in found.items():
            if self.sync == "latest":
                self._publish_detection(name, c.stamp_ns, det.position)
            truth = self._truth[name].get(c.stamp_ns)
            if truth is not None:
                self._errors[name].append(float(np.linalg.norm(det.position - truth)))
        if self.sync == "stamp":
            self._publish_frame(c.stamp_ns, {n: det.position for n, det in found.items()})
        self._frames += 1
        self._report()

    def _report(self) -> None:
        if self._frames % int(self.param("report_every")) != 0:
            return
        held = {f"{n}_held_frames": v for n, v in self.frame_poses.held_frames.items()}
        if any(self._errors.values()):
            med = {f"{n}_error_m": f"{np.median(e):.4f}" for n, e in self._errors.items() if e}
            self.status(
                "error_vs_ground_truth",
                ", ".join(f"{k} {v}" for k, v in med.items()),
                frames=self._frames,
                **med,
                **(held if self.sync == "stamp" else {}),
            )
        elif self.sync == "stamp":
            self.status("frames", f"{self._frames} frames", log=False, frames=self._frames, **held)

    def _publish_frame(self, stamp_ns: int, found: dict[str, np.ndarray]) -> None:
        """perception_sync stamp: a pose stamped with this frame for every object seen this
        episode; a frame before the first sight of one publishes nothing for it (the tick waits
        for the bridge's re-send), reported once an episode."""
        poses = self.frame_poses.frame(stamp_ns, found)
        for name, fp in poses.items():
            if not fp.held:
                self._publish_detection(name, stamp_ns, fp.position)
            elif name == "object" and self.tracker is not None:
                self._frame_due.add(stamp_ns)  # the filter's prediction for this frame's tick
                self._publish_frame_estimate()
            else:
                self._send(self.pubs[name], convert.pose_to_msg(data.Pose(stamp_ns, fp.position)), stamp_ns)
        unseen = [n for n in self.frame_poses.objects if n not in poses]
        if unseen and not self._unseen_reported:
            self._unseen_reported = True
            self.status(
                "no_estimate",
                f"{', '.join(unseen)} not seen yet this episode: no pose for frame {stamp_ns}",
                level=1,
                stamp_ns=stamp_ns,
            )

    # -- the block tracker (filter: kalman) -------------------------------------------------------
    def _start_filter(self, sub) -> None:
        """With ``filter: kalman`` the block's pose on PERCEIVED_OBJECT_POSE is the tracker's, at
        every state tick (forecast ``filter_lead`` s ahead: a consumer answers the next tick
        with it), with its covariance on PERCEIVED_OBJECT_POSE_COV; raw detections always go to
        PERCEIVED_OBJECT_DETECTION."""
        self.filter = str(self.param("filter"))
        if self.filter not in FILTERS:
            raise ValueError(f"filter must be one of {', '.join(FILTERS)}, got {self.filter!r}")
        self.lead_s = float(self.param("filter_lead"))
        self.tracker: BlockTracker | None = None
        self._frame_due: set[int] = set()  # stamp sync: frames whose tick's estimate is not out yet
        if self.filter != "kalman":
            if self.sync == "stamp":  # held-over poses are of this episode only
                sub(String, names.EPISODE, self._episode, for_topic(names.EPISODE))
            return
        self.tracker = BlockTracker()
        self._tick_inputs = TickAssembler(("ee", "fingers"))
        self.pubs["cov"] = self.create_publisher(
            PoseWithCovarianceStamped,
            names.PERCEIVED_OBJECT_POSE_COV,
            for_publisher(names.PERCEIVED_OBJECT_POSE_COV),
        )
        sub(PoseStamped, names.EE_POSE, self._ee, for_topic(names.EE_POSE))
        sub(JointState, names.GRIPPER_STATE, self._fingers, for_topic(names.GRIPPER_STATE))
        sub(String, names.EPISODE, self._episode, for_topic(names.EPISODE))

    def _send(self, pub, msg, stamp_ns: int) -> None:
        """Publish; kept for a re-send of the frame when stamped with the last frame."""
        pub.publish(msg)
        if stamp_ns == self._frame_stamp:
            self._frame_sent.append((pub, msg))

    def _publish_detection(self, name: str, stamp_ns: int, position: np.ndarray) -> None:
        msg = convert.pose_to_msg(data.Pose(stamp_ns, position))
        if name == "object":
            self._send(self.pubs["detection"], msg, stamp_ns)
        if name != "object" or self.tracker is None:
            self._send(self.pubs[name], msg, stamp_ns)
            return
        self.tracker.measure(stamp_ns, position)
        if self.sync == "stamp":
            self._frame_due.add(stamp_ns)
            self._publish_frame_estimate()
        else:
            self._publish_estimate()

    def _ee(self, msg: PoseStamped) -> None:
        try:
            p = convert.pose_from_msg(msg)
        except ValueError as e:
            self.status("bad_input", f"{names.EE_POSE}: {e}", level=1)
            return
        self._tick("ee", p.stamp_ns, p.position)

    def _fingers(self, msg: JointState) -> None:
        try:
            g = convert.gripper_state_from_msg(msg)
        except ValueError as e:
            self.status("bad_input", str(e), level=1)
            return
        self._tick("fingers", g.stamp_ns, g.fingers)

    def _tick(self, name: str, stamp_ns: int, value: np.ndarray) -> None:
        snap = self._tick_inputs.add(name, stamp_ns, value)
        if snap is not None and self.tracker is not None and snap.fingers is not None:
            self.tracker.tick(snap.stamp_ns, snap.ee, snap.fingers)
            if self.sync == "stamp":
                self._publish_frame_estimate()
            else:
                self._publish_estimate()

    def _episode(self, msg: String) -> None:
        """A reset put the block somewhere else: the track starts again from its detections."""
        if self.tracker is not None:
            self.tracker.reset()
            self._tick_inputs.reset()
        self.frame_poses.reset()
        self.pairer.reset()
        self._frame_stamp, self._frame_sent = None, []
        self._frame_due.clear()
        self._unseen_reported = False

    def _publish_frame_estimate(self) -> None:
        """Stamp sync: the tracker's estimate at a processed frame's tick, once the tracker has
        that tick (frame and state arrive in either order); frames it has passed are dropped."""
        est = self.tracker.estimate(0.0) if self.tracker is not None else None
        if est is None or not self._frame_due or min(self._frame_due) > est.stamp_ns:
            return
        if est.stamp_ns in self._frame_due:
            self._publish_estimate(0.0)
        self._frame_due = {s for s in self._frame_due if s > est.stamp_ns}

    def _publish_estimate(self, lead_s: float | None = None) -> None:
        lead = self.lead_s if lead_s is None else lead_s
        est = self.tracker.estimate(lead) if self.tracker is not None else None
        if est is None:
            return
        pose = convert.pose_to_msg(data.Pose(est.stamp_ns, est.position))
        self._send(self.pubs["object"], pose, est.stamp_ns)
        cov = np.zeros((6, 6))
        cov[:3, :3] = est.covariance
        cov[3:, 3:] = np.eye(3) * UNKNOWN_ROTATION_VARIANCE
        m = PoseWithCovarianceStamped(header=pose.header)
        m.pose.pose = pose.pose
        m.pose.covariance = [float(v) for v in cov.reshape(-1)]
        self._send(self.pubs["cov"], m, est.stamp_ns)


def main(args: list[str] | None = None) -> int:
    return main_of(Perception, args)


if __name__ == "__main__":
    raise SystemExit(main())
