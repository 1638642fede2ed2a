"""Every string embedded in a generated Blender script goes through one escaping function: no
payload in a file name, object name, map key, model name or audio path can run code (issue #12)."""
from __future__ import annotations

import ast
import json
import os
import sys
import types

import numpy as np
import pytest

from core.errors import BadInput
from core.export import Animation, ShapeKeyMap, blender_script_text, csv_text, write_blender_script
from core.export.blender import py_literal

SENTINEL = "visemelab_test_sentinel"
PAYLOADS = [
    "it's", 'say "hi"', "'''", '"""', "back\\slash\\", "two\nlines", "cr\rlf\r\n", "\udcff\udc80",
    "{braces} {0} %s", "\x00nul", "tab\tend",
    f"x'''\nimport sys; sys.modules['{SENTINEL}'] = 1\n'''",
    f'x"""\nimport sys; sys.modules["{SENTINEL}"] = 1\n"""',
    f"x')\nimport sys; sys.modules['{SENTINEL}'] = 1 #",
    f'x\\"; import sys; sys.modules["{SENTINEL}"] = 1 #',
    f"\\\nimport sys; sys.modules['{SENTINEL}'] = 1",
]


def animation(names=("jaw", "lips")) -> Animation:
    frames = np.arange(1, 6)
    return Animation(25.0, 1, frames, (frames - 1) / 25.0, tuple(names),
                     np.round(np.linspace(0, 1, 5 * len(names)).reshape(5, len(names)), 6))


def assigned(script: str) -> dict:
    """The literal values assigned at the script's top level."""
    out = {}
    for node in ast.parse(script).body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            try:
                out[node.targets[0].id] = ast.literal_eval(node.value)
            except ValueError:
                pass
    return out


class _KeyBlock:
    def __init__(self, name):
        self.name, self.value, self.slider_min, self.slider_max = name, 0.0, 0.0, 1.0
        self.keys: dict[int, float] = {}

    def keyframe_insert(self, data_path, frame):
        self.keys[frame] = self.value


class _Strips(list):
    def new_sound(self, name, path, channel, frame):
        s = types.SimpleNamespace(name=name, path=path, channel=channel, frame_start=frame)
        self.append(s)
        return s


def stand_in_bpy(object_name: str):
    mesh = types.SimpleNamespace(name=object_name, type="MESH",
                                 data=types.SimpleNamespace(shape_keys=None))

    def add(name, from_mix):
        if mesh.data.shape_keys is None:
            mesh.data.shape_keys = types.SimpleNamespace(key_blocks={}, animation_data=None)
        mesh.data.shape_keys.key_blocks[name] = kb = _KeyBlock(name)
        return kb
    mesh.shape_key_add = add
    se = types.SimpleNamespace(strips=_Strips())
    scene = types.SimpleNamespace(objects=[mesh], frame_start=0, frame_end=0, sequence_editor=se,
                                  render=types.SimpleNamespace(fps=24, fps_base=1.0))
    bpy = types.SimpleNamespace(
        context=types.SimpleNamespace(scene=scene, view_layer=types.SimpleNamespace(
            objects=types.SimpleNamespace(active=mesh))),
        data=types.SimpleNamespace(objects={object_name: mesh}),
        path=types.SimpleNamespace(abspath=lambda p: p))
    return bpy, mesh


@pytest.mark.parametrize("payload", PAYLOADS)
def test_no_payload_in_any_field_runs_code_and_each_round_trips(payload, monkeypatch, tmp_path):
    names = ("jaw", payload)
    anim = animation(names)
    script = blender_script_text(anim, object_name=payload, audio=payload,
                                 source=f"md-cart {payload}: {payload}", script_name=payload)
    assert script.isascii()                              # every literal is ASCII-only
    values = assigned(script)
    assert values["OBJECT_NAME"] == payload and values["AUDIO_PATH"] == payload
    assert values["SCRIPT_NAME"] == payload and values["SHAPE_KEYS"] == names
    assert values["SOURCE"] == f"md-cart {payload}: {payload}"
    assert list(json.loads(values["DATA_JSON"])["keys"]) == list(names)
    bpy, mesh = stand_in_bpy(payload)
    monkeypatch.setitem(sys.modules, "bpy", bpy)
    monkeypatch.delitem(sys.modules, SENTINEL, raising=False)
    code = compile(script, "generated.py", "exec")
    exec(code, {"__name__": "__main__"})
    assert SENTINEL not in sys.modules                   # nothing the payload held was run
    blocks = mesh.data.shape_keys.key_blocks
    assert list(blocks) == ["Basis", "jaw", payload]
    assert sorted(blocks[payload].keys) == [1, 2, 3, 4, 5]
    strip = bpy.context.scene.sequence_editor.strips[0]
    assert strip.path == payload and strip.frame_start == 1


def test_non_utf8_file_name_and_surrogate_key_do_not_crash(tmp_path):
    name = os.fsdecode(b"anim\xff'''.py")
    wav = os.fsdecode(str(tmp_path).encode() + b"/voice\xfe.wav")
    write_blender_script(animation(("jaw", "k\udcff")), tmp_path / name, object_name="\udcfe",
                         audio=wav, source="model \udcff")
    raw = (tmp_path / name).read_bytes()
    values = assigned(raw.decode("ascii"))
    assert values["SCRIPT_NAME"] == name and values["AUDIO_PATH"] == wav
    assert os.fsencode(values["AUDIO_PATH"]).endswith(b"voice\xfe.wav")


def test_surrogate_in_a_map_key_is_bad_input_not_a_crash():
    data = json.loads(ShapeKeyMap.default().to_json())
    data["keys"][0]["name"] = "jaw\udcff"
    with pytest.raises(BadInput, match="not valid Unicode"):
        ShapeKeyMap.from_dict(data)
    with pytest.raises(BadInput, match="not valid Unicode"):
        csv_text(animation(("jaw\udcff",)))


def test_py_literal_is_the_one_escaper():
    for v in PAYLOADS + [None, 3, 2.5, ("a", "b\n"), b"bytes\xff"]:
        lit = py_literal(v)
        assert lit.isascii()
        expect = os.fsdecode(v) if isinstance(v, bytes) else v
        assert ast.literal_eval(lit) == expect
