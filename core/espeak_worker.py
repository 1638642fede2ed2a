"""Speak X-SAMPA-derived phoneme strings with espeak-ng's library; run as a separate process.

espeak-ng keeps synthesis state (the glottal phase) from one call to the next, so the same
phrase comes out a few samples different the second time. A fresh process per utterance makes
the demo corpus deterministic. Standard library only, so the process starts fast.

Input on stdin: JSON {"voice": str, "wpm": int, "pitch": int, "phrases": [str, ...],
"input": "phonemes" (default: each phrase is an espeak phoneme string) or "text"}.
Output on stdout: JSON {"rate": int, "results": [{"events": [[name, sample], ...],
"words": [[text_position, length, sample], ...], "audio": base64 of little-endian int16}, ...]},
or {"error": str}.
"""
from __future__ import annotations

import base64
import ctypes
import ctypes.util
import json
import sys

EV_WORD = 1
EV_PHONEME = 7
AUDIO_SYNCHRONOUS = 2
INIT_PHONEME_EVENTS = 0x0001
INIT_DONT_EXIT = 0x8000
CHARS_UTF8 = 1
PHONEMES_INPUT = 0x100
RATE, PITCH = 1, 3


class _ID(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("unique_identifier", ctypes.c_uint),
                ("text_position", ctypes.c_int), ("length", ctypes.c_int),
                ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                ("user_data", ctypes.c_void_p), ("id", _ID)]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int,
                             ctypes.POINTER(_Event))


def load_library():
    """The espeak-ng shared library, or None."""
    name = ctypes.util.find_library("espeak-ng") or "libespeak-ng.so.1"
    try:
        return ctypes.CDLL(name)
    except OSError:
        return None


def speak(request: dict) -> dict:
    """Synthesise every phrase of the request (see the module docstring)."""
    lib = load_library()
    if lib is None:
        return {"error": "espeak-ng library not found"}
    chunks: list[bytes] = []
    events: list[list] = []
    words: list[list] = []

    def on_synth(wav, n, evs) -> int:
        if n > 0 and wav:
            chunks.append(ctypes.string_at(wav, 2 * n))
        i = 0
        while evs[i].type != 0:
            if evs[i].type == EV_PHONEME:
                events.append([evs[i].id.string.decode("ascii", "replace"), int(evs[i].sample)])
            elif evs[i].type == EV_WORD:
                words.append([int(evs[i].text_position), int(evs[i].length), int(evs[i].sample)])
            i += 1
        return 0

    cb = _CALLBACK(on_synth)
    rate = lib.espeak_Initialize(AUDIO_SYNCHRONOUS, 0, None, INIT_PHONEME_EVENTS | INIT_DONT_EXIT)
    if rate <= 0:
        return {"error": "espeak-ng did not initialise"}
    lib.espeak_SetSynthCallback(cb)
    lib.espeak_Synth.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int,
                                 ctypes.c_uint, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p]
    if lib.espeak_SetVoiceByName(str(request["voice"]).encode()) != 0:
        return {"error": f"espeak-ng has no voice {request['voice']!r}"}
    lib.espeak_SetParameter(RATE, int(request.get("wpm", 170)), 0)
    lib.espeak_SetParameter(PITCH, int(request.get("pitch", 50)), 0)
    as_text = request.get("input", "phonemes") == "text"
    results = []
    for phrase in request["phrases"]:
        chunks.clear()
        events.clear()
        words.clear()
        text = (phrase if as_text else f"[[{phrase}]]").encode()
        flags = CHARS_UTF8 if as_text else CHARS_UTF8 | PHONEMES_INPUT
        lib.espeak_Synth(text, len(text) + 1, 0, 1, 0, flags, None, None)
        lib.espeak_Synchronize()
        results.append({"events": list(events), "words": list(words),
                        "audio": base64.b64encode(b"".join(chunks)).decode("ascii")})
    return {"rate": int(rate), "results": results}


def main() -> int:
    try:
        request = json.loads(sys.stdin.read())
        out = speak(request)
    except (ValueError, KeyError, TypeError) as exc:
        out = {"error": f"bad request: {exc}"}
    sys.stdout.write(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
