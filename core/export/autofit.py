"""The default shape-key map fitted to a model's training data, so that keys do not saturate.

Each key's driver range [lo, hi] comes from per-channel statistics of the data the model was
trained on (1st and 99th percentiles, widened by a margin), mapped to the key's clamp range.
The statistics are, in order of preference: those the model records (`training.channel_stats`),
those of its training utterances, or the distribution its tree leaves summarise (mean ± std of
every leaf, weighted by its count). `clipping` measures how often keys hit their clamp.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from ..errors import BadInput
from ..model import FeatureTrack, Utterance
from .shapekeys import ShapeKey, ShapeKeyMap

STAT_KEYS: tuple[str, ...] = ("min", "max", "mean", "std", "p01", "p99")
"""Per-channel statistics a model records of its training data (as core.models writes them)."""
MARGIN = 0.08
"""The fitted range is widened by this share of its span on each side (held-out data go further)."""
CLIP_LIMIT = 0.05
"""A key clipped in more than this share of frames gets a warning naming it."""
_Z = np.array([-2.326, -1.645, -1.282, -0.842, -0.524, -0.253, 0.0, 0.253, 0.524, 0.842, 1.282,
               1.645, 2.326])            # normal quantiles for the leaf mixture


def stats_of(values: np.ndarray, channels: Sequence[str]) -> dict[str, dict[str, float]]:
    """{channel: {min, max, mean, std, p01, p99}} of (N, C) samples (NaN skipped)."""
    v = np.asarray(values, dtype=np.float64).reshape(-1, len(channels))
    out: dict[str, dict[str, float]] = {}
    for c, ch in enumerate(channels):
        x = v[:, c][np.isfinite(v[:, c])]
        if len(x):
            p01, p99 = np.percentile(x, [1.0, 99.0])
            out[ch] = {"min": float(x.min()), "max": float(x.max()), "mean": float(x.mean()),
                       "std": float(x.std()), "p01": float(p01), "p99": float(p99)}
    return out


def track_stats(tracks: Sequence[FeatureTrack]) -> dict[str, dict[str, float]]:
    """Channel statistics of measured tracks (channels of the first track)."""
    if not tracks:
        return {}
    chans = tracks[0].channels
    rows = [t.values[:, [t.channels.index(c) for c in chans]] for t in tracks
            if all(c in t.channels for c in chans)]
    return stats_of(np.concatenate(rows), chans) if rows else {}


def _leaf_stats(model) -> dict[str, dict[str, float]]:
    """Statistics of the distribution the tree leaves summarise (mean ± std, count-weighted)."""
    out: dict[str, dict[str, float]] = {}
    for tree in getattr(model, "trees", ()):
        vals, wts = [], []
        for i in tree.leaves:
            nd = tree.nodes[i]
            std = nd.std if nd.std is not None else np.zeros_like(nd.mean)
            vals.append((nd.mean[None, :] + _Z[:, None] * std[None, :]).ravel())
            wts.append(np.full(vals[-1].shape, float(max(nd.count, 1))))
        if not vals:
            continue
        x, w = np.concatenate(vals), np.concatenate(wts)
        order = np.argsort(x)
        x, w = x[order], w[order]
        cdf = (np.cumsum(w) - 0.5 * w) / w.sum()
        mean = float(np.average(x, weights=w))
        out[tree.channel] = {"min": float(x[0]), "max": float(x[-1]), "mean": mean,
                             "std": float(np.sqrt(np.average((x - mean) ** 2, weights=w))),
                             "p01": float(np.interp(0.01, cdf, x)),
                             "p99": float(np.interp(0.99, cdf, x))}
    return out


def training_stats(model, utterances: Sequence[Utterance] | None = None
                   ) -> tuple[dict[str, dict[str, float]], str]:
    """(per-channel statistics of the model's training data, where they came from)."""
    training = getattr(model, "training", None) or {}
    rec = training.get("channel_stats") if isinstance(training, dict) else None
    if rec and all(isinstance(s, dict) and s.get("p01") is not None for s in rec.values()):
        return {c: {k: float(s[k]) for k in STAT_KEYS} for c, s in rec.items()}, "model record"
    if utterances:
        ids = set(training.get("utterances") or []) if isinstance(training, dict) else set()
        used = [u for u in utterances if u.features is not None and (not ids or u.recording.id in ids)]
        tracks = []
        for u in used:
            f = u.features
            if u.alignment is not None and u.alignment.phones:
                ph = u.alignment.phones
                keep = (f.times >= ph[0].start - 1e-9) & (f.times <= ph[-1].end + 1e-9)
                f = FeatureTrack(f.channels, f.times[keep], f.values[keep])
            tracks.append(f)
        stats = track_stats(tracks)
        if stats:
            return stats, f"{len(tracks)} training utterances"
    stats = _leaf_stats(model)
    if stats:
        return stats, "the model's tree leaves"
    raise BadInput("cannot tell the range of the model's training data",
                   hint="fit the map with --fit-from CORPUS_DIR, or give --map MAP.json")


def driver_range(key: ShapeKey, stats: dict[str, dict[str, float]], margin: float = MARGIN
                 ) -> tuple[float, float, float]:
    """(lo, hi, centre) of a key's driver Σ w·x from per-channel p01/p99 (interval arithmetic)."""
    lo = hi = centre = 0.0
    for ch, w in key.weights.items():
        if ch not in stats:
            raise BadInput(f"shape key {key.name!r} is driven by channel {ch!r}, which the "
                           f"model's training data lack", where=f"key {key.name}")
        a, b = w * stats[ch]["p01"], w * stats[ch]["p99"]
        lo, hi = lo + min(a, b), hi + max(a, b)
        centre += w * stats[ch]["mean"]
    span = hi - lo
    return lo - margin * span, hi + margin * span, centre


def fit_to_stats(skmap: ShapeKeyMap, stats: dict[str, dict[str, float]], source: str = "",
                 margin: float = MARGIN) -> ShapeKeyMap:
    """Every key's scale/offset so its driver's training range fills its clamp range.

    Overridden parameters are kept (as in fit_map): with the scale fixed only the offset moves
    (the range's centre → the clamp's middle); with both fixed nothing moves.
    """
    keys = []
    for key in skmap.keys:
        lo, hi, centre = driver_range(key, stats, margin)
        c0, c1 = key.clamp
        ov = set(key.override)
        if hi - lo <= 1e-12 * (1.0 + abs(lo) + abs(hi)):
            raise BadInput(f"cannot fit shape key {key.name!r}: its driver does not move in the "
                           f"training data", where=f"key {key.name}",
                           hint="set its scale and offset by hand (override)")
        scale = key.scale if "scale" in ov else (c1 - c0) / (hi - lo)
        offset = key.offset if "offset" in ov else (
            c0 - scale * lo if "scale" not in ov else 0.5 * (c0 + c1) - scale * 0.5 * (lo + hi))
        fit = {"lo": lo, "hi": hi, "mean": centre, "margin": margin, "from": source,
               "rest_value": float(np.clip(scale * centre + offset, c0, c1))}
        keys.append(replace(key, scale=float(scale), offset=float(offset), fit=fit))
    return replace(skmap, keys=tuple(keys), fitted_from=source or skmap.fitted_from,
                   fit_settings={"range": "p01..p99 of the training data per channel",
                                 "margin": margin})


def default_map_for(model, utterances: Sequence[Utterance] | None = None,
                    skmap: ShapeKeyMap | None = None) -> ShapeKeyMap:
    """The default map (or `skmap`) fitted to the model's training data."""
    stats, source = training_stats(model, utterances)
    return fit_to_stats(skmap or ShapeKeyMap.default(), stats,
                        f"{getattr(model, 'algorithm', 'model')} training data ({source})")


def clipping(track: FeatureTrack, skmap: ShapeKeyMap) -> dict[str, float]:
    """{key: share of the track's frames where the key's raw value lies outside its clamp}."""
    out = {}
    for key in skmap.keys:
        raw = key.scale * key.drive(track) + key.offset
        ok = np.isfinite(raw)
        n = int(ok.sum())
        lo, hi = key.clamp
        out[key.name] = float(((raw[ok] < lo - 1e-9) | (raw[ok] > hi + 1e-9)).sum() / n) if n else 0.0
    return out


def clipping_warnings(track: FeatureTrack, skmap: ShapeKeyMap, limit: float = CLIP_LIMIT
                      ) -> list[str]:
    """A warning per key clipped in more than `limit` of the frames, naming it."""
    return [f"shape key {name!r} is clipped in {share:.0%} of the frames (more than "
            f"{limit:.0%}): refit the map (--fit-from) or set its scale" for name, share
            in clipping(track, skmap).items() if share > limit]
