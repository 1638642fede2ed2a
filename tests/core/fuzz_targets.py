"""Fuzz targets shared by tests/core/test_fuzz.py (bounded, in CI) and benchmarks/fuzz.py (10,000
examples per reader): a hypothesis strategy of hostile inputs per reader, and a check that the
reader either accepts the input (giving sane values) or refuses it with BadInput/ProjectError.

Anything else a reader raises is an unexpected exception: a bug.
"""
from __future__ import annotations

import json
import math
import shutil
import sqlite3
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
from hypothesis import strategies as st

from core.checks import MAX_TIME_S
from core.errors import BadInput, ProjectError

NUMBERS = ["0", "1", "0.5", "-0", "-1", "nan", "NaN", "inf", "-inf", "Infinity", "1e300", "1e309",
           "1e-400", "1e99999999", "1_0", "\u0661\u0662", "\uff11", "0x10", "", " ", "1e", ".",
           "+.5", "1.5e3", "9" * 400, "٣.٥", "1,5", "--1", "1e-05", "3000000"]
TEXTS = ["", "a", "sil", "D", "\"", "\"\"", "x" * 200, "\u0000", "\ud800", "é", "\n", "a\nb",
         "<p:>", "ð", "\u202e", "𝔸"]


def tokens(choices: list[str]) -> st.SearchStrategy[str]:
    """A hostile token, a random float's repr, or random text."""
    return st.one_of(st.sampled_from(choices),
                     st.floats(allow_nan=True, allow_infinity=True).map(repr),
                     st.integers(-10**30, 10**30).map(str), st.text(max_size=12))


def _mutate(text: str, data: st.DataObject) -> str:
    """Drop, duplicate, swap or overwrite a few lines of `text`."""
    lines = text.split("\n")
    for _ in range(data.draw(st.integers(0, 3), label="n_mutations")):
        if not lines:
            break
        i = data.draw(st.integers(0, len(lines) - 1), label="line")
        op = data.draw(st.sampled_from(["drop", "dup", "swap", "junk"]), label="op")
        if op == "drop":
            del lines[i]
        elif op == "dup":
            lines.insert(i, lines[i])
        elif op == "swap" and len(lines) > 1:
            j = data.draw(st.integers(0, len(lines) - 1), label="other")
            lines[i], lines[j] = lines[j], lines[i]
        else:
            lines[i] = data.draw(st.text(max_size=30), label="junk")
    return "\n".join(lines)


# ---------------------------------------------------------------- the TextGrid reader

_TG_HEAD = ('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = {x0}\nxmax = {x1}\n'
            'tiers? <exists>\nsize = {n}\nitem []:\n')
_TIER = ('    item [{k}]:\n        class = "IntervalTier"\n        name = "{name}"\n'
         '        xmin = {x0}\n        xmax = {x1}\n        intervals: size = {m}\n')
_IV = ('        intervals [{i}]:\n            xmin = {a}\n            xmax = {b}\n'
       '            text = "{lab}"\n')


@st.composite
def textgrids(draw) -> bytes:
    """A long-format TextGrid whose numbers, labels and lines are fuzzed."""
    num = tokens(NUMBERS)
    tiers = []
    names = draw(st.lists(st.sampled_from(["phones", "words", "x", ""]), min_size=1, max_size=3))
    for k, name in enumerate(names, 1):
        ivs = [_IV.format(i=i, a=draw(num), b=draw(num),
                          lab=draw(st.one_of(st.sampled_from(TEXTS), st.text(max_size=8)))
                          .replace('"', '""'))
               for i in range(1, draw(st.integers(0, 4)) + 1)]
        tiers.append(_TIER.format(k=k, name=name, x0=draw(num), x1=draw(num), m=len(ivs))
                     + "".join(ivs))
    text = _TG_HEAD.format(x0=draw(num), x1=draw(num), n=len(tiers)) + "".join(tiers)
    text = _mutate(text, draw(st.data()))
    enc = draw(st.sampled_from(["utf-8", "utf-16", "utf-8-sig", "latin-1"]))
    return text.encode(enc, errors="surrogatepass" if enc.startswith("utf") else "replace")


def check_textgrid(data: bytes, tmp: Path) -> None:
    from core.textgrid_io import read_alignment, read_textgrid, validate_textgrid
    p = tmp / "f.TextGrid"
    p.write_bytes(data)
    assert isinstance(validate_textgrid(p), list)          # never raises
    try:
        grid = read_textgrid(p)
    except BadInput:
        return
    for t in grid.tiers:
        for e in t.entries:
            assert all(math.isfinite(v) and 0 <= v <= MAX_TIME_S for v in e[:-1]), e
    try:
        read_alignment(p)
    except BadInput:
        pass


# ---------------------------------------------------------------- CSV readers

@st.composite
def csv_files(draw, header: tuple[str, ...]) -> bytes:
    """A CSV of `header` (maybe shuffled or cut) with fuzzed cells, lines and encoding."""
    cols = list(header)
    if draw(st.booleans()):
        cols = draw(st.permutations(cols))
    if draw(st.integers(0, 9)) == 0:
        cols = cols[:draw(st.integers(0, len(cols)))]
    n = draw(st.integers(0, 5))
    cell = tokens(NUMBERS)
    rows = [",".join(cols)]
    for r in range(n):
        if draw(st.booleans()):
            rows.append(",".join([str(r)] + [f"{0.04 * r:.2f}"] + [draw(cell) for _ in cols[2:]]))
        else:
            rows.append(",".join(draw(cell) for _ in cols))
    text = _mutate("\n".join(rows) + "\n", draw(st.data()))
    prefix = draw(st.sampled_from([b"", b"\xef\xbb\xbf", b"\xff\xfe"]))
    return prefix + text.encode("utf-8", errors="surrogatepass")


def _sane_times(times: np.ndarray) -> None:
    t = np.asarray(times, dtype=float)
    assert np.isfinite(t[~np.isnan(t)]).all() and (np.abs(t[~np.isnan(t)]) <= MAX_TIME_S).all()


def check_features_csv(data: bytes, tmp: Path) -> None:
    from core.importers.csvio import frame_rate, read_features_csv
    p = tmp / "u.features.csv"
    p.write_bytes(data)
    try:
        ft = read_features_csv(p)
        _sane_times(ft.times)
        assert ft.values.shape == (len(ft.times), len(ft.channels))
        assert not np.isinf(ft.values).any()
        frame_rate(ft.times, file=p)
    except BadInput:
        pass


def check_markers_csv(data: bytes, tmp: Path) -> None:
    from core.importers.csvio import read_markers_csv
    p = tmp / "u.markers.csv"
    p.write_bytes(data)
    try:
        _sane_times(read_markers_csv(p).times)
    except BadInput:
        pass


def check_track_csv(data: bytes, tmp: Path) -> None:
    from core.tracking.csvio import read_track_csv
    p = tmp / "t.csv"
    p.write_bytes(data)
    try:
        read_track_csv(p)
    except BadInput:
        pass


@st.composite
def lab_files(draw) -> bytes:
    """A `.lab` file (start end label per line, or the xlabel layout) with fuzzed fields."""
    num = tokens(NUMBERS)
    lines = [" ".join([draw(num), draw(num), draw(st.sampled_from(TEXTS[:6] + ["sil", "aa"]))])
             for _ in range(draw(st.integers(0, 5)))]
    if draw(st.booleans()):
        lines = ["signal x", "#"] + [f"{draw(num)} 121 {draw(st.sampled_from(['aa', 'h#', '']))}"
                                     for _ in range(draw(st.integers(0, 4)))]
    return _mutate("\n".join(lines) + "\n", draw(st.data())).encode("utf-8", "surrogatepass")


def check_lab(data: bytes, tmp: Path) -> None:
    from core.importers.labels import make_alignment, read_lab
    p = tmp / "u.lab"
    p.write_bytes(data)
    try:
        make_alignment(read_lab(p), None, "arpabet", str(p))
    except BadInput:
        pass


# ---------------------------------------------------------------- model JSON and shape-key map

def _jsonable_mutations(draw, value: Any, depth: int = 0) -> Any:
    """`value` with a few of its leaves replaced by hostile JSON values."""
    hostile = st.one_of(st.sampled_from([None, True, -1, 0, 1e308, "", "x", [], {}, [1, 2], 2**70,
                                         float("nan"), float("inf")]),
                        st.floats(), st.text(max_size=6))
    if isinstance(value, dict) and value:
        keys = sorted(value)
        out = dict(value)
        for _ in range(draw(st.integers(0, 2))):
            k = draw(st.sampled_from(keys))
            if draw(st.integers(0, 3)) == 0:
                out.pop(k, None)
            elif depth < 6 and isinstance(out.get(k), (dict, list)) and draw(st.booleans()):
                out[k] = _jsonable_mutations(draw, out[k], depth + 1)
            else:
                out[k] = draw(hostile)
        return out
    if isinstance(value, list) and value:
        out = list(value)
        i = draw(st.integers(0, len(out) - 1))
        if depth < 6 and isinstance(out[i], (dict, list)) and draw(st.booleans()):
            out[i] = _jsonable_mutations(draw, out[i], depth + 1)
        else:
            out[i] = draw(hostile)
        return out
    return draw(hostile)


@st.composite
def mutated_json(draw, base_text: str) -> bytes:
    """The JSON `base_text` with values replaced, or its text cut or spliced."""
    base = json.loads(base_text)
    how = draw(st.sampled_from(["values", "values", "values", "cut", "bytes"]))
    if how == "values":
        return json.dumps(_jsonable_mutations(draw, base)).encode()
    raw = base_text.encode()
    if how == "cut":
        return raw[:draw(st.integers(0, len(raw)))]
    i = draw(st.integers(0, len(raw)))
    return raw[:i] + draw(st.binary(max_size=8)) + raw[i:]


def check_model_json(data: bytes, tmp: Path) -> None:
    from core.trees import Model
    try:
        model = Model.from_json(data)
    except BadInput:
        return
    model.predict([("sil", "a", "sil")])


def check_shapekey_map(data: bytes, tmp: Path) -> None:
    from core.export import ShapeKeyMap
    p = tmp / "map.json"
    p.write_bytes(data)
    try:
        ShapeKeyMap.load(p)
    except BadInput:
        pass


# ---------------------------------------------------------------- tampered projects

SQL_VALUES = st.one_of(
    st.none(), st.booleans().map(int), st.integers(-2**63, 2**63 - 1),
    st.floats(allow_nan=False), st.sampled_from([float("inf"), float("-inf"), 1e300, -0.0]),
    st.text(max_size=20), st.binary(max_size=40),
    st.sampled_from(["[]", "{}", "[\"a\"]", "{\"a\": 1}", "[[0, 1, \"a\"]]", "nan", "[1e999]"]))


@st.composite
def row_edits(draw, columns: list[tuple[str, str]]) -> tuple[str, str, Any]:
    """(table, column, value) for one cell of the fixture project to overwrite."""
    table, column = draw(st.sampled_from(columns))
    return table, column, draw(SQL_VALUES)


def project_columns(path: Path) -> list[tuple[str, str]]:
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")]
        return [(t, r[1]) for t in tables if t != "meta"
                for r in con.execute(f"PRAGMA table_info('{t}')")
                if con.execute(f"SELECT count(*) FROM '{t}'").fetchone()[0]]
    finally:
        con.close()


def check_project_edit(edit: tuple[str, str, Any], tmp: Path, good: Path) -> None:
    """Overwrite one cell of a copy of `good`; opening, verifying and reading it all must either
    work or raise ProjectError/BadInput, and a refused file stays byte-identical."""
    from core.store import Project
    table, column, value = edit
    path = tmp / "p.vlab"
    shutil.copy(good, path)
    con = sqlite3.connect(path, isolation_level=None)
    try:
        con.execute("PRAGMA foreign_keys = OFF")
        try:
            con.execute(f"UPDATE '{table}' SET '{column}' = ? WHERE rowid IN (SELECT rowid FROM "
                        f"'{table}' LIMIT 1)", (value,))
        except sqlite3.OperationalError:      # a WITHOUT ROWID table
            con.execute(f"UPDATE '{table}' SET '{column}' = ?", (value,))
        except sqlite3.IntegrityError:        # NOT NULL, CHECK or a key clash: not writable
            return
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    except sqlite3.IntegrityError:
        return
    finally:
        con.close()
    before = path.read_bytes()
    try:
        with Project.open(path) as p:
            p.verify()
            list(p.utterances())
            p.load_viseme_db()
            p.missing_media()
            for r in p.recordings():
                for kind in ("video", "audio"):
                    try:
                        p.media_path(r.id, kind)
                    except BadInput:
                        pass
    except (BadInput, ProjectError):
        assert path.read_bytes() == before


@dataclass
class Target:
    """One reader to fuzz: its strategy and the check of one example."""

    name: str
    strategy: Callable[[], st.SearchStrategy]
    check: Callable[[Any, Path], None]


def targets(model_json: str, map_json: str, project: Path | None = None) -> list[Target]:
    """Every fuzz target; the model and map JSON texts are the seeds for mutation."""
    from core.importers.csvio import FEATURE_HEADER, MARKER_HEADER
    out = [
        Target("textgrid", textgrids, check_textgrid),
        Target("features-csv", lambda: csv_files(FEATURE_HEADER), check_features_csv),
        Target("markers-csv", lambda: csv_files(MARKER_HEADER), check_markers_csv),
        Target("track-csv", lambda: csv_files(MARKER_HEADER), check_track_csv),
        Target("lab", lab_files, check_lab),
        Target("model-json", lambda: mutated_json(model_json), check_model_json),
        Target("shapekey-map", lambda: mutated_json(map_json), check_shapekey_map),
    ]
    if project is not None:
        cols = project_columns(project)
        out.append(Target("project-rows", lambda: row_edits(cols),
                          lambda e, tmp: check_project_edit(e, tmp, project)))
    return out


def scratch() -> Path:
    return Path(tempfile.mkdtemp(prefix="vlab-fuzz-"))
