"""Check an exported animation script in real Blender (bpy as a Python module, its own venv).

Run: .venv/bin/python benchmarks/check_blender.py [SCRIPT.py] [--algorithm best] [--venv DIR] [--install]
Without SCRIPT, exports one first: `visemelab say` (espeak-ng audio) with a model (default `best`) trained on
../shared/corpus/vtl-speaker-a (or the demo corpus), default shape-key map fitted to the model.
bpy (bpy==5.0.1 for CPython 3.11, about 370 MB) is installed into DIR (default
/tmp/visemelab-bpy, never the project's venv) only with --install. In Blender, the script runs
on a mesh with a Basis key, then this checks: every key of the map exists and is keyed on every
frame; every value lies in [0, 1] and equals the exported one; the scene's fps and frame range;
the audio strip (file, first frame, length). Exit 0 when every check passes.
"""
from __future__ import annotations

import argparse
import ast
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BPY = "bpy==5.0.1"
PY311 = ("python3.11",)


def find_python311() -> str | None:
    """A CPython 3.11 to make the venv with (bpy 5.0 wheels are for 3.11 only)."""
    if sys.version_info[:2] == (3, 11):
        return sys.executable
    for name in PY311:
        p = shutil.which(name)
        if p:
            return p
    return None


def ensure_venv(venv: Path, install: bool) -> Path:
    """The venv's python with bpy importable; install it there when asked."""
    py = venv / "bin" / "python"
    if py.exists() and subprocess.run([str(py), "-c", "import bpy"], capture_output=True).returncode == 0:
        return py
    if not install:
        sys.exit(f"bpy is not installed in {venv}; rerun with --install (downloads {BPY}, ~370 MB)")
    base = find_python311()
    if base is None:
        sys.exit("bpy 5.0 needs CPython 3.11; none found (install python3.11)")
    if not py.exists():
        subprocess.run([base, "-m", "venv", str(venv)], check=True)
    print(f"installing {BPY} into {venv} ...", flush=True)
    clean = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}   # not the project's packages
    subprocess.run([str(py), "-m", "pip", "install", "-q", BPY], check=True, env=clean)
    return py


def export_script(out: Path, algorithm: str = "best") -> Path:
    """`visemelab say` → a Blender script (with its WAV) in `out`, from a freshly trained model."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    shared = Path(os.environ.get("VISEMELAB_SHARED", REPO.parent / "shared")) / "corpus" / "vtl-speaker-a"
    corpus = shared if shared.exists() else out / "demo"
    if corpus == out / "demo":
        subprocess.run([sys.executable, "-m", "app", "demo", "-o", str(corpus), "--n", "8"],
                       check=True, env=env, cwd=REPO)
    model = out / ("model.json" if algorithm in ("md-cart", "km-cart", "ss-cart") else "model.npz")
    subprocess.run([sys.executable, "-m", "app", "train", str(corpus), "--algorithm", algorithm,
                    "-o", str(model), "--quiet"], check=True, env=env, cwd=REPO)
    script = out / "say.py"
    subprocess.run([sys.executable, "-m", "app", "say", "Bob will place the blue pin at F two now",
                    "--model", str(model), "-o", str(script), "--fps", "25"], check=True, env=env,
                   cwd=REPO)
    print(f"exported {script} from {corpus.name}")
    return script


def expected(script: Path) -> dict:
    """The keyframe document and settings embedded in the exported script."""
    vals = {}
    for node in ast.parse(script.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            try:
                vals[node.targets[0].id] = ast.literal_eval(node.value)
            except ValueError:
                pass
    doc = json.loads(vals["DATA_JSON"])
    return {"doc": doc, "audio": vals.get("AUDIO_PATH"), "object": vals.get("OBJECT_NAME")}


INNER = r'''
import json, runpy, sys
import bpy

script, exp_path = sys.argv[1], sys.argv[2]
exp = json.loads(open(exp_path).read())
doc = exp["doc"]
bpy.ops.wm.read_factory_settings(use_empty=True)
mesh = bpy.data.meshes.new("Face")
mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)], [], [(0, 1, 3, 2)])
ob = bpy.data.objects.new(exp["object"] or "Face", mesh)
bpy.context.scene.collection.objects.link(ob)
bpy.context.view_layer.objects.active = ob
ob.shape_key_add(name="Basis", from_mix=False)
runpy.run_path(script, run_name="__main__")
runpy.run_path(script, run_name="__main__")      # a second run replaces, never duplicates
scene = bpy.context.scene
checks = []
def check(name, ok, detail=""):
    checks.append((name, bool(ok), detail))

blocks = ob.data.shape_keys.key_blocks
ad = ob.data.shape_keys.animation_data
action = ad.action if ad else None
fcurves = None
if action is not None and getattr(ad, "action_slot", None) is not None:
    from bpy_extras import anim_utils
    bag = anim_utils.action_get_channelbag_for_slot(action, ad.action_slot)
    fcurves = bag.fcurves if bag else None
if fcurves is None and action is not None:
    fcurves = getattr(action, "fcurves", None)
check("shape keys animated by an action", fcurves is not None,
      f"action {action.name if action else None!r}")
frames = list(range(int(doc["frame_start"]), int(doc["frame_end"]) + 1))
for name, pts in doc["keys"].items():
    kb = blocks.get(name)
    check(f"key {name!r} exists", kb is not None)
    if kb is None or fcurves is None:
        continue
    path = f'key_blocks["{bpy.utils.escape_identifier(name)}"].value'
    fc = next((f for f in fcurves if f.data_path == path), None)
    check(f"key {name!r} has an F-curve", fc is not None, path)
    if fc is None:
        continue
    keyed = sorted(int(round(k.co[0])) for k in fc.keyframe_points)
    check(f"key {name!r} keyed on every frame", keyed == frames,
          f"{len(keyed)} keyframes, frames {keyed[0]}-{keyed[-1]}" if keyed else "none")
    want = {int(f): float(v) for f, v in pts}
    vals = []
    bad = 0
    for f in frames:
        scene.frame_set(f)
        v = kb.value
        vals.append(v)
        if f in want and abs(v - want[f]) > 1e-4:
            bad += 1
    check(f"key {name!r} values in [0, 1]", min(vals) >= 0.0 and max(vals) <= 1.0,
          f"min {min(vals):.3f} max {max(vals):.3f}")
    check(f"key {name!r} values equal the export", bad == 0, f"{bad} frames differ")
fps = scene.render.fps / scene.render.fps_base
check("scene fps", abs(fps - float(doc["fps"])) < 1e-6, f"{fps:g}")
check("scene frame range", (scene.frame_start, scene.frame_end) == (frames[0], frames[-1]),
      f"{scene.frame_start}-{scene.frame_end}")
if exp["audio"]:
    se = scene.sequence_editor
    strips = list(se.strips) if se and hasattr(se, "strips") else list(se.sequences) if se else []
    sounds = [s for s in strips if s.type == "SOUND"]
    check("one audio strip", len(sounds) == 1, f"{len(sounds)} sound strip(s)")
    if sounds:
        s = sounds[0]
        check("audio strip file", bpy.path.abspath(s.sound.filepath) == exp["audio"], s.sound.filepath)
        check("audio strip starts at the first frame", int(s.frame_start) == frames[0],
              f"frame {s.frame_start}")
        dur = s.frame_final_duration / fps
        check("audio strip length matches the animation", abs(dur - (len(frames) - 1) / fps) <= 2.0 / fps,
              f"{dur:.3f} s vs {(len(frames) - 1) / fps:.3f} s")
print("BLENDER", bpy.app.version_string)
for name, ok, detail in checks:
    print(("PASS " if ok else "FAIL ") + name + (f"  ({detail})" if detail else ""))
n_fail = sum(1 for c in checks if not c[1])
print(f"{len(checks) - n_fail}/{len(checks)} checks passed")
sys.exit(1 if n_fail else 0)
'''


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("script", nargs="?", type=Path, help="an exported Blender script (.py)")
    ap.add_argument("--venv", type=Path, default=Path(tempfile.gettempdir()) / "visemelab-bpy",
                    help="where bpy lives (default /tmp/visemelab-bpy); never the project venv")
    ap.add_argument("--algorithm", default="best",
                    help="model family to train for the exported script (default best)")
    ap.add_argument("--install", action="store_true", help=f"install {BPY} into --venv if missing")
    a = ap.parse_args(argv)
    if a.venv.resolve() == (REPO / ".venv").resolve() or a.venv.resolve() == Path(sys.prefix).resolve():
        sys.exit("refusing to install bpy into the project's venv; give another --venv")
    py = ensure_venv(a.venv, a.install)
    with tempfile.TemporaryDirectory(prefix="visemelab-blender-") as tmp:
        tmp = Path(tmp)
        script = a.script.resolve() if a.script else export_script(tmp, a.algorithm)
        exp = expected(script)
        (tmp / "expected.json").write_text(json.dumps(exp))
        (tmp / "inner.py").write_text(INNER)
        print(f"checking {script.name}: {len(exp['doc']['keys'])} keys, frames "
              f"{exp['doc']['frame_start']}-{exp['doc']['frame_end']} at {exp['doc']['fps']} fps, "
              f"audio {exp['audio']}", flush=True)
        r = subprocess.run([str(py), str(tmp / "inner.py"), str(script), str(tmp / "expected.json")])
        return r.returncode


if __name__ == "__main__":
    sys.exit(main())
