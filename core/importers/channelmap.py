"""Channel maps: JSON tables (resources/channel_maps/) from an EMA file's raw columns to named channels."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import BadInput
from ..model import FeatureTrack
from core.resources import resource_path

MAP_DIR = resource_path("channel_maps")


@dataclass
class ChannelMap:
    """How raw columns become named channels (`from` × `scale`, or `minus` of two channels)."""

    format: str
    units: str
    channels: dict[str, dict[str, Any]]
    columns: tuple[str, ...] = ()
    labels: dict[str, Any] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.channels)

    def label_candidates(self, label: str) -> list[str] | None:
        """X-SAMPA candidates for a corpus label from the map's table (None if not listed)."""
        v = self.labels.get(label)
        if v is None:
            return None
        return [v] if isinstance(v, str) else list(v)

    def apply(self, raw: Mapping[str, np.ndarray], times: np.ndarray, file: str | None = None
              ) -> FeatureTrack:
        """Named channels from raw columns (NaN stays NaN); BadInput names a column the file lacks."""
        out: dict[str, np.ndarray] = {}
        for name, spec in self.channels.items():
            if "from" in spec:
                col = spec["from"]
                if col not in raw:
                    raise BadInput(f"channel map {self.format!r} needs raw column {col!r} for "
                                   f"channel {name!r}, which the file lacks", file=file,
                                   hint=f"the file has {sorted(raw)[:30]}")
                out[name] = np.asarray(raw[col], dtype=np.float64) * float(spec.get("scale", 1.0))
            elif "minus" in spec:
                a, b = spec["minus"]
                if a not in out or b not in out:
                    raise BadInput(f"channel {name!r}: 'minus' needs channels {a!r} and {b!r} "
                                   "defined before it", file=f"channel map {self.format}")
                out[name] = out[a] - out[b]
            else:
                raise BadInput(f"channel {name!r} has neither 'from' nor 'minus'",
                               file=f"channel map {self.format}")
        values = np.stack(list(out.values()), axis=1) if out else np.zeros((len(times), 0))
        return FeatureTrack(tuple(out), np.asarray(times, dtype=np.float64), values)


def load_channel_map(spec: "str | Path | Mapping | ChannelMap | None", default: str) -> ChannelMap:
    """A ChannelMap from a map object, a dict, a JSON path, or a name in resources/channel_maps."""
    if isinstance(spec, ChannelMap):
        return spec
    if spec is None:
        spec = default
    if isinstance(spec, Mapping):
        data = dict(spec)
        src = "channel map"
    else:
        p = Path(spec)
        if not p.suffix and not p.exists():
            p = MAP_DIR / f"{spec}.json"
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise BadInput("channel map not found", file=p) from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise BadInput(f"channel map is not valid JSON: {exc}", file=p) from None
        src = str(p)
    chans = data.get("channels")
    if not isinstance(chans, dict) or not chans:
        raise BadInput("channel map has no 'channels' table", file=src)
    return ChannelMap(format=str(data.get("format", default)), units=str(data.get("units", "")),
                      channels={str(k): dict(v) for k, v in chans.items()},
                      columns=tuple(data.get("columns", ())), labels=dict(data.get("labels", {})),
                      raw=data)
