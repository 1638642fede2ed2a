"""Playback of part of a recording through QtMultimedia (QAudioSink), with a moving position.

Without an audio output device (a server, CI, a muted session) `play()` returns False and
`sigMessage` says so; nothing raises. `VISEMELAB_NO_AUDIO=1` turns playback off on purpose.
The output device is only looked up on the first play, so merely opening the workspace never
touches the sound system.
"""
from __future__ import annotations

import os

import numpy as np
from PySide6.QtCore import QBuffer, QByteArray, QIODevice, QObject, QTimer, Signal

NO_DEVICE = "No audio output device: playback is not available on this computer"


class AudioPlayer(QObject):
    """Plays [t0, t1) of mono samples; reports the position while playing."""

    sigStateChanged = Signal(bool)      # playing
    sigPosition = Signal(float)         # time in the recording (s) while playing
    sigMessage = Signal(str)            # a problem the user should see

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self.samples: np.ndarray | None = None
        self.sr = 0
        self._sink = None
        self._buffer: QBuffer | None = None
        self._t0 = 0.0
        self._t1 = 0.0
        self._rate = 0
        self._timer = QTimer(self)
        self._timer.setInterval(30)
        self._timer.timeout.connect(self._tick)
        self.last_message = ""

    def set_audio(self, samples: np.ndarray | None, sr: int) -> None:
        """The recording's mono samples (float, [-1, 1]) and rate; stops any playback."""
        self.stop()
        self.samples = None if samples is None else np.asarray(samples, dtype=np.float32)
        self.sr = int(sr)

    @property
    def playing(self) -> bool:
        return self._sink is not None

    def _say(self, text: str) -> None:
        self.last_message = text
        self.sigMessage.emit(text)

    def _device(self):
        """(device, format, rate, channels) to play through, or None with a message."""
        if os.environ.get("VISEMELAB_NO_AUDIO"):
            self._say("Audio playback is turned off (VISEMELAB_NO_AUDIO)")
            return None
        try:
            from PySide6.QtMultimedia import QAudioFormat, QMediaDevices
        except ImportError:
            self._say("Qt Multimedia is not installed: playback is not available")
            return None
        dev = QMediaDevices.defaultAudioOutput()
        if dev.isNull():
            self._say(NO_DEVICE)
            return None
        fmt = QAudioFormat()
        fmt.setSampleRate(self.sr)
        fmt.setChannelCount(1)
        fmt.setSampleFormat(QAudioFormat.SampleFormat.Int16)
        if not dev.isFormatSupported(fmt):
            pref = dev.preferredFormat()
            fmt.setSampleRate(pref.sampleRate())
            fmt.setChannelCount(max(pref.channelCount(), 1))
            if not dev.isFormatSupported(fmt):
                self._say(f"The audio device '{dev.description()}' cannot play 16-bit audio")
                return None
        return dev, fmt, fmt.sampleRate(), fmt.channelCount()

    def play(self, t0: float, t1: float | None = None) -> bool:
        """Play from t0 to t1 (None: the end); False (and a message) when it cannot."""
        self.stop()
        if self.samples is None or not self.sr:
            self._say("No audio to play for this recording")
            return False
        n = len(self.samples)
        a = int(min(max(t0, 0.0), n / self.sr) * self.sr)
        b = n if t1 is None else int(min(max(t1, 0.0), n / self.sr) * self.sr)
        if b - a < int(0.01 * self.sr):
            self._say("Nothing to play: the stretch is shorter than 10 ms")
            return False
        found = self._device()
        if found is None:
            return False
        dev, fmt, rate, channels = found
        from PySide6.QtMultimedia import QAudio, QAudioSink
        x = self.samples[a:b].astype(np.float64)
        if rate != self.sr:
            from scipy.signal import resample_poly
            g = np.gcd(rate, self.sr)
            x = resample_poly(x, rate // g, self.sr // g)
        pcm = np.clip(x * 32767.0, -32768, 32767).astype("<i2")
        if channels > 1:
            pcm = np.repeat(pcm[:, None], channels, axis=1).ravel()
        self._buffer = QBuffer(self)
        self._buffer.setData(QByteArray(pcm.tobytes()))
        self._buffer.open(QIODevice.OpenModeFlag.ReadOnly)
        sink = QAudioSink(dev, fmt, self)
        sink.stateChanged.connect(self._state_changed)
        self._sink, self._rate = sink, rate
        self._t0, self._t1 = a / self.sr, b / self.sr
        sink.start(self._buffer)
        if sink.error() != QAudio.Error.NoError:
            self.stop()
            self._say(f"The audio device failed to start ({sink.error().name})")
            return False
        self._timer.start()
        self.sigStateChanged.emit(True)
        return True

    def stop(self) -> None:
        """Stop playing (no-op when idle)."""
        sink, self._sink = self._sink, None
        self._timer.stop()
        if sink is not None:
            sink.stateChanged.disconnect(self._state_changed)
            sink.stop()
            sink.deleteLater()
        if self._buffer is not None:
            self._buffer.close()
            self._buffer.deleteLater()
            self._buffer = None
        if sink is not None:
            self.sigStateChanged.emit(False)

    def position(self) -> float:
        """Where playback is now (s in the recording)."""
        if self._sink is None:
            return self._t0
        return min(self._t0 + self._sink.processedUSecs() / 1e6, self._t1)

    def _tick(self) -> None:
        if self._sink is not None:
            self.sigPosition.emit(self.position())

    def _state_changed(self, state) -> None:
        from PySide6.QtMultimedia import QAudio
        if state == QAudio.State.IdleState:       # played to the end of the buffer
            self.stop()
        elif state == QAudio.State.StoppedState and self._sink is not None \
                and self._sink.error() != QAudio.Error.NoError:
            err = self._sink.error().name
            self.stop()
            self._say(f"Playback stopped: the audio device reported {err}")
