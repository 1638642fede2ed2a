"""`core` imports and runs with PySide6 and pyqtgraph made unimportable (STYLE: core never imports Qt)."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

BLOCKER = textwrap.dedent('''
    """sitecustomize for the test: importing Qt fails, as on a machine without it."""
    import importlib.abc
    import sys

    BLOCKED = ("PySide6", "shiboken6", "pyqtgraph", "PyQt5", "PyQt6", "PySide2")

    class _NoQt(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError(f"{name} is blocked for this test (no Qt)")
            return None

    sys.meta_path.insert(0, _NoQt())
''')

SCRIPT = textwrap.dedent('''
    import importlib, sys, json
    from pathlib import Path
    sys.path.insert(0, sys.argv[1])
    try:
        import PySide6  # noqa: F401
        raise SystemExit("the Qt blocker is not active")
    except ImportError:
        pass
    root = Path(sys.argv[1])
    names = []
    for f in sorted((root / "core").rglob("*.py")):   # every file, namespace folders included
        parts = f.relative_to(root).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        importlib.import_module(name)
        names.append(name)
    sys.path.insert(0, str(Path(sys.argv[1]) / "tests" / "core"))
    from synth_corpus import make_corpus
    from core.importers import read_corpus
    from core.project_ops import build_database, import_corpus, project_info
    from core.store import Project
    from core.visemes import build_database as build_db
    folder = make_corpus(Path(sys.argv[2]) / "corpus", 3)
    read = read_corpus(folder)
    db, rep = build_db(read.utterances)
    with Project.create(Path(sys.argv[2]) / "p.vlab") as proj:
        imp = import_corpus(proj, folder)
        b = build_database(proj)
        info = project_info(proj)
    qt = sorted(m for m in sys.modules if m.split(".")[0] in ("PySide6", "shiboken6", "pyqtgraph"))
    print(json.dumps({"modules": names, "trivisemes": len(db), "phones": rep.n_phones,
                      "stored": info["trivisemes"], "imported": imp.n_utterances, "qt": qt}))
''')


def test_core_imports_and_runs_without_qt(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(BLOCKER)
    env = {"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path),
           "QT_QPA_PLATFORM": "offscreen"}
    import os
    for k in ("VISEMELAB_SHARED", "LANG", "LC_ALL"):
        if k in os.environ:
            env[k] = os.environ[k]
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(REPO), str(tmp_path)], env=env,
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    import json
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["qt"] == []
    assert len(out["modules"]) >= 20, out["modules"]
    mods = set(out["modules"])
    for required in ("core.model", "core.visemes", "core.store", "core.phonetics", "core.textgrid_io",
                     "core.importers.corpus", "core.importers.mocha", "core.importers.haskins",
                     "core.importers.xrmb", "core.project_ops", "core.sources"):
        assert required in mods
    assert out["imported"] == 3
    assert out["trivisemes"] == out["phones"] == out["stored"] >= 30   # 3 utterances
