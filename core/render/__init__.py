"""Face rendering (issue #11): channels or markers → a drawn face → H.264 MP4 with audio."""
from __future__ import annotations

from .face import FacePainter, FaceStyle
from .mp4 import Mp4Writer, probe, read_audio, read_frames
from .sidebyside import phone_strip, render_side_by_side, shared_rest
from .rig import RestGeometry, channel_matrix, markers_from_channels, sample_channels
from .video import (ChannelFace, MarkerFace, frame_times, render_channels_video,
                    render_markers_video, write_face_video)

__all__ = ["ChannelFace", "FacePainter", "FaceStyle", "MarkerFace", "Mp4Writer", "RestGeometry",
           "channel_matrix", "frame_times", "markers_from_channels", "probe", "read_audio",
           "phone_strip", "read_frames", "render_channels_video", "render_markers_video",
           "render_side_by_side", "sample_channels", "shared_rest",
           "write_face_video"]
