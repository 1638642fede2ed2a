"""Model files that never run code when read: one loader for every family.

Two formats (docs/models.md):
- JSON: the thesis's trees (`visemelab.model`, core.trees.model_io) and the static viseme
  (`visemelab.static`);
- npz of plain arrays (`visemelab.arrays`): a `header` array holding UTF-8 JSON (schema,
  version, algorithm, params, channels, training, feature layout) plus numeric arrays, read
  with `allow_pickle=False` and checked before use (core.models.forest).
Anything else, or a file edited into nonsense, is a ModelError (exit 2).
"""
from __future__ import annotations

import io
import json
import math
import os
import zipfile
from pathlib import Path

import numpy as np

from ..errors import ModelError

ARRAYS_SCHEMA = "visemelab.arrays"
ARRAYS_VERSION = 1
STATIC_SCHEMA = "visemelab.static"
MAX_FILE_BYTES = 2 * 1024 ** 3
"""Largest model file read (a forest of 60 trees on vtl-speaker-a is a few MB)."""


def plain(obj):
    """JSON-safe copy: numpy scalars/arrays to Python, NaN/inf refused (ValueError)."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError("a non-finite number in model metadata")
    return obj


def arrays_bytes(header: dict, arrays: dict[str, np.ndarray]) -> bytes:
    """The npz content of header + arrays; same model → same bytes (fixed order and dates)."""
    head = dict(header, schema=ARRAYS_SCHEMA, version=ARRAYS_VERSION)
    text = json.dumps(plain(head), sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    items = {"header": np.frombuffer(text.encode("utf-8"), dtype=np.uint8)}
    items.update({k: np.ascontiguousarray(v) for k, v in arrays.items()})
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(items):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, items[name], allow_pickle=False)
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buf.getvalue())
    return out.getvalue()


def save_arrays(path: str | os.PathLike, header: dict, arrays: dict[str, np.ndarray]) -> None:
    """Write header + arrays as an npz, atomically."""
    from ..fileio import atomic_path
    data = arrays_bytes(header, arrays)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def read_arrays(raw: bytes, file: str | None) -> tuple[dict, dict[str, np.ndarray]]:
    """(header, arrays) of an npz model; ModelError if it is not one or holds objects."""
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except ValueError as exc:                # object arrays need pickle: refused
        raise ModelError(f"not a VisemeLab model: the archive holds objects ({exc})", file=file,
                         hint="model files hold plain numbers only") from exc
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ModelError(f"not a VisemeLab model: unreadable archive ({exc})", file=file) from exc
    head = arrays.pop("header", None)
    if head is None or head.dtype != np.uint8 or head.ndim != 1:
        raise ModelError("not a VisemeLab model: the archive has no header", file=file)
    try:
        header = json.loads(head.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelError(f"the model header is not JSON ({exc})", file=file) from exc
    if not isinstance(header, dict) or header.get("schema") != ARRAYS_SCHEMA:
        raise ModelError(f"not a VisemeLab model: schema is "
                         f"{json.dumps(header.get('schema') if isinstance(header, dict) else None)}"
                         f", expected \"{ARRAYS_SCHEMA}\"", file=file, where="header.schema")
    v = header.get("version")
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise ModelError(f"invalid model version {v!r}", file=file, where="header.version")
    if v > ARRAYS_VERSION:
        raise ModelError(f"model version {v} is newer than this VisemeLab reads "
                         f"({ARRAYS_VERSION})", file=file, where="header.version",
                         hint="update VisemeLab")
    for k, a in arrays.items():
        if a.dtype.kind not in "iuf" or a.dtype.hasobject:
            raise ModelError(f"array {k!r} is not numeric ({a.dtype})", file=file)
    return header, arrays


def read_raw(path: str | os.PathLike) -> bytes:
    """The bytes of a model file; ModelError if missing, a folder, unreadable or huge."""
    p = Path(path)
    if not p.exists():
        raise ModelError("model file not found", file=str(p),
                         hint="train one with `visemelab train ... -o MODEL`")
    if p.is_dir():
        raise ModelError("is a folder, not a model file", file=str(p))
    try:
        if p.stat().st_size > MAX_FILE_BYTES:
            raise ModelError("the file is too large to be a model", file=str(p))
        return p.read_bytes()
    except OSError as exc:
        raise ModelError(f"cannot read model file: {exc.strerror or exc}", file=str(p)) from exc


def is_npz(raw: bytes) -> bool:
    return raw[:4] == b"PK\x03\x04"


class Fields:
    """Checked access to header fields: ModelError naming the file and the field."""

    def __init__(self, data: dict, file: str | None, where: str = "header") -> None:
        self.data, self.file, self.where = data, file, where

    def fail(self, key: str, msg: str):
        raise ModelError(msg, file=self.file, where=f"{self.where}.{key}")

    def get(self, key: str, kind: type | tuple, default=None, required: bool = True):
        if key not in self.data:
            if required:
                self.fail(key, f"missing field '{key}'")
            return default
        v = self.data[key]
        if isinstance(v, bool) and kind is not bool:
            self.fail(key, f"expected {getattr(kind, '__name__', kind)}, got {v!r}")
        if not isinstance(v, kind):
            self.fail(key, f"expected {getattr(kind, '__name__', kind)}, got {json.dumps(v)[:40]}")
        return v

    def strings(self, key: str) -> tuple[str, ...]:
        v = self.get(key, list)
        if not all(isinstance(x, str) for x in v):
            self.fail(key, "expected a list of names")
        return tuple(v)

    def sub(self, key: str) -> "Fields":
        return Fields(self.get(key, dict), self.file, f"{self.where}.{key}")
