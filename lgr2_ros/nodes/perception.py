"""perception: RealSense-style colour + aligned depth + camera_info -> block and bin poses.

The extrinsics (optical frame in the world) come from the ``extrinsics`` parameter
[x, y, z, qx, qy, qz, qw] or, when it is empty, from the latched /lgr2/camera_pose (the
sim bridge publishes it; a hand-eye calibration node can too). Perceived poses carry the
image stamp. With ``measure_error`` the node compares each detection with the ground truth
of the same stamp (sim only) and reports the running median error on /lgr2/status.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image

from lgr2_msgs_py import convert, data, names
from lgr2_msgs_py.qos import for_publisher, for_topic
from lgr2_ros.nodes._common import Lgr2Node, main_of
from lgr2_ros.perception import PerceptionCore


class Perception(Lgr2Node):
    def __init__(self) -> None:
        super().__init__("perception")
        ext = list(self.param("extrinsics"))
        if len(ext) == 7:
            self.camera_pose: tuple[np.ndarray, np.ndarray] | None = (np.array(ext[:3]), np.array(ext[3:]))
        elif len(ext) <= 1:
            self.camera_pose = None
        else:
            raise ValueError(f"extrinsics must be [x, y, z, qx, qy, qz, qw], got {ext}")
        self.core = PerceptionCore(min_pixels=int(self.param("min_pixels")))
        self._color: data.Image | None = None
        self._depth: data.Image | None = None
        self._k: np.ndarray | None = None
        self._truth: dict[str, dict[int, np.ndarray]] = {"object": {}, "bin": {}}
        self._errors: dict[str, list[float]] = {"object": [], "bin": []}
        self._frames = 0
        sub = self.create_subscription
        sub(Image, names.COLOR_IMAGE, lambda m: self._image("color", m), for_topic(names.COLOR_IMAGE))
        sub(Image, names.DEPTH_IMAGE, lambda m: self._image("depth", m), for_topic(names.DEPTH_IMAGE))
        sub(CameraInfo, names.CAMERA_INFO, self._info, for_topic(names.CAMERA_INFO))
        if self.camera_pose is None:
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
        }

    def _extrinsics(self, msg: PoseStamped) -> None:
        p = convert.pose_from_msg(msg)
        self.camera_pose = (p.position, p.orientation)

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
        if kind == "color":
            self._color = img
        else:
            self._depth = img
        c, d = self._color, self._depth
        if c is None or d is None or c.stamp_ns != d.stamp_ns or self._k is None or self.camera_pose is None:
            return
        self._color = self._depth = None
        try:
            found = self.core.detect(c.pixels, d.pixels, self._k, *self.camera_pose)
        except ValueError as e:
            self.status("bad_input", str(e), level=1)
            return
        for name, det in found.items():
            self.pubs[name].publish(convert.pose_to_msg(data.Pose(c.stamp_ns, det.position)))
            truth = self._truth[name].get(c.stamp_ns)
            if truth is not None:
                self._errors[name].append(float(np.linalg.norm(det.position - truth)))
        self._frames += 1
        if self._frames % int(self.param("report_every")) == 0 and any(self._errors.values()):
            med = {f"{n}_error_m": f"{np.median(e):.4f}" for n, e in self._errors.items() if e}
            self.status(
                "error_vs_ground_truth",
                ", ".join(f"{k} {v}" for k, v in med.items()),
                frames=self._frames,
                **med,
            )


def main(args: list[str] | None = None) -> int:
    return main_of(Perception, args)


if __name__ == "__main__":
    raise SystemExit(main())
