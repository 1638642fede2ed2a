"""Phone alignment: the pocketsphinx aligner, project batch runs, tier edits, TextGrid exchange, scoring.

Headless (no Qt): the alignment workspace and `visemelab align` both call this package.
`edit` is the module of pure tier edits (`from core.alignment import edit as ae`).
"""
from __future__ import annotations

from . import edit
from .aligner import (FRAME_S, MIN_AUDIO_S, SAMPLE_RATE, WIDE_BEAMS, AlignOptions, AlignReport,
                      align_audio, align_samples, check_audio_covers_video, load_audio_16k,
                      missing_words, read_audio, read_pronunciations, to_16k_int16,
                      transcript_tokens, transcript_words)
from .project import align_pending, align_project, align_recording, pending_recordings
from .score import BoundaryScore, boundary_errors, pair_phones
from .textgrids import (PHONE_TIER_NAMES, WORD_TIER_NAMES, export_textgrid, guess_tiers,
                        import_textgrid)

__all__ = ["edit", "FRAME_S", "MIN_AUDIO_S", "SAMPLE_RATE", "WIDE_BEAMS", "AlignOptions",
           "AlignReport", "align_audio", "align_samples", "check_audio_covers_video",
           "load_audio_16k", "missing_words", "read_audio", "read_pronunciations", "to_16k_int16",
           "transcript_tokens", "transcript_words", "align_pending", "align_project",
           "align_recording", "pending_recordings", "BoundaryScore", "boundary_errors",
           "pair_phones", "PHONE_TIER_NAMES", "WORD_TIER_NAMES", "export_textgrid", "guess_tiers",
           "import_textgrid"]
