"""A simulated RealSense D435 colour + aligned-depth camera on a MuJoCo model.

The camera publishes what the realsense2_camera driver publishes: an RGB image, a depth
image aligned to the colour frame (z-depth in metres along the optical axis), and the
pinhole intrinsics of the colour stream, so perception code deprojects sim and real
pixels the same way. Poses use the ROS optical frame (x right, y down, z forward).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

# D435 colour stream at 640x480: fx = fy ~ 615 px, i.e. a vertical field of view of ~42.6 deg.
D435_FOVY_DEG = 42.6
# MuJoCo cameras look along their -z with y up; the ROS optical frame looks along +z with y down.
_MJ_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraInfo:
    """Pinhole model of one stream plus the camera pose in the world (optical frame)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    position: np.ndarray
    rotation: np.ndarray

    @property
    def k(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def deproject(self, u: np.ndarray, v: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """World points (..., 3) of pixels (u, v) with z-depth in metres."""
        z = np.asarray(depth, dtype=float)
        x = (np.asarray(u, dtype=float) - self.cx) / self.fx * z
        y = (np.asarray(v, dtype=float) - self.cy) / self.fy * z
        cam = np.stack([x, y, z], axis=-1)
        return cam @ self.rotation.T + self.position

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates (..., 2) and depth (...,) of world points (..., 3)."""
        cam = (np.asarray(points, dtype=float) - self.position) @ self.rotation
        u = self.fx * cam[..., 0] / cam[..., 2] + self.cx
        v = self.fy * cam[..., 1] / cam[..., 2] + self.cy
        return np.stack([u, v, cam[..., 2]], axis=-1)


class RealSenseCamera:
    """Offscreen colour and depth renders of a named MuJoCo camera, shadows off for speed."""

    def __init__(self, model: mujoco.MjModel, camera: str, width: int = 640, height: int = 480) -> None:
        self._model = model
        self._cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self._cam_id < 0:
            raise ValueError(f"the model has no camera named {camera!r}")
        self.width = width
        self.height = height
        self._renderer: mujoco.Renderer | None = None

    def _get_renderer(self) -> mujoco.Renderer:
        if self._renderer is None:
            self._model.vis.global_.offwidth = max(self._model.vis.global_.offwidth, self.width)
            self._model.vis.global_.offheight = max(self._model.vis.global_.offheight, self.height)
            self._renderer = mujoco.Renderer(self._model, self.height, self.width)
            self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        return self._renderer

    def rgb(self, data: mujoco.MjData) -> np.ndarray:
        r = self._get_renderer()
        r.disable_depth_rendering()
        r.update_scene(data, self._cam_id)
        self._no_shadows(r)
        return r.render().copy()

    def depth(self, data: mujoco.MjData) -> np.ndarray:
        """Aligned depth in metres (float32), z along the optical axis like the D435."""
        r = self._get_renderer()
        r.enable_depth_rendering()
        r.update_scene(data, self._cam_id)
        out = r.render().astype(np.float32)
        r.disable_depth_rendering()
        return out

    @staticmethod
    def _no_shadows(r: mujoco.Renderer) -> None:
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False

    def info(self, data: mujoco.MjData) -> CameraInfo:
        fovy = np.deg2rad(self._model.cam_fovy[self._cam_id])
        f = 0.5 * self.height / np.tan(0.5 * fovy)
        rot = data.cam_xmat[self._cam_id].reshape(3, 3) @ _MJ_TO_OPTICAL
        return CameraInfo(
            width=self.width,
            height=self.height,
            fx=float(f),
            fy=float(f),
            cx=(self.width - 1) / 2.0,
            cy=(self.height - 1) / 2.0,
            position=data.cam_xpos[self._cam_id].copy(),
            rotation=rot,
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class CameraRenderMixin:
    """Gymnasium ``render`` plus ``render_rgbd`` / ``camera_info`` for an env that owns a
    ``camera`` (RealSenseCamera) over its MuJoCo ``data``: one implementation for every task."""

    camera: RealSenseCamera
    data: mujoco.MjData
    render_mode: str | None

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self.camera.rgb(self.data)
        if self.render_mode == "depth_array":
            return self.camera.depth(self.data)
        return None

    def render_rgbd(self) -> tuple[np.ndarray, np.ndarray]:
        """Colour (H, W, 3) uint8 and aligned z-depth (H, W) float32 metres, as a D435 gives."""
        return self.camera.rgb(self.data), self.camera.depth(self.data)

    def camera_info(self) -> CameraInfo:
        return self.camera.info(self.data)
