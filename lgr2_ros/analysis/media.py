"""Frames to a small video file, through the ffmpeg binary that imageio-ffmpeg ships."""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

FORMATS = {
    # container: (codec, mime, extra ffmpeg output flags)
    "mp4": ("libx264", "video/mp4", ["-preset", "veryfast", "-crf", "28", "-movflags", "+faststart"]),
    "webm": ("libvpx-vp9", "video/webm", ["-b:v", "0", "-crf", "40", "-deadline", "realtime"]),
}


def encode_video(frames: Sequence[np.ndarray], fps: float = 10.0, fmt: str = "mp4") -> tuple[bytes, str]:
    """``frames`` (H x W x 3 uint8, all one size) as an H.264 MP4 or a VP9 WebM: the file's bytes
    and its MIME type. Sizes need not be even; the last row or column is repeated to pad them."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown video format {fmt!r} (known: {', '.join(FORMATS)})")
    if not len(frames):
        raise ValueError("no frames to encode")
    import imageio_ffmpeg

    codec, mime, flags = FORMATS[fmt]
    first = np.asarray(frames[0])
    h, w = first.shape[:2]
    ph, pw = h + h % 2, w + w % 2  # yuv420p needs even sizes
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"video.{fmt}"
        writer = imageio_ffmpeg.write_frames(
            str(path),
            (pw, ph),
            fps=fps,
            codec=codec,
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            macro_block_size=1,
            output_params=flags,
            ffmpeg_log_level="error",
        )
        writer.send(None)  # start ffmpeg
        for frame in frames:
            a = np.asarray(frame, dtype=np.uint8)[..., :3]
            if a.shape[:2] != (h, w):
                raise ValueError(f"frame of size {a.shape[:2]}, the first was {(h, w)}")
            if (ph, pw) != (h, w):
                a = np.pad(a, ((0, ph - h), (0, pw - w), (0, 0)), mode="edge")
            writer.send(np.ascontiguousarray(a))
        writer.close()
        return path.read_bytes(), mime


def fit_width(frame: np.ndarray, width: int) -> np.ndarray:
    """``frame`` (H x W x 3 uint8) shrunk, aspect kept and pixels area-averaged, to ``width``
    pixels wide; a frame that is not wider comes back as it is."""
    a = np.asarray(frame, dtype=np.uint8)[..., :3]
    h, w = a.shape[:2]
    if w <= width:
        return a
    from PIL import Image

    size = (int(width), max(1, round(h * width / w)))
    return np.asarray(Image.fromarray(np.ascontiguousarray(a)).resize(size, Image.Resampling.BOX))
