"""Frames to files: looping GIFs (Pillow), MP4 (imageio-ffmpeg, the ``video`` extra) and PNGs.

``replay`` collects RGB frames (``(H, W, 3)`` uint8 arrays) from whatever the task renders; this module
thins them to a frame budget, fits them into a size and writes them. The format follows the file's
suffix, so one ``--out`` option serves every task.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

VIDEO_SUFFIXES = (".gif", ".mp4")


def pick_frames(frames: Sequence[np.ndarray], n_frames: int | None) -> list[np.ndarray]:
    """At most ``n_frames`` frames, evenly spaced and keeping the first and the last (None: all)."""
    return [frames[k] for k in frame_indices(len(frames), n_frames)]


def frame_indices(count: int, n_frames: int | None) -> list[int]:
    """Which of ``count`` frames :func:`pick_frames` keeps: known before any is drawn, so a film renders
    only the frames it writes."""
    if n_frames is None or count <= n_frames:
        return list(range(count))
    return [int(k) for k in np.unique(np.linspace(0, count - 1, n_frames).round().astype(int))]


def fit_frames(frames: Sequence[np.ndarray], size: tuple[int, int] | None) -> list[np.ndarray]:
    """Frames scaled to fit inside ``size = (width, height)``, keeping their aspect (None: as they are)."""
    if size is None or not frames:
        return list(frames)
    height, width = frames[0].shape[:2]
    scale = min(size[0] / width, size[1] / height)
    target = (max(2, round(width * scale)), max(2, round(height * scale)))
    if target == (width, height):
        return list(frames)
    image = _pillow()
    return [np.asarray(image.fromarray(f).resize(target, image.Resampling.BILINEAR)) for f in frames]


def write_video(path: str | Path, frames: Sequence[np.ndarray], fps: int) -> None:
    """A ``.gif`` (looping) or ``.mp4`` (H.264) of the frames, by the path's suffix."""
    path = Path(path)
    if not frames:
        raise ValueError("no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".mp4":
        write_mp4(path, frames, fps)
    elif path.suffix.lower() == ".gif":
        write_gif(path, frames, fps)
    else:
        raise ValueError(f"out must end in one of {VIDEO_SUFFIXES}, got {path}")


def write_gif(path: str | Path, frames: Sequence[np.ndarray], fps: int) -> None:
    """An endlessly looping GIF of RGB frames (Pillow, which matplotlib already depends on)."""
    image_module = _pillow()
    images = [image_module.fromarray(np.asarray(frame, dtype=np.uint8)) for frame in frames]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    images[0].save(
        path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0, optimize=True
    )


def write_mp4(path: str | Path, frames: Sequence[np.ndarray], fps: int) -> None:
    """H.264 in an MP4 through imageio-ffmpeg's bundled ffmpeg (frames padded to even sizes)."""
    from dreps_gym.extras import require

    imageio_ffmpeg = require("imageio_ffmpeg", "MP4 films (or write a .gif)")
    even = [_pad_even(np.asarray(frame, dtype=np.uint8)) for frame in frames]
    height, width = even[0].shape[:2]
    writer = imageio_ffmpeg.write_frames(
        str(path), (width, height), fps=fps, macro_block_size=1, output_params=["-loglevel", "error"]
    )
    writer.send(None)  # start the ffmpeg process
    try:
        for frame in even:
            writer.send(np.ascontiguousarray(frame))
    finally:
        writer.close()


def write_png(path: str | Path, image: np.ndarray) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    _pillow().fromarray(np.asarray(image, dtype=np.uint8)).save(path)


def _pad_even(frame: np.ndarray) -> np.ndarray:
    """H.264's 4:2:0 sampling needs even sizes: repeat the last row/column where one is odd."""
    pad = ((0, frame.shape[0] % 2), (0, frame.shape[1] % 2), (0, 0))
    return np.pad(frame, pad, mode="edge") if any(p[1] for p in pad) else frame


def _pillow() -> Any:
    try:
        from PIL import Image
    except ImportError as err:  # pragma: no cover - Pillow comes with matplotlib
        raise ImportError('replay needs Pillow: pip install "dreps-gym[replay]"') from err
    return Image
