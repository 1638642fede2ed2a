"""Tidy (long-format) CSV of an ensemble for R: one row per token, source and normalised instant."""
from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

from ..fileio import atomic_write_text
from .ensembles import Curves, Ensemble

COLUMNS = ("utterance", "token", "phone", "context", "source", "channel", "quantity",
           "time_norm", "time_s", "value")
"""Columns of the tidy CSV, in order; value is empty where there is no data (NA in R)."""


def _num(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.6g}"


def tidy_rows(ens: Ensemble, extra: list[Curves] | None = None):
    """Yield one tuple per (source, token, τ) in COLUMNS order (extra curves after the sources)."""
    for cur in list(ens.curves) + list(extra or []):
        for k, tok in enumerate(ens.tokens):
            for j, tau in enumerate(ens.tau):
                yield (tok.utterance, tok.key, tok.phone, tok.context, cur.source, ens.channel,
                       ens.quantity, f"{tau:.6g}", f"{ens.times[k, j]:.6f}",
                       _num(float(cur.values[k, j])))


def tidy_csv_text(ens: Ensemble, extra: list[Curves] | None = None) -> str:
    """The tidy CSV as text (header + rows)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    w.writerows(tidy_rows(ens, extra))
    return buf.getvalue()


def write_tidy_csv(ens: Ensemble, path: str | os.PathLike, extra: list[Curves] | None = None
                   ) -> Path:
    """Write the tidy CSV atomically (temp file, then rename)."""
    atomic_write_text(path, tidy_csv_text(ens, extra))
    return Path(path)
