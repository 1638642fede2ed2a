"""Writers of a shape-key animation: per-frame CSV, keyframe JSON, and a self-contained Blender script.

All three carry the same rounded numbers (Animation rounds once), so they agree exactly. Every
file is written atomically: Ctrl-C or an error leaves the target untouched.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import BadInput
from ..fileio import atomic_write_text
from .animation import DECIMALS, Animation

FORMATS = {".csv": "csv", ".json": "json", ".py": "blender"}


def csv_text(anim: Animation) -> str:
    """`frame,time,<key names>`, one row per frame; an empty cell = no data at that frame."""
    for name in anim.names:
        try:
            name.encode("utf-8")
        except UnicodeEncodeError:
            raise BadInput(f"shape key name {name!r} is not valid Unicode text: it cannot be a "
                           f"CSV column", hint="rename the key in the map") from None
    lines = [",".join(("frame", "time") + anim.names)]
    for f, t, row in zip(anim.frames, anim.times, anim.values):
        cells = ["" if not np.isfinite(v) else f"{v:.{DECIMALS}f}" for v in row]
        lines.append(f"{int(f)},{t:.{DECIMALS}f}," + ",".join(cells))
    return "\n".join(lines) + "\n"


def write_csv(anim: Animation, path: str | Path) -> None:
    """The per-frame CSV of shape-key values."""
    atomic_write_text(path, csv_text(anim))


def json_text(anim: Animation) -> str:
    """`{"fps", "frame_start", "frame_end", "keys": {name: [[frame, value], ...]}}`."""
    return json.dumps(anim.document(), indent=1, allow_nan=False) + "\n"


def write_json(anim: Animation, path: str | Path) -> None:
    """The keyframe JSON file."""
    atomic_write_text(path, json_text(anim))


def read_csv(path: str | Path) -> Animation:
    """Read back a CSV written by write_csv (fps from the frame/time columns)."""
    from ..importers.csvio import read_text
    lines = [ln for ln in read_text(path, "shape-key CSV").splitlines() if ln.strip()]
    header = lines[0].split(",")
    if header[:2] != ["frame", "time"] or len(header) < 3:
        raise BadInput("not a shape-key CSV (expected frame,time,<keys>)", file=path,
                       where="header (row 1)")
    rows = [ln.split(",") for ln in lines[1:]]
    try:
        frames = np.array([int(r[0]) for r in rows], dtype=np.int64)
        times = np.array([float(r[1]) for r in rows])
        vals = np.array([[float(c) if c.strip() else np.nan for c in r[2:]] for r in rows])
    except (ValueError, IndexError) as exc:
        raise BadInput(f"malformed shape-key CSV: {exc}", file=path) from None
    fps = float((frames[-1] - frames[0]) / (times[-1] - times[0])) if len(frames) > 1 else 25.0
    start = int(round(frames[0] - times[0] * fps)) if len(frames) else 1
    return Animation(round(fps, 6), start, frames, times, tuple(header[2:]),
                     vals.reshape(len(rows), len(header) - 2))


# ---- Blender --------------------------------------------------------------------------------

SCRIPT_HEAD = '''\
"""Shape-key animation written by VisemeLab; run it inside Blender.

    blender character.blend --python THIS_SCRIPT.py
or open it in Blender's Text Editor and press Run Script. It keys the shape keys of the mesh
object named OBJECT_NAME (or of the active object when that is None), creating any shape key
that is missing (empty, relative to the Basis: sculpt it afterwards), sets the scene's frame
rate and range, and optionally adds the utterance's audio to the sequencer. SOURCE says what
the animation was made from.
"""
import json

import bpy

SCRIPT_NAME = {script_name}
SOURCE = {source}
SHAPE_KEYS = {names}
OBJECT_NAME = {object_name}   # e.g. "Human"; None = the active object (else the only mesh)
AUDIO_PATH = {audio}   # a sound file to add to the sequencer at the first frame, or None
SET_SCENE = True   # set the scene's fps and frame range to the animation's
CLEAR_OLD_KEYS = True   # delete earlier keyframes of these shape keys first

'''

SCRIPT_BODY = '''

def find_object():
    """The mesh to animate: OBJECT_NAME, else the active object, else the only mesh."""
    if OBJECT_NAME:
        ob = bpy.data.objects.get(OBJECT_NAME)
        if ob is None:
            raise RuntimeError(f"no object named {OBJECT_NAME!r} in this file")
    else:
        ob = bpy.context.view_layer.objects.active
        if ob is None or ob.type != "MESH":
            meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
            if len(meshes) != 1:
                raise RuntimeError("select the character's mesh (make it active) or set "
                                   "OBJECT_NAME at the top of this script")
            ob = meshes[0]
    if ob.type != "MESH":
        raise RuntimeError(f"object {ob.name!r} is a {ob.type}, not a mesh")
    return ob


def _fcurve_lists(ad):
    """The F-curve collections of an animation's action (legacy 2.8-4.x, or layered 4.4+)."""
    action = ad.action if ad else None
    if action is None:
        return []
    if getattr(ad, "action_slot", None) is not None:
        try:
            from bpy_extras import anim_utils
            bag = anim_utils.action_get_channelbag_for_slot(action, ad.action_slot)
            if bag is not None:
                return [bag.fcurves]
        except (ImportError, AttributeError):
            pass
    fcurves = getattr(action, "fcurves", None)
    return [fcurves] if fcurves is not None else []


def _escape(name):
    """The name as Blender writes it inside key_blocks["..."] of a data path."""
    esc = getattr(getattr(bpy, "utils", None), "escape_identifier", None)
    return esc(name) if esc else json.dumps(name, ensure_ascii=False)[1:-1]


def clear_old_keys(ob, names):
    """Remove the F-curves of the given shape keys."""
    ad = ob.data.shape_keys.animation_data if ob.data.shape_keys else None
    paths = {f'key_blocks["{_escape(n)}"].value' for n in names}
    for fcurves in _fcurve_lists(ad):
        for fc in [fc for fc in fcurves if fc.data_path in paths]:
            fcurves.remove(fc)


def add_audio(scene, path, frame):
    """The sound strip "visemelab audio" at `frame` (an earlier one of that name is replaced)."""
    se = scene.sequence_editor or scene.sequence_editor_create()
    strips = se.strips if hasattr(se, "strips") else se.sequences
    old = [s for s in strips if s.name.startswith("visemelab audio")]
    for s in old:
        strips.remove(s)
    strip = strips.new_sound("visemelab audio", bpy.path.abspath(path), 1, frame)
    if getattr(strip, "frame_final_duration", 2) <= 1:
        print(f"VisemeLab: warning: Blender could not read the audio {path!r} (Blender cannot "
              f"open some file names, e.g. with a backslash); rename it and rerun")
    return strip


def main():
    data = json.loads(DATA_JSON)
    ob = find_object()
    if ob.data.shape_keys is None:
        ob.shape_key_add(name="Basis", from_mix=False)
    blocks = ob.data.shape_keys.key_blocks
    if CLEAR_OLD_KEYS:
        clear_old_keys(ob, list(data["keys"]))
    created = []
    for name, points in data["keys"].items():
        kb = blocks.get(name)
        if kb is None:
            kb = ob.shape_key_add(name=name, from_mix=False)
            created.append(name)
        kb.slider_min, kb.slider_max = 0.0, 1.0
        for frame, value in points:
            kb.value = value
            kb.keyframe_insert(data_path="value", frame=frame)
    scene = bpy.context.scene
    if SET_SCENE:
        fps = float(data["fps"])
        scene.render.fps = max(1, round(fps))
        scene.render.fps_base = scene.render.fps / fps
        scene.frame_start = int(data["frame_start"])
        scene.frame_end = int(data["frame_end"])
    if AUDIO_PATH:
        add_audio(scene, AUDIO_PATH, int(data["frame_start"]))
    n = sum(len(p) for p in data["keys"].values())
    print(f"VisemeLab: {n} keyframes on {len(data['keys'])} shape keys of {ob.name!r}"
          + (f"; created {', '.join(created)}" if created else ""))


if __name__ == "__main__":
    main()
'''


def py_literal(value) -> str:
    """The one way any value is embedded in a generated script: an ASCII-only Python literal.

    Strings (also with quotes, backslashes, newlines or surrogate-escaped bytes of non-UTF-8
    file names), bytes (decoded as file names), None, numbers and sequences of them; the
    literal evaluates back to the same value and can never end the string early.
    """
    import os

    def plain(v):
        if isinstance(v, bytes):
            return os.fsdecode(v)
        if isinstance(v, os.PathLike):
            return os.fspath(v)
        if isinstance(v, (list, tuple)):
            return tuple(plain(x) for x in v)
        if v is None or isinstance(v, (str, bool, int, float)):
            return v
        return str(v)
    return ascii(plain(value))


def _string_literal(name: str, text: str, width: int = 96) -> str:
    """`NAME = (...)`: the text as a concatenation of literals (py_literal), one per source line."""
    parts = text.splitlines(keepends=True) or [""]
    chunks = []
    for p in parts:
        while len(p) > width:
            cut = p.rfind("],", 0, width) + 2      # break between keyframes, not inside a number
            cut = cut if cut > 1 else width
            chunks.append(p[:cut])
            p = p[cut:]
        chunks.append(p)
    body = "\n".join(f"    {py_literal(c)}" for c in chunks)
    return f"{name} = (\n{body}\n)\n"


def blender_script_text(anim: Animation, object_name: str | None = None,
                        audio: str | None = None, source: str = "",
                        script_name: str = "this_script.py") -> str:
    """A self-contained `bpy` script with the keyframe document embedded as a JSON string.

    Every embedded string goes through `py_literal`."""
    head = SCRIPT_HEAD.format(script_name=py_literal(script_name), source=py_literal(source or "-"),
                              names=py_literal(tuple(anim.names)),
                              object_name=py_literal(object_name), audio=py_literal(audio))
    # one key per line keeps the script readable and diffable (json.dumps: ASCII, escaped)
    doc = anim.document()
    lines = ["{" + ",".join(f"{json.dumps(k)}:{json.dumps(v)}" for k, v in doc.items()
                            if k != "keys") + ',"keys":{\n']
    items = list(doc["keys"].items())
    for i, (k, v) in enumerate(items):
        lines.append(f"{json.dumps(k)}:{json.dumps(v, separators=(',', ':'))}"
                     + (",\n" if i < len(items) - 1 else "\n"))
    lines.append("}}")
    return head + _string_literal("DATA_JSON", "".join(lines)) + SCRIPT_BODY


def write_blender_script(anim: Animation, path: str | Path, object_name: str | None = None,
                         audio: str | None = None, source: str = "") -> None:
    """The Blender Python script that keys the shape keys (compile-checked before writing)."""
    text = blender_script_text(anim, object_name, audio, source, Path(path).name)
    compile(text, "<visemelab script>", "exec")
    atomic_write_text(path, text)


def write_animation(anim: Animation, path: str | Path, object_name: str | None = None,
                    audio: str | None = None, source: str = "") -> str:
    """Write by the suffix of `path` (.csv, .json or .py); returns the format written."""
    kind = FORMATS.get(Path(path).suffix.lower())
    if kind is None:
        raise BadInput(f"unknown output format {Path(path).suffix or '(no suffix)'!r}", file=path,
                       hint="use .csv (values per frame), .json (keyframes) or .py (Blender "
                            "script)")
    if kind == "csv":
        write_csv(anim, path)
    elif kind == "json":
        write_json(anim, path)
    else:
        write_blender_script(anim, path, object_name, audio, source)
    return kind
