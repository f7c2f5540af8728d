"""Colour segmentation + aligned depth -> world positions of the block and the bin.

The block is the red cube, the bin the blue box (their MJCF colours; on hardware pass the
HSV ranges of your objects). Pixels of a colour are deprojected with their depth through
the pinhole intrinsics and the camera pose (world <- optical frame). The block centre is
the median of its surface points pushed half a block along the mean viewing ray (the
camera sees the near faces). The bin centre is a template fit: the centre (coarse-to-fine
grid search to 1 mm) that puts the most top-rim points on the bin's known square wall
ring, which stays right when the gripper or the block hides part of the bin.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from lgr2_ros.world import workspace as ws


@dataclass(frozen=True)
class ColourRange:
    """OpenCV HSV bounds (H 0..180); two ranges for red, which wraps around H = 0."""

    ranges: tuple[tuple[tuple[int, int, int], tuple[int, int, int]], ...]


RED = ColourRange((((0, 120, 60), (8, 255, 255)), ((172, 120, 60), (180, 255, 255))))
BLUE = ColourRange((((100, 120, 60), (125, 255, 255)),))


@dataclass(frozen=True)
class Detection:
    position: np.ndarray  # (3,) world
    pixels: int


def _quat_to_rot(q: np.ndarray) -> np.ndarray:
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class PerceptionCore:
    def __init__(
        self, min_pixels: int = 12, block: ColourRange = RED, bin_colour: ColourRange = BLUE
    ) -> None:
        self.min_pixels, self.block, self.bin_colour = min_pixels, block, bin_colour

    @staticmethod
    def mask(rgb: np.ndarray, colour: ColourRange) -> np.ndarray:
        hsv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2HSV)
        m = np.zeros(rgb.shape[:2], dtype=np.uint8)
        for lo, hi in colour.ranges:
            m |= cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
        return cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0

    @staticmethod
    def points(
        mask: np.ndarray, depth_m: np.ndarray, k: np.ndarray, position: np.ndarray, orientation: np.ndarray
    ) -> np.ndarray:
        """World points (N, 3) of the masked pixels that have a depth return."""
        v, u = np.nonzero(mask & (depth_m > 0))
        z = depth_m[v, u]
        cam = np.stack([(u - k[0, 2]) / k[0, 0] * z, (v - k[1, 2]) / k[1, 1] * z, z], axis=-1)
        return cam @ _quat_to_rot(orientation).T + np.asarray(position, dtype=float)

    def detect(
        self,
        rgb: np.ndarray,
        depth_mm: np.ndarray,
        k: np.ndarray,
        position: np.ndarray,
        orientation: np.ndarray,
    ) -> dict[str, Detection]:
        """Detections by name ("object", "bin"); a colour with too few pixels is left out."""
        if rgb.shape[:2] != depth_mm.shape:
            raise ValueError(f"colour {rgb.shape[:2]} and depth {depth_mm.shape} are not aligned")
        depth = depth_mm.astype(np.float64) * 1e-3
        out: dict[str, Detection] = {}
        pts = self.points(self.mask(rgb, self.block), depth, k, position, orientation)
        if len(pts) >= self.min_pixels:
            ray = np.median(pts, axis=0) - np.asarray(position, dtype=float)
            centre = np.median(pts, axis=0) + ws.BLOCK_HALF * ray / np.linalg.norm(ray)
            out["object"] = Detection(centre, len(pts))
        pts = self.points(self.mask(rgb, self.bin_colour), depth, k, position, orientation)
        if len(pts) >= self.min_pixels:
            rim = pts[pts[:, 2] > np.percentile(pts[:, 2], 80), :2]
            xy = self._fit_bin(rim)
            out["bin"] = Detection(np.array([xy[0], xy[1], ws.TABLE_TOP_Z]), len(pts))
        return out

    @staticmethod
    def _fit_bin(rim: np.ndarray) -> np.ndarray:
        half = ws.BIN_INNER_HALF + ws.BIN_WALL / 2
        rim = rim[:: max(1, len(rim) // 300)]
        best = np.median(rim, axis=0)
        for span, step in ((0.06, 0.006), (0.006, 0.001)):  # coarse, then fine
            offsets = np.arange(-span, span + step / 2, step)
            cand = best + np.stack(np.meshgrid(offsets, offsets, indexing="ij"), axis=-1).reshape(-1, 2)
            cheb = np.max(np.abs(rim[None, :, :] - cand[:, None, :]), axis=2)
            score = np.sum(np.abs(cheb - half) < 0.006, axis=1)
            best = cand[score == score.max()].mean(axis=0)
        return best
