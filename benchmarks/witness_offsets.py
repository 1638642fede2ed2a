"""Where the video's lip closure onset and release sit relative to reference /p b m/ boundaries,
without the aligner: (reference boundary − video time), on vtl-speaker-a (markers.csv, 25 fps)
and on the EMA sets of ../shared/realdata (lip aperture UL_y − LL_y of MOCHA fsew0_001, the two
Haskins IEEE sentences and XRMB jw11_tp005, at their own rate and resampled to 25 fps).
Then, on the EMA sets at 25 fps, each /p b m/ start (after a non-labial) is moved 80 ms either
way and the witness's suggestion applied: how far from the label it ends up.

Usage: python benchmarks/witness_offsets.py
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.alignment import edit as ae  # noqa: E402
from core.alignment import witness as W  # noqa: E402
from core.model import SILENCE, MarkerTrack  # noqa: E402
from core.textgrid_io import read_alignment  # noqa: E402
from core.tracking.csvio import read_track_csv  # noqa: E402

SHARED = Path(os.environ.get("VISEMELAB_SHARED", Path(__file__).resolve().parents[2] / "shared"))


def vtl():
    folder = SHARED / "corpus" / "vtl-speaker-a"
    if not (folder / "corpus.json").is_file():
        return
    meta = json.loads((folder / "corpus.json").read_text(encoding="utf-8"))
    for u in meta["utterances"]:
        t, a = W.mouth_opening(read_track_csv(folder / f"{u['id']}.markers.csv", 25.0))
        yield t, a, read_alignment(folder / f"{u['id']}.TextGrid")


def ema():
    from core.importers.haskins import read_haskins
    from core.importers.mocha import read_mocha
    from core.importers.xrmb import read_xrmb
    rd = SHARED / "realdata"
    reads = []
    if (rd / "mocha_timit_fsew0_001" / "fsew0_001.ema").is_file():
        reads.append(read_mocha(rd / "mocha_timit_fsew0_001" / "fsew0_001.ema"))
    reads += [read_haskins(p) for p in sorted((rd / "haskins_ieee_examples").glob("*.mat"))]
    if (rd / "xrmb_jw11_tp005" / "jw11_tp005.txy").is_file():
        reads.append(read_xrmb(rd / "xrmb_jw11_tp005" / "jw11_tp005.txy"))
    for r in reads:
        u = r.utterance
        t = np.asarray(u.features.times, float)
        a = u.features.channel("LA").astype(float)
        ok = np.isfinite(a)
        yield t, np.interp(np.arange(len(a)), np.flatnonzero(ok), a[ok]), u.alignment


def resample(t, a, fps):
    tt = np.arange(t[0], t[-1], 1.0 / fps)
    return tt, np.interp(tt, t, a)


def offsets(t, a, al, tol=1.0 / 25):
    """(label, reference − video) of each bilabial start and end the video witnesses."""
    ev = W.closures(t, a)
    out = {"start": [], "end": []}
    ph = al.phones
    for i, p in enumerate(ph):
        if p.label not in W.BILABIALS:
            continue
        spans = [(t[0] if on is None else on, t[-1] if off is None else off, on, off)
                 for on, off in ev]
        near = [e for e in spans if e[1] >= p.start - 2 * tol and e[0] <= p.end + 2 * tol]
        if not near:
            continue
        c0, c1, on, off = max(near, key=lambda e: min(e[1], p.end) - max(e[0], p.start))
        prev = ph[i - 1].label if i > 0 else SILENCE
        nxt = ph[i + 1].label if i + 1 < len(ph) else SILENCE
        if (on is not None and prev not in W._SHARES_CLOSURE
                and not W._shared(ph, range(i), c0, c1, tol)):
            out["start"].append((p.label, p.start - on))
        if (off is not None and nxt not in W._SHARES_CLOSURE
                and not W._shared(ph, range(i + 1, len(ph)), c0, c1, tol)):
            out["end"].append((p.label, p.end - off))
    return out


def report(name, rows):
    for edge in ("start", "end"):
        for grp, labs in (("all", "pbm"), ("p b", "pb"), ("m", "m")):
            v = np.array([d for lab, d in rows[edge] if lab in labs]) * 1000
            if len(v):
                print(f"{name:22s} {edge:5s} {grp:3s} n {len(v):3d}  median {np.median(v):+6.1f} ms"
                      f"  IQR [{np.percentile(v, 25):+6.1f}, {np.percentile(v, 75):+6.1f}]"
                      f"  within 20 ms {np.mean(np.abs(v) <= 20):.2f}")


def _track(t, a):
    f = len(t)
    xy = np.zeros((f, 4, 2))
    xy[:, 1, 1] = a
    xy[:, 3, 0] = 50.0
    return MarkerTrack(("top", "bottom", "left", "right"), t, xy, np.zeros((f, 4), np.int8),
                       np.ones((f, 4), np.float32))


def perturbed(fps=25.0):
    before, after = [], []
    for t, a, al in ema():
        tr = _track(*resample(t, a, fps))
        for i, p in enumerate(al.phones):
            if (p.label not in W.BILABIALS or i == 0
                    or al.phones[i - 1].label in W.LABIAL_CLOSERS | {SILENCE}):
                continue
            for d in (-0.08, 0.08):
                nb = min(max(p.start + d, al.phones[i - 1].start + 0.01), p.end - 0.01)
                pert, _ = ae.move_linked(ae.copy_alignment(al), "phones", p.start, nb)
                snapped = W.snap_to_video(pert, W.witness_flags(pert, tr, fps))
                before.append(abs(nb - p.start) * 1000)
                after.append(abs(snapped.phones[i].start - p.start) * 1000)
    if before:
        b, a = np.array(before), np.array(after)
        print(f"EMA 25 fps, starts moved 80 ms (n {len(b)}): median {np.median(b):.0f} → "
              f"{np.median(a):.0f} ms after the suggestion, within 20 ms {np.mean(a <= 20):.2f}")


def main() -> int:
    acc = {"start": [], "end": []}
    for t, a, al in vtl():
        for k, v in offsets(t, a, al).items():
            acc[k] += v
    report("vtl (25 fps markers)", acc)
    for rate in (None, 25.0):
        acc = {"start": [], "end": []}
        for t, a, al in ema():
            if rate:
                t, a = resample(t, a, rate)
            for k, v in offsets(t, a, al).items():
                acc[k] += v
        report(f"EMA ({'own rate' if not rate else '25 fps'})", acc)
    perturbed()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
