"""H.264 video files through imageio-ffmpeg (its bundled ffmpeg; nothing to install).

``macro_block_size=1`` keeps the real frame size: the default of 16 would silently pad a
360-pixel-high frame to 368. Frames are written to a temporary file that is moved into place
only when the video is complete.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import imageio_ffmpeg
import numpy as np

from dronecine.files import atomic_path


@contextmanager
def video_writer(path: str | Path, width: int, height: int, fps: float) -> Iterator:
    """Yields ``write(frame_bgr)``; the file appears at ``path`` only on success."""
    if width % 2 or height % 2:
        raise ValueError(f"H.264 with yuv420p needs even frame sizes, got {width} x {height}")
    with atomic_path(path) as tmp:
        gen = imageio_ffmpeg.write_frames(str(tmp), (width, height), pix_fmt_in="bgr24", pix_fmt_out="yuv420p",
                                          fps=fps, codec="libx264", macro_block_size=1, quality=7,
                                          output_params=["-movflags", "+faststart"])
        gen.send(None)

        def write(frame: np.ndarray) -> None:
            if frame.shape != (height, width, 3):
                raise ValueError(f"frame of shape {frame.shape}, expected {(height, width, 3)}")
            gen.send(np.ascontiguousarray(frame))

        try:
            yield write
        finally:
            gen.close()


def probe(path: str | Path) -> tuple[int, int, int]:
    """``(frames, width, height)`` of a video file, read back by ffmpeg."""
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    n = sum(1 for _ in reader)
    return n, int(meta["size"][0]), int(meta["size"][1])
