"""Shape-key export (METHOD §7): channel mix → values, automatic fitting, overrides, the three writers."""
from __future__ import annotations

import ast
import csv
import json
import runpy
import sys
import types

import numpy as np
import pytest

from core.errors import BadInput
from core.export import (Animation, ShapeKeyMap, animate, blender_script_text, fit_from_utterances,
                         fit_map, read_csv, resample, write_animation, write_csv, write_json)
from core.export import write_blender_script
from core.model import FeatureTrack, Interval

TABLE_5_1 = {  # key → the channels that drive it (thesis table 5.1)
    "jaw": {"chin_y"}, "mouth_eversion": {"roll"}, "mid_lower_lip": {"bottom_y"},
    "mid_upper_lip": {"top_y", "bottom_y"}, "mouth_corners": {"left_x", "right_x"},
    "pursing": {"width"}, "even_lip_parting": {"bottom_y"},
}


def small_map(**jaw) -> ShapeKeyMap:
    keys = [dict(name="jaw", weights={"chin_y": 1.0}, scale=0.1, offset=-8.0, **jaw),
            dict(name="mix", weights={"top_y": -1.0, "bottom_y": 0.5}, scale=0.5, offset=1.0,
                 clamp=[0.0, 0.8])]
    return ShapeKeyMap.from_dict({"keys": keys})


def track(times, **cols) -> FeatureTrack:
    names = tuple(cols)
    return FeatureTrack(names, np.asarray(times, float),
                        np.stack([np.asarray(cols[n], float) for n in names], axis=1))


# ---- map and values -----------------------------------------------------------------------------

def test_hand_made_track_gives_scale_offset_mix_and_clamp():
    tr = track([0, 0.04, 0.08, 0.12], chin_y=[80.0, 85.0, 95.0, 70.0],
               top_y=[20.0, 19.0, 22.0, np.nan], bottom_y=[30.0, 34.0, 30.0, 30.0])
    times, keys = small_map().apply(tr)
    assert times.tolist() == [0, 0.04, 0.08, 0.12]
    # jaw = clip(0.1·chin_y − 8): 0, 0.5, 1 (1.5 clamped), 0 (−1 clamped)
    np.testing.assert_allclose(keys["jaw"], [0.0, 0.5, 1.0, 0.0])
    # mix = clip(0.5·(−top + 0.5·bottom) + 1, 0, 0.8): −2.5+... → 0.0; 0.5·(−2)+1=0; 0.5·(−7)+1<0
    d = -np.array([20.0, 19.0, 22.0]) + 0.5 * np.array([30.0, 34.0, 30.0])
    np.testing.assert_allclose(keys["mix"][:3], np.clip(0.5 * d + 1.0, 0.0, 0.8))
    assert np.isnan(keys["mix"][3])            # a missing channel value gives no value


def test_mix_reaches_its_own_clamp_range():
    tr = track([0, 1], chin_y=[0, 0], top_y=[11.0, 0.0], bottom_y=[21.0, 40.0])
    _, keys = small_map().apply(tr)
    np.testing.assert_allclose(keys["mix"], [0.5 * (-11 + 10.5) + 1.0, 0.8])   # 0.75; 11 → 0.8


def test_default_map_is_table_5_1():
    m = ShapeKeyMap.default()
    assert m.names == tuple(TABLE_5_1)
    for k in m.keys:
        assert set(k.weights) == TABLE_5_1[k.name]
        assert k.clamp == (0.0, 1.0) and k.doc and k.scale > 0
    # direction convention (y down): jaw opens as chin_y grows, upper lip rises as top_y shrinks,
    # pursing as width shrinks, corners spread as right_x grows and left_x shrinks
    assert m.key("jaw").weights["chin_y"] > 0
    assert m.key("mid_upper_lip").weights["top_y"] < 0
    assert m.key("pursing").weights["width"] < 0
    assert m.key("mouth_corners").weights["left_x"] < 0 < m.key("mouth_corners").weights["right_x"]


@pytest.mark.parametrize("edit, words", [
    (lambda k: k["weights"].update({"chin_z": 1.0}), ["chin_z", "unknown channel", "jaw"]),
    (lambda k: k.update(clamp=[0.0, 2.0]), ["clamp", "jaw"]),
    (lambda k: k.update(scael=2.0), ["scael", "unknown field"]),
    (lambda k: k.update(scale="big"), ["scale", "finite number"]),
    (lambda k: k.update(override=["weights"]), ["override"]),
    (lambda k: k.update(name="a,b"), ["comma"]),
])
def test_bad_map_names_the_problem(tmp_path, edit, words):
    data = json.loads(ShapeKeyMap.default().to_json())
    edit(data["keys"][0])
    p = tmp_path / "map.json"
    p.write_text(json.dumps(data))
    with pytest.raises(BadInput) as exc:
        ShapeKeyMap.load(p)
    msg = str(exc.value)
    assert str(p) in msg
    for w in words:
        assert w in msg


def test_missing_channel_on_apply_names_key_and_channel():
    tr = track([0, 1], chin_y=[1, 2])
    with pytest.raises(BadInput, match="'mix'.*'top_y'"):
        small_map().apply(tr)


def test_map_round_trips_through_json(tmp_path):
    m = small_map().with_override("jaw", scale=0.3)
    p = tmp_path / "m.json"
    m.save(p)
    m2 = ShapeKeyMap.load(p)
    assert m2 == m
    assert json.loads(p.read_text())["keys"][0]["override"] == ["scale"]


# ---- fitting ------------------------------------------------------------------------------------

def synthetic_corpus(n=4, seed=1):
    """Tracks whose chin_y rests at 80 in the silences and opens to ~92 in speech."""
    rng = np.random.default_rng(seed)
    tracks, sils = [], []
    for _ in range(n):
        t = np.arange(100) / 25.0
        speech = (t > 0.6) & (t < 3.4)
        chin = 80.0 + rng.normal(0, 0.2, len(t)) + speech * (6 + 6 * np.sin(7 * t) ** 2)
        top = 20.0 - speech * rng.uniform(0, 3, len(t))
        bottom = 30.0 + speech * rng.uniform(0, 8, len(t))
        tracks.append(track(t, chin_y=chin, top_y=top, bottom_y=bottom))
        sils.append([Interval(0.0, 0.6, "sil"), Interval(3.4, 4.0, "sil")])
    return tracks, sils


def test_fit_maps_rest_to_zero_and_98th_percentile_to_one():
    tracks, sils = synthetic_corpus()
    m, fits = fit_map(small_map(), tracks, sils)
    jaw = m.key("jaw")
    chin = np.concatenate([t.channel("chin_y") for t in tracks])
    rest = np.median(np.concatenate([t.channel("chin_y")[:15] for t in tracks]))
    assert fits[0].rest == pytest.approx(rest) and fits[0].rest_from.startswith("silence")
    assert jaw.scale * rest + jaw.offset == pytest.approx(0.0, abs=1e-12)
    assert jaw.scale * np.percentile(chin, 98) + jaw.offset == pytest.approx(1.0)
    vals = np.concatenate([m.apply(t)[1]["jaw"] for t in tracks])
    assert 0.015 <= np.mean(vals >= 1.0) <= 0.03          # about 2 % of frames reach 1
    assert jaw.fit["high_percentile"] == 98.0 and jaw.fit["n_frames"] == 400
    assert m.fit_settings["high_percentile"] == 98.0


def test_fit_without_silences_uses_a_low_percentile():
    tracks, _ = synthetic_corpus()
    m, fits = fit_map(small_map(), tracks, None, rest_percentile=5.0)
    chin = np.concatenate([t.channel("chin_y") for t in tracks])
    assert fits[0].rest == pytest.approx(np.percentile(chin, 5))
    assert "percentile" in fits[0].rest_from


def test_overrides_survive_fitting(tmp_path):
    tracks, sils = synthetic_corpus()
    m = small_map().with_override("jaw", scale=0.2).with_override("mix", offset=0.1)
    fitted, fits = fit_map(m, tracks, sils)
    jaw, mix = fitted.key("jaw"), fitted.key("mix")
    assert jaw.scale == 0.2 and jaw.override == ("scale",)
    assert jaw.offset == pytest.approx(-0.2 * fits[0].rest)          # rest still → 0
    assert mix.offset == 0.1 and mix.override == ("offset",)
    assert mix.scale * fits[1].high + mix.offset == pytest.approx(1.0)  # high still → 1
    assert fits[0].fitted == ("offset",) and fits[1].fitted == ("scale",)
    p = tmp_path / "fitted.json"
    fitted.save(p)
    again, _ = fit_map(ShapeKeyMap.load(p), tracks, sils)
    assert again.key("jaw").scale == 0.2 and again.key("mix").offset == 0.1
    both = m.with_override("jaw", offset=-3.0)
    kept, f = fit_map(both, tracks, sils)
    assert (kept.key("jaw").scale, kept.key("jaw").offset) == (0.2, -3.0) and f[0].fitted == ()
    free, _ = fit_map(fitted.without_overrides(), tracks, sils)
    assert free.key("jaw").scale != 0.2


def test_fit_rejects_a_driver_that_never_moves():
    t = np.arange(50) / 25.0
    flat = track(t, chin_y=np.full(50, 80.0), top_y=np.zeros(50), bottom_y=np.zeros(50))
    with pytest.raises(BadInput, match="'jaw'.*does not move"):
        fit_map(small_map(), [flat])
    with pytest.raises(BadInput, match="no feature tracks"):
        fit_map(small_map(), [])


def test_fit_on_demo_corpus(demo_corpus):
    from core.sources import load_utterances
    utts = load_utterances(demo_corpus)
    m, fits = fit_from_utterances(ShapeKeyMap.default(), utts, source="demo")
    assert m.fitted_from == "demo" and len(fits) == 7
    vals, rest_vals = [], []
    for u in utts:
        _, keys = m.apply(u.features)
        v = np.stack([keys[n] for n in m.names], axis=1)
        sil = np.zeros(len(u.features.times), bool)
        for p in u.alignment.phones:
            if p.label == "sil":
                sil |= (u.features.times >= p.start) & (u.features.times <= p.end)
        vals.append(v)
        rest_vals.append(v[sil])
    vals, rest_vals = np.concatenate(vals), np.concatenate(rest_vals)
    assert np.all(np.nanmedian(rest_vals, axis=0) < 0.05)              # rest pose → ~0
    at_top = np.mean(vals >= 1.0 - 1e-9, axis=0)
    assert np.all((at_top > 0.005) & (at_top < 0.04))                  # 98th percentile → 1
    # jaw follows chin_y, pursing goes against width
    feats = np.concatenate([u.features.values for u in utts])
    ch = utts[0].features.channels
    assert np.corrcoef(vals[:, 0], feats[:, ch.index("chin_y")])[0, 1] > 0.9
    ok = vals[:, 5] > 0
    assert np.corrcoef(vals[ok, 5], feats[ok, ch.index("width")])[0, 1] < -0.9


# ---- animation and writers ----------------------------------------------------------------------

def test_animate_resamples_to_the_frame_rate():
    t = np.arange(34) * 0.03                              # 33.3 Hz, 0..0.99 s
    tr = track(t, chin_y=80 + 10 * t, top_y=np.zeros_like(t), bottom_y=np.zeros_like(t))
    tr.values[17, 0] = np.nan        # a gap at 0.51 s: frame 14 (0.52 s) lies next to it
    a = animate(tr, small_map(), fps=25, frame_start=1)
    assert a.frames.tolist() == list(range(1, 26)) and a.times[1] == pytest.approx(0.04)
    jaw = a.column("jaw")
    expect = np.round(np.clip(0.1 * (80 + 10 * a.times) - 8, 0, 1), 6)
    assert np.flatnonzero(np.isnan(jaw)).tolist() == [13]      # 0.48 s is a sample: kept
    np.testing.assert_allclose(np.delete(jaw, 13), np.delete(expect, 13), atol=2e-6)
    assert [f for f, _ in a.keyframes()["jaw"]] == [f for f in range(1, 26) if f != 14]
    late = animate(tr, small_map(), fps=10, frame_start=101)   # another rate, another start
    assert late.frames.tolist() == list(range(101, 111)) and late.times[-1] == pytest.approx(0.9)


def test_resample_keeps_exact_samples_next_to_a_gap():
    tr = track([0.0, 0.1, 0.2], chin_y=[1.0, np.nan, 3.0])
    r = resample(tr, np.array([0.0, 0.05, 0.2]))
    assert r.values[0, 0] == 1.0 and np.isnan(r.values[1, 0]) and r.values[2, 0] == 3.0


def example_animation() -> Animation:
    t = np.arange(40) / 25.0
    tr = track(t, chin_y=80 + 8 * np.sin(t * 5) ** 2, top_y=20 - np.sin(t * 3),
               bottom_y=30 + 4 * np.sin(t * 4) ** 2)
    tr.values[7, 1] = np.nan                              # no top_y at frame 8 → no "mix" key there
    return animate(tr, small_map(), fps=25, frame_start=1)


def embedded_data(script: str) -> dict:
    for node in ast.parse(script).body:
        if isinstance(node, ast.Assign) and node.targets[0].id == "DATA_JSON":
            return json.loads(ast.literal_eval(node.value))
    raise AssertionError("no DATA_JSON in the script")


def test_three_writers_agree(tmp_path):
    a = example_animation()
    write_csv(a, tmp_path / "a.csv")
    write_json(a, tmp_path / "a.json")
    write_blender_script(a, tmp_path / "a.py", object_name="Human", source="a test")
    with open(tmp_path / "a.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["frame", "time", "jaw", "mix"] and len(rows) == 41
    from_csv = {name: [[int(r[0]), float(r[2 + j])] for r in rows[1:] if r[2 + j] != ""]
                for j, name in enumerate(rows[0][2:])}
    assert len(from_csv["mix"]) == 39 and len(from_csv["jaw"]) == 40    # the gap is skipped
    doc = json.loads((tmp_path / "a.json").read_text())
    assert doc["fps"] == 25 and doc["frame_start"] == 1 and doc["frame_end"] == 40
    assert doc["keys"] == from_csv
    script = (tmp_path / "a.py").read_text()
    compile(script, "a.py", "exec")
    assert embedded_data(script) == doc
    assert "OBJECT_NAME = 'Human'" in script
    for name in a.names:
        assert name in script
    back = read_csv(tmp_path / "a.csv")
    assert back.fps == 25 and back.frame_start == 1 and back.names == a.names
    np.testing.assert_array_equal(back.values, a.values)


def test_write_animation_picks_the_format_and_rejects_others(tmp_path):
    a = example_animation()
    assert write_animation(a, tmp_path / "x.JSON") == "json"
    with pytest.raises(BadInput, match="unknown output format"):
        write_animation(a, tmp_path / "x.fbx")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.JSON"]   # nothing else left behind


def test_script_survives_awkward_paths_and_names():
    a = example_animation()
    text = blender_script_text(a, object_name="It's \"mine\"", audio=r"C:\New\Nasty '''.wav",
                               source=r'C:\Names\x """ y')
    compile(text, "s.py", "exec")
    assert embedded_data(text)["keys"]["jaw"] == a.keyframes()["jaw"]


# ---- the Blender script against a stand-in bpy -------------------------------------------------

class _KeyBlock:
    def __init__(self, name):
        self.name, self.value, self.slider_min, self.slider_max = name, 0.0, -1.0, 2.0
        self.keys: dict[int, float] = {}

    def keyframe_insert(self, data_path, frame):
        assert data_path == "value"
        self.keys[frame] = self.value


class _Mesh:
    def __init__(self, name, keys=()):
        self.name, self.type = name, "MESH"
        self.data = types.SimpleNamespace(shape_keys=None)
        for k in keys:
            self.shape_key_add(name=k, from_mix=False)

    def shape_key_add(self, name, from_mix):
        if self.data.shape_keys is None:
            self.data.shape_keys = types.SimpleNamespace(key_blocks={}, animation_data=None)
        kb = _KeyBlock(name)
        self.data.shape_keys.key_blocks[name] = kb
        return kb


def fake_bpy(objects, active):
    scene = types.SimpleNamespace(objects=objects, frame_start=0, frame_end=0,
                                  render=types.SimpleNamespace(fps=24, fps_base=1.0),
                                  sequence_editor=None)
    return types.SimpleNamespace(
        context=types.SimpleNamespace(scene=scene, view_layer=types.SimpleNamespace(
            objects=types.SimpleNamespace(active=active))),
        data=types.SimpleNamespace(objects={o.name: o for o in objects}),
        path=types.SimpleNamespace(abspath=lambda p: p))


def test_script_keys_the_active_mesh_in_a_stand_in_blender(tmp_path, monkeypatch, capsys):
    a = example_animation()
    p = tmp_path / "anim.py"
    write_blender_script(a, p)
    head = _Mesh("Head", keys=("Basis", "jaw"))
    bpy = fake_bpy([head, _Mesh("Other")], active=head)
    monkeypatch.setitem(sys.modules, "bpy", bpy)
    runpy.run_path(str(p), run_name="__main__")
    blocks = head.data.shape_keys.key_blocks
    assert list(blocks) == ["Basis", "jaw", "mix"]                     # "mix" was created
    for name in a.names:
        assert sorted(blocks[name].keys.items()) == [tuple(x) for x in a.keyframes()[name]]
        assert (blocks[name].slider_min, blocks[name].slider_max) == (0.0, 1.0)
    sc = bpy.context.scene
    assert (sc.render.fps, sc.frame_start, sc.frame_end) == (25, 1, 40)
    assert "created mix" in capsys.readouterr().out


def test_script_finds_the_named_object(tmp_path, monkeypatch):
    a = example_animation()
    p = tmp_path / "anim.py"
    write_blender_script(a, p, object_name="Face")
    face, other = _Mesh("Face"), _Mesh("Other")
    monkeypatch.setitem(sys.modules, "bpy", fake_bpy([other, face], active=other))
    runpy.run_path(str(p), run_name="__main__")
    assert other.data.shape_keys is None
    assert list(face.data.shape_keys.key_blocks) == ["Basis", "jaw", "mix"]
