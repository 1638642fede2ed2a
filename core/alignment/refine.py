"""Second pass over the aligner's boundaries: move each to the best local change point.

Pocketsphinx places boundaries on a 10 ms frame grid. This pass computes a log-mel spectrum
(25 ms window) every 1 ms and, for each boundary b, takes the `context` (40 ms) of audio either
side (inside the two phones) and the split t within ±`window` (15 ms) of b that best divides it into two
spectrally steady parts (least squared deviation of each part from its mean spectrum: a
two-segment change point), never closer than `min_gap` to a neighbouring boundary. Boundaries
after a stop or affricate keep the aligner's time: there the burst and the voicing onset compete
and the change point measured worse. Measured on vtl-speaker-a and the emuR hand labels alike
(benchmarks/eval_alignment.py): a spectral-flux peak picker and a 5 ms frame shift (200 frames/s) were tried
too and measured worse on one of the two, and so did class-specific landmark detectors (voicing
onset after a stop, high-band rise at a fricative onset, energy fall at a closure; see
docs/alignment.md): the two corpora put those boundaries at different landmarks. A 16 ms window
with a ±10 ms search helped vtl-speaker-a and lost fricative onsets on the real recordings.

The evidence the confidence reads (`Evidence`): the spectral change D(t) = RMS over bands of
log S(t + 10 ms) − log S(t − 10 ms) at the chosen time, the change point's fit, and where four
acoustic landmark detectors put the boundary within ±25 ms (the steepest low-band (voicing),
high-band (frication) and overall energy step, and the peak of D): when they scatter, the
boundary is ambiguous and more often off.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import SILENCE, Interval

HOP_S = 0.001            # analysis step
WIN_S = 0.025            # analysis window
N_BANDS = 24
CHANGE_HALF_S = 0.010    # D(t) compares the spectra 10 ms before and after t
STEP_HALF_S = 0.005      # band-energy steps compare 5 ms after and before t
LANDMARK_S = 0.025       # landmark detectors look ±25 ms around the boundary
AGREE_S = 0.020          # ... and the overall energy step ±20 ms for `agree`
LOW_BANDS = slice(0, 4)      # mel bands 0-3: below ~400 Hz (voicing)
HIGH_BANDS = slice(17, 24)   # mel bands 17-23: above ~3.5 kHz (frication)


@dataclass(frozen=True)
class RefineOptions:
    """Settings of the refinement pass (defaults measured on two corpora; see the module doc)."""

    enabled: bool = True
    window: float = 0.015     # search ±window around the aligner's boundary (s)
    context: float = 0.040    # audio either side that the two parts are fitted to (s)
    min_gap: float = 0.010    # keep every phone at least this long (s)


@dataclass
class Evidence:
    """What the signal says about one boundary (the start of one phone)."""

    peak: float = 0.0         # D at the chosen time / mean D of the recording
    local: float = 0.0        # D at the chosen time / max D within ±40 ms
    contrast: float = 0.0     # RMS log-mel difference of 25 ms either side
    moved: float = 0.0        # |refined − aligner| (s)
    gain: float = 0.0         # share of the spectral variance the split explains
    sharp: float = 0.0        # how much worse the split is 8 ms either side (share)
    energy_step: float = 0.0  # |overall log-energy step| at the chosen time
    agree: float = 0.0        # ms from the steepest overall energy step within ±20 ms
    spread: float = 0.0       # ms between the earliest and latest of the landmarks and the time
    spread_low_high: float = 0.0   # ms between the low-band and high-band landmarks
    low_step: float = 0.0     # steepest |low-band log-energy step| within ±25 ms
    high_step: float = 0.0    # steepest |high-band log-energy step| within ±25 ms
    off_low: float = 0.0      # ms from the low-band (voicing) landmark
    off_high: float = 0.0     # ms from the high-band (frication) landmark
    off_flux: float = 0.0     # ms from the peak of D within ±25 ms
    off_median: float = 0.0   # median ms from the four landmarks


def _mel_bank(sr: int, nfft: int) -> np.ndarray:
    mel = lambda f: 2595.0 * np.log10(1.0 + f / 700.0)        # noqa: E731
    imel = lambda m: 700.0 * (10.0 ** (m / 2595.0) - 1.0)     # noqa: E731
    pts = imel(np.linspace(mel(100.0), mel(min(7600.0, sr / 2 - 100)), N_BANDS + 2))
    bins = np.floor((nfft + 1) * pts / sr).astype(int)
    fb = np.zeros((N_BANDS, nfft // 2 + 1))
    for i in range(N_BANDS):
        a, b, c = bins[i], bins[i + 1], bins[i + 2]
        fb[i, a:b] = (np.arange(a, b) - a) / max(b - a, 1)
        fb[i, b:c] = (c - np.arange(b, c)) / max(c - b, 1)
    return fb


def log_mel(samples: np.ndarray, sr: int = 16000, win_s: float | None = None) -> np.ndarray:
    """(T, N_BANDS) log-mel energies every HOP_S, frame t centred on t × HOP_S, with a Hann
    window of `win_s` (default WIN_S)."""
    x = np.asarray(samples, dtype=np.float64) / 32768.0
    win, hop = int((win_s or WIN_S) * sr), max(int(HOP_S * sr), 1)
    nfft = 1 << (win - 1).bit_length()
    pad = np.pad(x, (win // 2, win // 2))
    n = max((len(pad) - win) // hop + 1, 0)
    if n == 0:
        return np.zeros((0, N_BANDS))
    frames = np.lib.stride_tricks.sliding_window_view(pad, win)[::hop][:n] * np.hanning(win)
    power = np.abs(np.fft.rfft(frames, nfft)) ** 2
    return np.log(power @ _mel_bank(sr, nfft).T + 1e-8)


def spectral_change(mel: np.ndarray) -> np.ndarray:
    """D(t): RMS over bands of the log-mel difference CHANGE_HALF_S after and before t."""
    d = int(round(CHANGE_HALF_S / HOP_S))
    out = np.zeros(len(mel))
    if len(mel) > 2 * d:
        out[d:-d] = np.sqrt(np.mean((mel[2 * d:] - mel[:-2 * d]) ** 2, axis=1))
    return out


def band_steps(mel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Low-band, high-band and overall log-energy steps (5 ms after − 5 ms before) per frame."""
    h = int(round(STEP_HALF_S / HOP_S))

    def step(sl):
        e = np.logaddexp.reduce(mel[:, sl], axis=1) if len(mel) else np.zeros(0)
        d = np.zeros(len(e))
        if len(e) > 2 * h:
            d[h:-h] = e[2 * h:] - e[:-2 * h]
        return d
    return step(LOW_BANDS), step(HIGH_BANDS), step(slice(None))


def _landmarks(ev: "Evidence", kk: int, steps, D: np.ndarray) -> None:
    """Fill the landmark fields of `ev` for a boundary at frame kk."""
    dl, dh, da = steps
    n = len(da)
    if not n:
        return
    kk = min(max(kk, 0), n - 1)
    ev.energy_step = float(abs(da[kk]))
    r = int(round(AGREE_S / HOP_S))
    lo, hi = max(kk - r, 0), min(kk + r + 1, n)
    ev.agree = float(abs(kk - (lo + int(np.argmax(np.abs(da[lo:hi])))))) * HOP_S * 1000
    r = int(round(LANDMARK_S / HOP_S))
    lo, hi = max(kk - r, 0), min(kk + r + 1, n)
    t_low, t_high, t_all = (lo + int(np.argmax(np.abs(d[lo:hi]))) for d in steps)
    t_flux = lo + int(np.argmax(D[lo:hi]))
    ts = np.array([t_low, t_high, t_all, t_flux])
    ms = HOP_S * 1000
    ev.spread = float(max(ts.max(), kk) - min(ts.min(), kk)) * ms
    ev.spread_low_high = float(abs(t_low - t_high)) * ms
    ev.low_step = float(np.max(np.abs(dl[lo:hi])))
    ev.high_step = float(np.max(np.abs(dh[lo:hi])))
    ev.off_low, ev.off_high = abs(t_low - kk) * ms, abs(t_high - kk) * ms
    ev.off_flux = abs(t_flux - kk) * ms
    ev.off_median = float(np.median(np.abs(ts - kk))) * ms


def _keeps_aligner_time(left: str, inventory) -> bool:
    try:
        return inventory.has(left, "stop") or inventory.has(left, "affricate")
    except Exception:   # an unknown label: refine it like any other
        return False


def refine_phones(phones: list[Interval], samples: np.ndarray, sr: int = 16000,
                  options: RefineOptions | None = None
                  ) -> tuple[list[Interval], list[Evidence], dict[float, float]]:
    """Refined copy of a contiguous phone tier, the evidence per phone start (index 0: none),
    and the map {old boundary time: new time} for the tiers that share those edges."""
    from ..phonetics.inventory import _default_inventory

    opt = options or RefineOptions()
    inv = _default_inventory()
    mel = log_mel(samples, sr)
    D = spectral_change(mel)
    steps = band_steps(mel)
    mean_d = float(np.mean(D)) + 1e-9
    out = [Interval(iv.start, iv.end, iv.label) for iv in phones]
    ev = [Evidence() for _ in out]
    moved: dict[float, float] = {}
    w, ctx, g = (int(round(v / HOP_S)) for v in (opt.window, opt.context, opt.min_gap))
    cs = np.vstack([np.zeros((1, mel.shape[1])), np.cumsum(mel, 0)]) if len(mel) else None
    cs2 = np.vstack([np.zeros((1, mel.shape[1])), np.cumsum(mel ** 2, 0)]) if len(mel) else None
    ends = [int(round(iv.end / HOP_S)) for iv in phones]
    for j in range(1, len(out)):
        b = out[j].start
        c = int(round(b / HOP_S))
        a, z = max(int(round(out[j - 1].start / HOP_S)), c - ctx, 0), min(ends[j], c + ctx, len(D))
        lo = max(c - w, int(round(out[j - 1].start / HOP_S)) + g, a + 8)
        hi = min(c + w, ends[j] - g, z - 8, len(D) - 1)
        k, gain, sharp = c, 0.0, 0.0
        if hi >= lo and cs is not None:
            refine = opt.enabled and not _keeps_aligner_time(out[j - 1].label, inv)
            k, gain, sharp = _change_point(cs, cs2, a, z, np.arange(lo, hi + 1),
                                           None if refine else c)
        kk = min(max(k, 0), len(D) - 1) if len(D) else 0
        seg = D[max(kk - 40, 0):kk + 41] if len(D) else np.zeros(1)
        left = mel[max(kk - 30, 0):max(kk - 5, 1)]
        right = mel[kk + 5:kk + 30]
        contrast = float(np.sqrt(np.mean((left.mean(0) - right.mean(0)) ** 2))) \
            if len(left) and len(right) else 0.0
        ev[j] = Evidence(peak=float(D[kk]) / mean_d if len(D) else 0.0,
                         local=float(D[kk] / (seg.max() + 1e-9)) if len(D) else 0.0,
                         contrast=contrast, moved=abs(k - c) * HOP_S, gain=gain, sharp=sharp)
        _landmarks(ev[j], kk, steps, D)
        if k != c:
            t_new = round(k * HOP_S, 6)
            moved[round(b, 6)] = t_new
            out[j - 1].end = out[j].start = t_new
    return out, ev, moved


def _change_point(cs: np.ndarray, cs2: np.ndarray, a: int, z: int, cand: np.ndarray,
                  fixed: int | None = None) -> tuple[int, float, float]:
    """The split t in `cand` of frames [a, z) that minimises the two parts' squared deviation
    from their mean spectra (cs, cs2: cumulative sums of the frames and their squares), or
    `fixed` when given; with the share of variance it explains and the curve's sharpness there."""
    def sse(lo, hi):
        n = (hi - lo)[:, None].astype(float)
        s = cs[hi] - cs[lo]
        return np.sum(cs2[hi] - cs2[lo] - s * s / n, axis=1)
    aa, zz = np.full(len(cand), a), np.full(len(cand), z)
    cost = sse(aa, cand) + sse(cand, zz)
    whole = float(sse(np.array([a]), np.array([z]))[0]) + 1e-9
    i = int(np.argmin(cost)) if fixed is None else int(np.argmin(np.abs(cand - fixed)))
    k = int(cand[i]) if fixed is None else int(fixed)
    near = cost[[max(i - 8, 0), min(i + 8, len(cost) - 1)]].mean()
    return k, float(1.0 - cost[i] / whole), float((near - cost[i]) / whole)


def move_edges(tier: list[Interval], moved: dict[float, float]) -> list[Interval]:
    """A copy of a tier (e.g. words) with every edge at an old boundary time moved to its new one."""
    def m(t: float) -> float:
        return moved.get(round(t, 6), t)
    out = [Interval(m(iv.start), m(iv.end), iv.label) for iv in tier]
    return [iv for iv in out if iv.end > iv.start or iv.label == SILENCE]
