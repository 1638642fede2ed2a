"""Cheap checks of a corpus's media at import: a video or audio file that cannot be opened is bad
input named by file, found before the project is written (not later, in the workstation)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import BadInput
from ..videofile import check_opened, check_video_path, container_fps, no_readable_frame


@dataclass(frozen=True)
class VideoInfo:
    """What the container says of a video: frames (0 if it does not say), fps (0 if it does not
    say a sane one, by `core.videofile.sane_fps`), (width, height)."""

    n_frames: int
    fps: float
    size: tuple[int, int]


def probe_video(path: str | Path) -> VideoInfo:
    """Open a video and decode its first frame; BadInput if empty, not a video, or frameless."""
    import cv2

    path = check_video_path(path)
    cap = _capture(cv2, path)
    try:
        check_opened(cap, path)
        ok, frame = cap.read()
        if not ok or frame is None:
            raise no_readable_frame(path)
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        h, w = frame.shape[:2]
        return VideoInfo(max(n, 0), container_fps(cap, fallback=0.0), (int(w), int(h)))
    finally:
        cap.release()


def _capture(cv2, path: Path):
    """A capture through FFmpeg when OpenCV has it (quietly: a bad file is reported by us, not by
    OpenCV's log on stderr), else through any backend."""
    from cv2 import videoio_registry
    if not videoio_registry.hasBackend(cv2.CAP_FFMPEG):
        return cv2.VideoCapture(str(path))
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        return cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    finally:
        cv2.utils.logging.setLogLevel(level)


def probe_audio(path: str | Path) -> float:
    """Duration in seconds of an audio file (header only); BadInput if empty or unreadable."""
    import soundfile as sf

    path = Path(path)
    if not path.is_file():
        raise BadInput("audio file not found" if not path.exists() else
                       "is a folder, not an audio file", file=path)
    if path.stat().st_size == 0:
        raise BadInput("audio file is empty (0 bytes)", file=path,
                       hint="re-export the audio, or remove it from the folder")
    try:
        info = sf.info(str(path))
    except Exception as exc:  # soundfile raises LibsndfileError / RuntimeError / TypeError
        raise BadInput(f"cannot read audio: {exc}", file=path,
                       hint="use WAV, FLAC or OGG (16-bit PCM WAV is safest)") from None
    if info.frames <= 0 or info.samplerate <= 0:
        raise BadInput("audio file holds no samples", file=path,
                       hint="re-export the audio, or remove it from the folder")
    return info.frames / info.samplerate
