"""Two first imports into one project never lose each other's utterances; an interrupted or
refused first import leaves no project; unwritable places are a clear ProjectError/BadInput."""
from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from core.errors import BadInput, ProjectError
from core.project_ops import import_corpus_to
from core.store import Project

REPO = Path(__file__).resolve().parents[2]
TRIALS = 12

_IMPORTS = """
import sys, time
from pathlib import Path
from core.errors import BadInput, ProjectError
from core.project_ops import import_corpus_to
corpus, folder, tag, n = sys.argv[1], Path(sys.argv[2]), sys.argv[3], int(sys.argv[4])
for trial in range(n):                 # one process, many trials: startup is paid once
    go = folder / f"go{trial}"
    while not go.exists():
        time.sleep(0.001)
    try:
        import_corpus_to(folder / f"p{trial}.vlab", corpus)
        result = "0"
    except (BadInput, ProjectError) as exc:
        result = f"2 {exc}"
    (folder / f"done{trial}-{tag}.part").write_text(result)
    (folder / f"done{trial}-{tag}.part").rename(folder / f"done{trial}-{tag}")
"""


@pytest.fixture(scope="module")
def two_corpora(tmp_path_factory):
    """Two corpus folders of two utterances each, with different ids (a_*, b_*)."""
    from core.demo import generate_corpus
    root = tmp_path_factory.mktemp("two-corpora")
    src = root / "src"
    generate_corpus(src, n_utterances=2, seed=5, size=(160, 120), with_audio=False)
    out = []
    for tag in "ab":
        d = root / tag
        d.mkdir()
        for f in src.iterdir():
            if f.name.startswith("demo_"):
                shutil.copy(f, d / f.name.replace("demo_", f"{tag}_"))
        out.append(d)
    return out


def _ids(path: Path) -> set[str]:
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return {r[0] for r in con.execute("SELECT id FROM recordings")}
    finally:
        con.close()


def test_concurrent_first_imports_both_land_or_one_is_refused_as_busy(two_corpora, tmp_path):
    """TRIALS races of two processes making the same new project: never an import lost."""
    a, b = two_corpora
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    procs = [subprocess.Popen([sys.executable, "-c", _IMPORTS, str(c), str(tmp_path), tag,
                               str(TRIALS)], env=env, cwd=REPO, stderr=subprocess.PIPE, text=True)
             for c, tag in ((a, "a"), (b, "b"))]
    landed = 0
    try:
        for trial in range(TRIALS):
            (tmp_path / f"go{trial}").touch()          # both start this trial together
            done = [tmp_path / f"done{trial}-{t}" for t in "ab"]
            deadline = time.monotonic() + 120
            while not all(d.exists() for d in done):
                assert time.monotonic() < deadline, "an import hung"
                assert all(p.poll() is None or d.exists() for p, d in zip(procs, done)), \
                    [p.stderr.read() for p in procs if p.poll() is not None]
                time.sleep(0.01)
            expected = set()
            for d, tag in zip(done, "ab"):
                result = d.read_text()
                assert result == "0" or (result.startswith("2 ") and "busy" in result), result
                if result == "0":
                    expected |= {f"{tag}_0000", f"{tag}_0001"}
            assert _ids(tmp_path / f"p{trial}.vlab") == expected, trial
            landed += len(expected) == 4
    except BaseException:
        for p in procs:
            p.kill()
        raise
    finally:
        for p in procs:
            p.wait(timeout=60)
    assert [p.returncode for p in procs] == [0, 0], [p.stderr.read() for p in procs]
    assert not [f for f in tmp_path.iterdir() if ".new-" in f.name]
    assert landed >= TRIALS // 2, f"both imports landed in only {landed} of {TRIALS} trials"


def test_a_refused_or_interrupted_first_import_leaves_no_project(two_corpora, tmp_path,
                                                                monkeypatch):
    a, _ = two_corpora
    import core.project_ops as ops
    real = ops.import_utterances

    def boom(*args, **kw):
        real(*args, **kw)                       # written into the temporary file, then:
        raise KeyboardInterrupt
    monkeypatch.setattr(ops, "import_utterances", boom)
    with pytest.raises(KeyboardInterrupt):
        import_corpus_to(tmp_path / "p.vlab", a)
    assert list(tmp_path.iterdir()) == []


def test_a_project_made_meanwhile_gets_this_import_added(two_corpora, tmp_path, monkeypatch):
    a, b = two_corpora
    project = tmp_path / "p.vlab"
    import core.store.files as files
    real = files.publish

    def other_first(tmp, path, overwrite=False):   # another import publishes just before us
        if not path.exists() and not made:
            made.append(path)
            import_corpus_to(path, b)
        real(tmp, path, overwrite)
    made: list = []
    monkeypatch.setattr(files, "publish", other_first)
    import_corpus_to(project, a)
    assert [f.name for f in tmp_path.iterdir()] == ["p.vlab"]
    assert _ids(project) == {"a_0000", "a_0001", "b_0000", "b_0001"}


def test_unwritable_places_are_clear_errors(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("mine")
    with pytest.raises(BadInput, match="cannot make the folder for the new project"):
        Project.create(tmp_path / "file" / "p.vlab")
    with pytest.raises(ProjectError, match="cannot create the project here"):
        Project.create("/proc/p.vlab")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who can write anywhere (root)")
        with pytest.raises(ProjectError, match="cannot create the project here"):
            Project.create(ro / "p.vlab")
    finally:
        ro.chmod(0o755)


def test_full_disk_while_creating_is_a_project_error(tmp_path, monkeypatch):
    import core.store.files as files
    real = sqlite3.connect

    class Full:
        def __init__(self, con):
            self.con = con

        def execute(self, sql, *a):
            if sql.startswith("INSERT INTO meta"):
                raise sqlite3.OperationalError("database or disk is full")
            return self.con.execute(sql, *a)

        def executemany(self, sql, *a):
            return self.execute(sql, *a)

        def __getattr__(self, name):
            return getattr(self.con, name)
    monkeypatch.setattr(files.sqlite3, "connect", lambda *a, **k: Full(real(*a, **k)))
    with pytest.raises(ProjectError, match="disk is full"):
        Project.create(tmp_path / "p.vlab")
    assert list(tmp_path.iterdir()) == []


def test_full_disk_during_an_import_is_a_project_error(two_corpora, tmp_path):
    a, _ = two_corpora
    project = tmp_path / "p.vlab"
    Project.create(project).close()
    before = project.read_bytes()
    con = sqlite3.connect(project)
    con.execute(f"PRAGMA max_page_count = {con.execute('PRAGMA page_count').fetchone()[0]}")
    con.close()
    # max_page_count is per connection: simulate through a connect hook
    import core.store.files as files
    real = files.connect

    def small(path, readonly=False):
        c = real(path, readonly)
        c.execute(f"PRAGMA max_page_count = {c.execute('PRAGMA page_count').fetchone()[0] + 2}")
        return c
    files.connect, saved = small, files.connect
    try:
        with pytest.raises(ProjectError, match="full"):
            import_corpus_to(project, a)
    finally:
        files.connect = saved
    assert _ids(project) == set()
    assert project.read_bytes() == before
