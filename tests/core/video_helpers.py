"""Test helpers for video reading: a capture wrapper that counts seeks."""
from __future__ import annotations

import cv2


class CountingCapture:
    """Wraps a cv2.VideoCapture and counts seeks (set(CAP_PROP_POS_FRAMES, ...))."""

    def __init__(self, cap):
        self.cap = cap
        self.seeks = 0

    def set(self, prop, value):
        if prop == cv2.CAP_PROP_POS_FRAMES:
            self.seeks += 1
        return self.cap.set(prop, value)

    def __getattr__(self, name):
        return getattr(self.cap, name)
