"""Test helper: small corpus folders in tmp (3 vtl utterances when ../shared exists, else synthetic)."""
from __future__ import annotations

import hashlib
import os
import shutil
import sqlite3
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("VISEMELAB_SHARED", REPO.parent / "shared"))
VTL = SHARED / "corpus" / "vtl-speaker-a"
VTL_IDS = ("A_s1_0000", "A_s1_0001", "A_s1_0002")

FEATURE_HEADER = "time,top_y,bottom_y,chin_y,left_x,right_x,width,roll"
MARKER_HEADER = ("frame,time,nose_x,nose_y,chin_x,chin_y,top_x,top_y,bottom_x,bottom_y,"
                 "left_x,left_y,right_x,right_y")
SYNTH_PHONES = [("sil", 0.30), ("h", 0.08), ("@", 0.06), ("l", 0.07), ("oU", 0.20), ("w", 0.08),
                ("3`", 0.15), ("l", 0.07), ("d", 0.09), ("sil", 0.30)]


def textgrid_text(phones: list[tuple[float, float, str]], xmax: float, words=()) -> str:
    """A long-format Praat TextGrid with a `phones` tier (and `words`) — written by hand."""
    def tier(name, rows):
        out = [f'    item [{tier.n}]:', '        class = "IntervalTier"', f'        name = "{name}"',
               '        xmin = 0', f'        xmax = {xmax}', f'        intervals: size = {len(rows)}']
        for i, (s, e, lab) in enumerate(rows, 1):
            out += [f'        intervals [{i}]:', f'            xmin = {s}', f'            xmax = {e}',
                    f'            text = "{lab}"']
        tier.n += 1
        return out
    tier.n = 1
    tiers = [("phones", phones)] + ([("words", list(words))] if words else [])
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', '', 'xmin = 0',
             f'xmax = {xmax}', 'tiers? <exists>', f'size = {len(tiers)}', 'item []:']
    for name, rows in tiers:
        lines += tier(name, rows)
    return "\n".join(lines) + "\n"


def write_synthetic_utterance(folder: Path, uid: str, seed: int = 0, fps: float = 25.0,
                              features: bool = True, markers: bool = True) -> None:
    """One synthetic utterance: TextGrid + markers.csv + features.csv (features from markers)."""
    rng = np.random.default_rng(seed)
    t = 0.0
    rows = []
    for lab, d in SYNTH_PHONES:
        d = round(d * (0.8 + 0.4 * rng.random()), 3)
        rows.append((round(t, 3), round(t + d, 3), lab))
        t += d
    xmax = rows[-1][1]
    n = int(np.floor(xmax * fps)) + 1
    times = np.arange(n) / fps
    open_ = 5 + 4 * np.sin(2 * np.pi * 3 * times + seed)
    nose = np.stack([320 + rng.normal(0, 0.2, n), 225 + rng.normal(0, 0.2, n)], 1)
    pts = {"nose": nose, "chin": nose + np.stack([0 * times, 80 + open_], 1),
           "top": nose + np.stack([0 * times, 30 + 0 * times], 1),
           "bottom": nose + np.stack([0 * times, 40 + open_], 1),
           "left": nose + np.stack([-38 + 0 * times, 36 + 0.3 * open_], 1),
           "right": nose + np.stack([37 + 0 * times, 36 + 0.3 * open_], 1)}
    (folder / f"{uid}.TextGrid").write_text(textgrid_text(rows, xmax), encoding="utf-8")
    if markers:
        lines = [MARKER_HEADER]
        for i in range(n):
            cells = [str(i), f"{times[i]:.4f}"]
            for m in ("nose", "chin", "top", "bottom", "left", "right"):
                cells += [f"{pts[m][i, 0]:.3f}", f"{pts[m][i, 1]:.3f}"]
            lines.append(",".join(cells))
        (folder / f"{uid}.markers.csv").write_text("\n".join(lines) + "\n")
    if features:
        rel = {m: pts[m] - nose for m in pts}
        width = np.hypot(*(pts["left"] - pts["right"]).T)
        roll = np.hypot(*(pts["bottom"] - pts["chin"]).T)
        cols = [rel["top"][:, 1], rel["bottom"][:, 1], rel["chin"][:, 1], rel["left"][:, 0],
                rel["right"][:, 0], width, roll]
        lines = [FEATURE_HEADER] + [",".join([f"{times[i]:.4f}"] + [f"{c[i]:.3f}" for c in cols])
                                    for i in range(n)]
        (folder / f"{uid}.features.csv").write_text("\n".join(lines) + "\n")


def make_corpus(folder: Path, n: int = 3) -> Path:
    """A small corpus folder: n vtl utterances (TextGrid + CSVs) if ../shared is there, else synthetic."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if VTL.exists() and n <= len(VTL_IDS):
        for uid in VTL_IDS[:n]:
            for suf in (".TextGrid", ".features.csv", ".markers.csv"):
                dst = folder / f"{uid}{suf}"
                shutil.copyfile(VTL / f"{uid}{suf}", dst)
                os.chmod(dst, 0o644)
    else:
        for k in range(n):
            write_synthetic_utterance(folder, f"S_{k:04d}", seed=k)
    return folder


def write_media(folder: Path, uid: str, video_ext: str = ".mp4", seconds: float = 2.0,
                fps: float = 25.0, audio: bool = True) -> None:
    """A small real video (grey frames) and a 16 kHz wav of `seconds`: import probes media."""
    import cv2
    import soundfile as sf
    fourcc = "mp4v" if video_ext == ".mp4" else "MJPG"
    w = cv2.VideoWriter(str(folder / f"{uid}{video_ext}"), cv2.VideoWriter_fourcc(*fourcc), fps,
                        (64, 48))
    for _ in range(int(seconds * fps)):
        w.write(np.full((48, 64, 3), 90, np.uint8))
    w.release()
    if audio:
        sf.write(str(folder / f"{uid}.wav"), np.full(int(seconds * 16000), 0.05), 16000)


def first_id(folder: Path) -> str:
    return sorted(p.name[:-len(".TextGrid")] for p in Path(folder).glob("*.TextGrid"))[0]


def rows_hash(path: Path) -> str:
    """A hash of every row of every table of an SQLite file (read-only), to prove it unchanged."""
    h = hashlib.sha256()
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        tables = [r[0] for r in con.execute(
            "SELECT name FROM sqlite_master WHERE type='table' ORDER BY name")]
        for t in tables:
            h.update(t.encode())
            for row in sorted(repr(r) for r in con.execute(f'SELECT * FROM "{t}"')):
                h.update(row.encode())
        h.update(repr(con.execute("PRAGMA user_version").fetchone()).encode())
    finally:
        con.close()
    return h.hexdigest()


def file_hash(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
