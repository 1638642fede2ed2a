"""Semi-supervised marker tracking: detection, identification, quality flags, resume and fill.

Headless (no Qt): the tracking workspace and `visemelab track` both call this package.
"""
from __future__ import annotations

from .csvio import read_track_csv, track_to_csv
from .detect import DetectParams, Detections
from .engine import TrackReport, TrackResult, interpolate_gaps, retrack, track_video
from .identify import parse_init
from .qc import REASONS, QCParams, bilabial_flags, count_reasons, flagged_frames
from .tracker import TrackParams
from .video import VideoReader

__all__ = ["VideoReader", "track_video", "retrack", "interpolate_gaps", "TrackResult",
           "TrackReport", "TrackParams", "QCParams", "DetectParams", "Detections",
           "parse_init", "REASONS", "bilabial_flags", "count_reasons", "flagged_frames",
           "track_to_csv", "read_track_csv"]
