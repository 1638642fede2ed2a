"""One stimulus pane of the rater window: a QMediaPlayer drawn through a QVideoSink.

The frames are painted by the widget itself (so the window can be grabbed to PNG), with the
stimulus's first frame shown while idle. Sound goes to the default output through a
QAudioOutput; without an output device (a server, CI) or with `VISEMELAB_NO_AUDIO=1` the video
plays silently and `sigMessage` says so once. The device is looked up on the first play only.
"""
from __future__ import annotations

import os
from pathlib import Path

from PySide6.QtCore import QRectF, Qt, QUrl, Signal
from PySide6.QtGui import QColor, QImage, QPainter, QPen
from PySide6.QtWidgets import QSizePolicy, QWidget

NO_DEVICE = "No audio output device: the faces play without sound on this computer"


def first_frame(path: Path) -> QImage | None:
    """The first video frame of a file as a QImage (None if it cannot be decoded)."""
    try:
        import av
        import numpy as np
        with av.open(str(path)) as c:
            for frame in c.decode(video=0):
                arr = np.ascontiguousarray(frame.to_ndarray(format="rgb24"))
                h, w, _ = arr.shape
                return QImage(arr.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()
    except Exception:                           # damaged file: the player reports it on play
        return None
    return None


def audio_output(parent) -> tuple[object | None, str]:
    """(QAudioOutput on the default device, "") or (None, why there is no sound)."""
    if os.environ.get("VISEMELAB_NO_AUDIO"):
        return None, "Sound is turned off (VISEMELAB_NO_AUDIO): the faces play silently"
    from PySide6.QtMultimedia import QAudioOutput, QMediaDevices
    dev = QMediaDevices.defaultAudioOutput()
    if dev.isNull():
        return None, NO_DEVICE
    return QAudioOutput(dev, parent), ""


class StimulusPane(QWidget):
    """Plays one video; paints its frames scaled into the pane under a side label."""

    sigFinished = Signal()          # playback reached the end of the video
    sigMessage = Signal(str)        # a problem the rater should see

    def __init__(self, label: str, parent: QWidget | None = None):
        super().__init__(parent)
        self.label = label
        self.setMinimumSize(240, 180)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        self._image: QImage | None = None
        self._poster: QImage | None = None
        self._player = None
        self._audio = None
        self._audio_checked = False
        self.muted = False
        self.playing = False
        self.plays = 0                  # how often play() started since the last set_source

    def _ensure_player(self):
        if self._player is None:
            from PySide6.QtMultimedia import QMediaPlayer, QVideoSink
            self._player = QMediaPlayer(self)
            self._sink = QVideoSink(self)
            self._player.setVideoSink(self._sink)
            self._sink.videoFrameChanged.connect(self._frame)
            self._player.mediaStatusChanged.connect(self._status)
            self._player.errorOccurred.connect(self._error)
        return self._player

    def set_source(self, path: Path | None) -> None:
        """The stimulus to show (its first frame until played)."""
        self.stop()
        self.plays = 0
        self._poster = first_frame(path) if path is not None else None
        self._image = self._poster
        player = self._ensure_player()
        player.setSource(QUrl.fromLocalFile(str(path)) if path is not None else QUrl())
        self.update()

    def play(self, sound: bool = True) -> None:
        """Play from the start (with sound when `sound` and a device exists)."""
        player = self._ensure_player()
        if not self._audio_checked:
            self._audio_checked = True
            self._audio, why = audio_output(self)
            if self._audio is not None:
                player.setAudioOutput(self._audio)
            elif why:
                self.sigMessage.emit(why)
        if self._audio is not None:
            self._audio.setMuted(not sound)
        player.setPosition(0)
        player.play()
        self.playing = True
        self.plays += 1
        self.update()

    def stop(self) -> None:
        if self._player is not None:
            self._player.stop()
        if self.playing:
            self.playing = False
            self.update()

    def release(self) -> None:
        """Stop and free the player (its decoding threads) now, not at some later deletion."""
        player, self._player = self._player, None
        if player is None:
            return
        player.stop()
        player.setSource(QUrl())
        player.setVideoSink(None)
        player.deleteLater()
        self._sink.deleteLater()
        self.playing = False

    def _frame(self, frame) -> None:
        if frame.isValid():
            img = frame.toImage()
            if not img.isNull():
                self._image = img
                self.update()

    def _status(self, status) -> None:
        from PySide6.QtMultimedia import QMediaPlayer
        if status == QMediaPlayer.MediaStatus.EndOfMedia and self.playing:
            self.playing = False
            self.update()
            self.sigFinished.emit()
        elif status == QMediaPlayer.MediaStatus.InvalidMedia:
            self._fail("This video cannot be played")

    def _error(self, error, text: str) -> None:
        self._fail(f"This video cannot be played ({text or error.name})")

    def _fail(self, text: str) -> None:
        was = self.playing
        self.playing = False
        self.sigMessage.emit(text)
        if was:
            self.sigFinished.emit()

    def paintEvent(self, event) -> None:   # noqa: N802 (Qt)
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform)
        p.fillRect(self.rect(), QColor("#111317"))
        if self._image is not None and not self._image.isNull():
            iw, ih = self._image.width(), self._image.height()
            s = min(self.width() / iw, (self.height() - 30) / ih)
            w, h = iw * s, ih * s
            target = QRectF((self.width() - w) / 2, 30 + (self.height() - 30 - h) / 2, w, h)
            p.drawImage(target, self._image)
        p.setPen(QColor("#e8eaed"))
        font = p.font()
        font.setPointSizeF(12)
        font.setBold(True)
        p.setFont(font)
        p.drawText(QRectF(10, 4, self.width() - 20, 24), Qt.AlignmentFlag.AlignLeft, self.label)
        if self.playing:
            p.setPen(QPen(QColor("#3d6fd8"), 4))
            p.drawRect(self.rect().adjusted(2, 2, -2, -2))
        p.end()
