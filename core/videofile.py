"""The checks every opening of a video file makes, and the one frame-rate fallback rule.

Used by the import's cheap probe (`core.importers.media.probe_video`) and by the reader the
tracker and the GUI use (`core.tracking.video.VideoReader`), so both refuse the same files with
the same messages and agree on a video's frame rate.
"""
from __future__ import annotations

import math
from pathlib import Path

from .errors import BadInput

DEFAULT_FPS = 25.0
"""The frame rate assumed when neither the container nor the caller knows a sane one."""

FPS_RANGE = (1.0, 1000.0)
"""Container frame rates outside this range (or NaN, 0) are taken as unknown."""

_HINT = "check that the file plays; an mp4 cut short loses its index"


def check_video_path(path: str | Path) -> Path:
    """The path of an existing, non-empty file; BadInput (not found, a folder, 0 bytes) otherwise."""
    path = Path(path)
    if not path.exists():
        raise BadInput("video file not found", file=str(path))
    if path.is_dir():
        raise BadInput("is a folder, not a video file", file=str(path))
    if path.stat().st_size == 0:
        raise BadInput("video file is empty (0 bytes)", file=str(path),
                       hint="re-export or re-copy the recording")
    return path


def check_opened(cap, path: str | Path) -> None:
    """BadInput unless the capture opened (the file's format is known and it has an index)."""
    if not cap.isOpened():
        raise BadInput("cannot open as a video (unknown format, or a truncated file without its "
                       "index)", file=str(path), hint=_HINT)


def no_readable_frame(path: str | Path) -> BadInput:
    """The error for a video that opens but whose first frame cannot be decoded."""
    return BadInput("video has no readable frame (zero-length or corrupt)", file=str(path),
                    hint=_HINT)


def sane_fps(value: float | None, fallback: float | None = DEFAULT_FPS) -> float | None:
    """`value` when it is a plausible frame rate (finite, within FPS_RANGE), else `fallback`."""
    try:
        v = float(value or 0.0)
    except (TypeError, ValueError):
        return fallback
    return v if math.isfinite(v) and FPS_RANGE[0] <= v <= FPS_RANGE[1] else fallback


def container_fps(cap, fallback: float | None = DEFAULT_FPS) -> float | None:
    """The frame rate the capture's container states, by `sane_fps` (else `fallback`)."""
    import cv2
    return sane_fps(cap.get(cv2.CAP_PROP_FPS), fallback)
