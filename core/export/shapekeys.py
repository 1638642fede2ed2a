"""Feature channels → Blender shape-key values (METHOD §7, thesis table 5.1), with automatic fitting.

Each shape key is driven by a weighted sum of channels, `d = Σ w_c · x_c`, and its value is
`clip(scale · d + offset, clamp)`. The signs of the weights give the key's direction: the key
opens as `d` grows. Channels are in image pixels relative to the nose with **y pointing down**,
so a jaw that opens moves the chin down and makes `chin_y` grow (weight +1), while an upper lip
that rises makes `top_y` shrink (weight −1).

Fitting (`fit_map`) sets scale and offset so that the rest pose (the median of `d` over the
silences, or a low percentile when no silences are known) maps to 0 and a high percentile of `d`
(98th by default) maps to 1. A parameter the user marked as overridden is never changed by a fit.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import BadInput
from ..fileio import atomic_write_text
from ..jobs import Job
from ..jsoncheck import JsonCheck
from ..jsonvalues import plain as _plain
from ..model import CHANNELS, FeatureTrack, Interval, SILENCE, Utterance
from core.resources import resource_path

SCHEMA = "visemelab.shapekeys"
VERSION = 1
DEFAULT_MAP = resource_path("shapekeys", "default.json")
PARAMS = ("scale", "offset")
KEY_FIELDS = {"name", "weights", "scale", "offset", "clamp", "override", "doc", "fit"}
TOP_FIELDS = {"schema", "version", "description", "fitted_from", "fit_settings", "keys"}
_BAD_NAME = re.compile(r'[,"\x00-\x1f\x7f]')
DEFAULT_HIGH = 98.0
DEFAULT_REST_PERCENTILE = 5.0
MIN_REST_FRAMES = 5


@dataclass
class ShapeKey:
    """One shape key: its driving channel mix, linear scale and offset, and clamp range."""

    name: str
    weights: dict[str, float]
    scale: float = 1.0
    offset: float = 0.0
    clamp: tuple[float, float] = (0.0, 1.0)
    override: tuple[str, ...] = ()        # of PARAMS: set by the user, left alone by fitting
    doc: str = ""                          # direction convention, in words
    fit: dict | None = None                # what the last fit measured (rest, high, ...)

    def drive(self, track: FeatureTrack) -> np.ndarray:
        """(T,) the driving combination Σ w·x of the track's channels (NaN where any is NaN)."""
        d = np.zeros(len(track.times))
        for ch, w in self.weights.items():
            d = d + w * np.asarray(track.channel(ch), dtype=np.float64)
        return d

    def value(self, track: FeatureTrack) -> np.ndarray:
        """(T,) the key's values: clip(scale·d + offset) to the clamp range; NaN stays NaN."""
        return np.clip(self.scale * self.drive(track) + self.offset, *self.clamp)

    def to_dict(self) -> dict:
        out = {"name": self.name, "doc": self.doc,
               "weights": {c: float(w) for c, w in self.weights.items()},
               "scale": float(self.scale), "offset": float(self.offset),
               "clamp": [float(self.clamp[0]), float(self.clamp[1])],
               "override": list(self.override)}
        if self.fit is not None:
            out["fit"] = _plain(self.fit)
        return out


@dataclass
class KeyFit:
    """What fitting measured for one key and what it set."""

    name: str
    rest: float
    high: float
    rest_from: str                         # "silence median (N frames)" or "5th percentile"
    n_frames: int
    scale: float
    offset: float
    fitted: tuple[str, ...]                # the parameters the fit set (not overridden ones)


@dataclass
class ShapeKeyMap:
    """The seven (or any number of) shape keys and their channel mixes, loaded from JSON."""

    keys: tuple[ShapeKey, ...]
    description: str = ""
    fitted_from: str | None = None
    fit_settings: dict = field(default_factory=dict)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(k.name for k in self.keys)

    @property
    def channels(self) -> tuple[str, ...]:
        """Every channel some key reads, in first-use order."""
        seen: dict[str, None] = {}
        for k in self.keys:
            for c in k.weights:
                seen.setdefault(c, None)
        return tuple(seen)

    def key(self, name: str) -> ShapeKey:
        for k in self.keys:
            if k.name == name:
                return k
        raise BadInput(f"no shape key {name!r} in the map", hint=f"keys: {', '.join(self.names)}")

    # ---- use ----------------------------------------------------------------------------------

    def check_channels(self, available: Sequence[str], file: str | None = None,
                       what: str = "the feature track") -> None:
        """BadInput naming the key and channel when a key reads a channel `available` lacks."""
        have = set(available)
        for k in self.keys:
            for c in k.weights:
                if c not in have:
                    raise BadInput(f"shape key {k.name!r} is driven by channel {c!r}, which "
                                   f"{what} lacks", file=file, where=f"key {k.name}",
                                   hint=f"channels available: {', '.join(available) or '(none)'}")

    def apply(self, track: FeatureTrack) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(times, {key name: values in the clamp range}) for a feature track; NaN = no data."""
        self.check_channels(track.channels)
        return (np.asarray(track.times, dtype=np.float64).copy(),
                {k.name: k.value(track) for k in self.keys})

    def with_override(self, name: str, scale: float | None = None,
                      offset: float | None = None) -> "ShapeKeyMap":
        """A copy where key `name` has the given scale and/or offset, marked as user overrides."""
        key = self.key(name)
        ov = list(key.override)
        new = {}
        for p, v in (("scale", scale), ("offset", offset)):
            if v is None:
                continue
            v = float(v)
            if not math.isfinite(v):
                raise BadInput(f"{p} of shape key {name!r} must be a finite number, got {v!r}")
            new[p] = v
            if p not in ov:
                ov.append(p)
        key2 = replace(key, override=tuple(p for p in PARAMS if p in ov), **new)
        return replace(self, keys=tuple(key2 if k.name == name else k for k in self.keys))

    def without_overrides(self) -> "ShapeKeyMap":
        """A copy with every override mark removed (the next fit sets every parameter)."""
        return replace(self, keys=tuple(replace(k, override=()) for k in self.keys))

    # ---- JSON ---------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        return {"schema": SCHEMA, "version": VERSION, "description": self.description,
                "fitted_from": self.fitted_from, "fit_settings": _plain(self.fit_settings),
                "keys": [k.to_dict() for k in self.keys]}

    def to_json(self) -> str:
        """Readable JSON: one line per field of each key."""
        def dump(v) -> str:
            return json.dumps(v, ensure_ascii=False, allow_nan=False)
        d = self.to_dict()
        head = [f"  {dump(k)}: {dump(v)}" for k, v in d.items() if k != "keys"]
        keys = ["    {\n" + ",\n".join(f"      {dump(f)}: {dump(v)}" for f, v in k.items())
                + "\n    }" for k in d["keys"]]
        return ("{\n" + ",\n".join(head) + ',\n  "keys": [\n' + ",\n".join(keys)
                + "\n  ]\n}\n")

    def save(self, path: str | Path) -> None:
        """Write the map as JSON, atomically."""
        atomic_write_text(path, self.to_json())

    @classmethod
    def from_dict(cls, data, file: str | None = None,
                  known_channels: Sequence[str] | None = CHANNELS) -> "ShapeKeyMap":
        """Validate a parsed map; `known_channels=None` accepts any channel name (EMA corpora)."""
        if not isinstance(data, dict):
            raise BadInput("a shape-key map must be a JSON object", file=file)
        if data.get("schema", SCHEMA) != SCHEMA:
            raise BadInput(f"not a shape-key map (schema {data.get('schema')!r})", file=file,
                           hint=f"expected schema {SCHEMA!r}")
        ver = data.get("version", VERSION)
        if not isinstance(ver, int) or ver > VERSION:
            raise BadInput(f"shape-key map version {ver!r} is newer than this VisemeLab "
                           f"understands ({VERSION})", file=file)
        extra = sorted(set(data) - TOP_FIELDS)
        if extra:
            raise BadInput(f"unknown field(s) {', '.join(extra)}", file=file, where="top level",
                           hint=f"allowed: {', '.join(sorted(TOP_FIELDS))}")
        raw = data.get("keys")
        if not isinstance(raw, list) or not raw:
            raise BadInput("'keys' must be a non-empty list of shape keys", file=file)
        keys = [_key_from_dict(k, i, file, known_channels) for i, k in enumerate(raw)]
        names = [k.name for k in keys]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise BadInput(f"duplicate shape key name(s) {', '.join(dup)}", file=file)
        fs = data.get("fit_settings") or {}
        if not isinstance(fs, dict):
            raise BadInput("'fit_settings' must be an object", file=file)
        ff = data.get("fitted_from")
        return cls(tuple(keys), str(data.get("description", "")),
                   None if ff is None else str(ff), dict(fs))

    @classmethod
    def from_json(cls, text: str, file: str | None = None,
                  known_channels: Sequence[str] | None = CHANNELS) -> "ShapeKeyMap":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise BadInput(f"not valid JSON: {exc.msg}", file=file,
                           where=f"line {exc.lineno}, column {exc.colno}") from None
        return cls.from_dict(data, file, known_channels)

    @classmethod
    def load(cls, path: str | Path,
             known_channels: Sequence[str] | None = CHANNELS) -> "ShapeKeyMap":
        """Read and validate a map file; BadInput naming the file and the offending key."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8-sig")
        except FileNotFoundError:
            raise BadInput("shape-key map not found", file=p) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise BadInput(f"cannot read shape-key map: {exc}", file=p) from None
        return cls.from_json(text, str(p), known_channels)

    @classmethod
    def default(cls) -> "ShapeKeyMap":
        """The shipped map of the seven shape keys of thesis table 5.1."""
        return cls.load(DEFAULT_MAP)


def _key_from_dict(d, i: int, file, known_channels) -> ShapeKey:
    where = f"keys[{i}]"
    if not isinstance(d, dict):
        raise BadInput("a shape key must be a JSON object", file=file, where=where)
    name = d.get("name")
    if not isinstance(name, str) or not name.strip():
        raise BadInput("shape key has no name", file=file, where=where)
    where = f"key {name!r}"
    if not _is_text(name):
        raise BadInput("shape key name is not valid Unicode text (it holds a lone surrogate, "
                       "e.g. from a \\udcXX escape)", file=file, where=where,
                       hint="use plain letters, digits and underscores")
    if len(name.encode("utf-8")) > 63 or _BAD_NAME.search(name):
        raise BadInput("shape key name must be at most 63 bytes, without commas, double quotes "
                       "or control characters", file=file, where=where)
    extra = sorted(set(d) - KEY_FIELDS)
    if extra:
        raise BadInput(f"unknown field(s) {', '.join(extra)}", file=file, where=where,
                       hint=f"allowed: {', '.join(sorted(KEY_FIELDS))}")
    weights = d.get("weights")
    if not isinstance(weights, dict) or not weights:
        raise BadInput("'weights' must map channel names to numbers", file=file, where=where,
                       hint='e.g. "weights": {"chin_y": 1.0}')
    w: dict[str, float] = {}
    for ch, v in weights.items():
        if known_channels is not None and ch not in known_channels:
            raise BadInput(f"unknown channel {ch!r}", file=file, where=f"{where}, weights",
                           hint=f"known channels: {', '.join(known_channels)}")
        w[str(ch)] = _number(v, f"{where}, weights.{ch}", file)
    if all(v == 0 for v in w.values()):
        raise BadInput("all weights are zero", file=file, where=where)
    scale = _number(d.get("scale", 1.0), f"{where}, scale", file)
    offset = _number(d.get("offset", 0.0), f"{where}, offset", file)
    clamp = d.get("clamp", [0.0, 1.0])
    if not (isinstance(clamp, list) and len(clamp) == 2):
        raise BadInput("'clamp' must be [low, high]", file=file, where=where)
    lo, hi = (_number(c, f"{where}, clamp", file) for c in clamp)
    if not 0.0 <= lo < hi <= 1.0:
        raise BadInput(f"clamp range [{lo:g}, {hi:g}] must satisfy 0 <= low < high <= 1",
                       file=file, where=where)
    ov = d.get("override", [])
    if not isinstance(ov, list) or any(p not in PARAMS for p in ov):
        raise BadInput(f"'override' must be a list of {', '.join(PARAMS)}", file=file, where=where)
    fit = d.get("fit")
    if fit is not None and not isinstance(fit, dict):
        raise BadInput("'fit' must be an object", file=file, where=where)
    return ShapeKey(name, w, scale, offset, (lo, hi), tuple(p for p in PARAMS if p in ov),
                    str(d.get("doc", "")), fit)


def _is_text(s: str) -> bool:
    """Whether `s` encodes as UTF-8 (no lone surrogates)."""
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _number(v, where: str, file) -> float:
    return JsonCheck(file).number(v, where)


# ---- fitting --------------------------------------------------------------------------------

def silence_mask(times: np.ndarray, silences: Sequence[Interval]) -> np.ndarray:
    """(T,) True for the instants inside any of the given intervals."""
    t = np.asarray(times, dtype=np.float64)
    m = np.zeros(len(t), dtype=bool)
    for s in silences:
        m |= (t >= s.start) & (t <= s.end)
    return m


def fit_map(skmap: ShapeKeyMap, tracks: Sequence[FeatureTrack],
            silences: Sequence[Sequence[Interval]] | None = None, high: float = DEFAULT_HIGH,
            rest_percentile: float = DEFAULT_REST_PERCENTILE, source: str | None = None,
            job: Job | None = None) -> tuple[ShapeKeyMap, list[KeyFit]]:
    """Fit every key's scale/offset: rest pose → 0, the `high` percentile of d → 1.

    The rest is the median of d over the silence frames when `silences` (one interval list per
    track) hold at least MIN_REST_FRAMES measured frames, else the `rest_percentile` of d.
    Overridden parameters are kept: with the scale fixed only the offset moves (rest → 0); with
    the offset fixed the scale makes the high percentile reach 1; with both fixed nothing moves.
    """
    if not tracks:
        raise BadInput("no feature tracks to fit the shape-key map to",
                       hint="give a corpus folder or project with measured features")
    if not (0.0 < float(high) <= 100.0 and 0.0 <= float(rest_percentile) < float(high)):
        raise BadInput(f"percentiles must satisfy 0 <= rest ({rest_percentile}) < high ({high}) "
                       f"<= 100")
    if silences is not None and len(silences) != len(tracks):
        raise BadInput(f"{len(silences)} silence lists for {len(tracks)} tracks")
    for k, tr in enumerate(tracks):
        skmap.check_channels(tr.channels, what=f"feature track {k + 1}")
    masks = [silence_mask(tr.times, silences[i]) if silences is not None
             else np.zeros(len(tr.times), dtype=bool) for i, tr in enumerate(tracks)]
    keys, fits = [], []
    for n, key in enumerate(skmap.keys):
        if job is not None:
            job.step(n, len(skmap.keys), f"fitting {key.name}")
        drives = [key.drive(tr) for tr in tracks]
        d = np.concatenate(drives)
        rest_d = np.concatenate([dv[m] for dv, m in zip(drives, masks)])
        ok = np.isfinite(d)
        if not ok.any():
            raise BadInput(f"cannot fit shape key {key.name!r}: its channels have no measured "
                           f"frames", where=f"key {key.name}")
        d = d[ok]
        rest_d = rest_d[np.isfinite(rest_d)]
        if len(rest_d) >= MIN_REST_FRAMES:
            rest, rest_from = float(np.median(rest_d)), f"silence median ({len(rest_d)} frames)"
        else:
            rest = float(np.percentile(d, rest_percentile))
            rest_from = f"{rest_percentile:g}th percentile"
        hi = float(np.percentile(d, high))
        key2, fitted = _fit_one(key, rest, hi, high)
        key2.fit = {"rest": rest, "high": hi, "high_percentile": float(high),
                    "rest_from": rest_from, "n_frames": int(len(d))}
        keys.append(key2)
        fits.append(KeyFit(key.name, rest, hi, rest_from, int(len(d)), key2.scale, key2.offset,
                           fitted))
    if job is not None:
        job.step(len(skmap.keys), len(skmap.keys), "fitted")
    settings = {"high_percentile": float(high), "rest": "silence median, else "
                f"{rest_percentile:g}th percentile", "n_tracks": len(tracks)}
    return replace(skmap, keys=tuple(keys), fitted_from=source or skmap.fitted_from,
                   fit_settings=settings), fits


def _fit_one(key: ShapeKey, rest: float, hi: float, high: float) -> tuple[ShapeKey, tuple]:
    span = hi - rest
    tiny = 1e-9 * (1.0 + abs(rest) + abs(hi))
    ov = set(key.override)
    hint = "set its scale and offset by hand (override) or check the channel mix"
    if "scale" in ov and "offset" in ov:
        return replace(key), ()
    if "scale" in ov:
        return replace(key, offset=-key.scale * rest), ("offset",)
    if "offset" in ov:
        if abs(hi) <= tiny:
            raise BadInput(f"cannot fit the scale of shape key {key.name!r} with its offset fixed: "
                           f"the {high:g}th percentile of its driver is 0", where=f"key {key.name}",
                           hint=hint)
        return replace(key, scale=(1.0 - key.offset) / hi), ("scale",)
    if span <= tiny:
        raise BadInput(f"cannot fit shape key {key.name!r}: its driver does not move in the key's "
                       f"direction (rest {rest:.4g}, {high:g}th percentile {hi:.4g})",
                       where=f"key {key.name}", hint=hint)
    scale = 1.0 / span
    return replace(key, scale=scale, offset=-rest * scale), ("scale", "offset")


def fit_from_utterances(skmap: ShapeKeyMap, utterances: Sequence[Utterance],
                        high: float = DEFAULT_HIGH,
                        rest_percentile: float = DEFAULT_REST_PERCENTILE,
                        source: str | None = None,
                        job: Job | None = None) -> tuple[ShapeKeyMap, list[KeyFit]]:
    """fit_map over the measured features of utterances, with rest from their `sil` phones."""
    used = [u for u in utterances if u.features is not None and len(u.features.times)]
    if not used:
        raise BadInput("none of the utterances has measured features to fit the map to",
                       file=source)
    tracks = [u.features for u in used]
    sils = [[p for p in u.alignment.phones if p.label == SILENCE] if u.alignment else []
            for u in used]
    return fit_map(skmap, tracks, sils, high, rest_percentile, source, job)
