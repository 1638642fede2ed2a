"""A test folder: `abtest.json` (manifest), `trials.csv`, `stimuli/`, `raters.csv`, `responses.csv`.

The manifest records the conditions (model files and their SHA-256), the sentences, the stimulus
file of every (condition, sentence) and the seed. Stimulus names are hashes, so a rater who sees
a file name learns nothing about the condition.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import BadInput
from .design import Design, read_trials

SCHEMA = "visemelab.abtest"
VERSION = 1
MANIFEST = "abtest.json"
TRIALS = "trials.csv"
RESPONSES = "responses.csv"
RATERS = "raters.csv"
STIMULI = "stimuli"


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def stimulus_name(seed: int, condition: str, sentence: str, suffix: str = ".mp4") -> str:
    """A file name that does not reveal the condition: a salted hash of (condition, sentence)."""
    digest = hashlib.sha256(f"{seed}\x00{condition}\x00{sentence}".encode()).hexdigest()
    return f"{digest[:16]}{suffix}"


def is_test_folder(folder: str | Path) -> bool:
    """Whether the folder holds an A/B test (its manifest)."""
    return (Path(folder) / MANIFEST).is_file()


@dataclass
class AbTest:
    """An opened test folder: manifest, design and where each stimulus is."""

    folder: Path
    manifest: dict
    design: Design

    @property
    def conditions(self) -> list[str]:
        return [c["name"] for c in self.manifest["conditions"]]

    @property
    def responses_path(self) -> Path:
        return self.folder / RESPONSES

    @property
    def raters_path(self) -> Path:
        return self.folder / RATERS

    def stimulus(self, condition: str, sentence: str) -> Path:
        """The stimulus video of a condition saying a sentence (may be missing on disk)."""
        rel = self._stimuli.get((condition, sentence))
        if rel is None:
            raise BadInput(f"the manifest has no stimulus for one of the conditions on sentence "
                           f"{sentence}", file=str(self.folder / MANIFEST))
        return self.folder / rel

    def check_stimuli(self, trials) -> None:
        """Refuse a test whose stimulus videos for these trials are not all on disk."""
        missing = [str(self.stimulus(c, t.sentence)) for t in trials for c in (t.left, t.right)
                   if not self.stimulus(c, t.sentence).is_file()]
        if missing:
            raise BadInput(f"{len(missing)} stimulus file(s) are missing", file=missing[0],
                           hint="the test folder is incomplete; make it again")

    def __post_init__(self) -> None:
        self._stimuli = {(s["condition"], s["sentence"]): s["file"]
                         for s in self.manifest.get("stimuli", [])}

    @classmethod
    def open(cls, folder: str | Path, need_manifest: bool = True) -> "AbTest":
        """Open and check a test folder; BadInput saying why when it is not a test. Without
        `need_manifest` (analysis only) a folder with just trials.csv is a test too."""
        folder = Path(folder)
        if not folder.exists():
            raise BadInput("test folder not found", file=str(folder))
        if not folder.is_dir():
            raise BadInput("is a file, not a test folder", file=str(folder),
                           hint="give the folder made by `visemelab abtest make -o TEST_DIR`")
        mpath = folder / MANIFEST
        if not mpath.is_file():
            if not need_manifest and (folder / TRIALS).is_file():
                design = read_trials(folder / TRIALS)
                return cls(folder, {"schema": SCHEMA, "version": VERSION, "stimuli": [],
                                    "conditions": [{"name": c} for c in _first_seen(design)]},
                           design)
            raise BadInput(f"not an A/B test folder: it has no {MANIFEST}", file=str(folder),
                           hint="make one with `visemelab abtest make ... -o TEST_DIR`")
        manifest = read_manifest(mpath)
        design = read_trials(folder / TRIALS)
        known = {c["name"] for c in manifest["conditions"]}
        for i, t in enumerate(design.trials, start=2):
            for cond in (t.left, t.right):
                if cond not in known:
                    raise BadInput(f"condition {cond!r} is not in the manifest",
                                   file=str(folder / TRIALS), where=f"row {i}")
        return cls(folder, manifest, design)


def _first_seen(design: Design) -> list[str]:
    """The conditions in the order trials.csv first names them."""
    seen: dict[str, None] = {}
    for t in design.trials:
        seen.setdefault(t.left)
        seen.setdefault(t.right)
    return list(seen)


def read_manifest(path: Path) -> dict:
    """The manifest JSON, with the fields the test relies on checked."""
    from .csvcheck import read_text
    text = read_text(path, "test manifest")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BadInput(f"the test manifest is not valid JSON ({exc.msg})", file=str(path),
                       where=f"line {exc.lineno}") from None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        raise BadInput("not an A/B test manifest", file=str(path))
    if data.get("version") != VERSION:
        raise BadInput(f"test manifest version {data.get('version')!r} is not supported "
                       f"(this VisemeLab reads version {VERSION})", file=str(path))
    conds = data.get("conditions")
    if not isinstance(conds, list) or not all(isinstance(c, dict) and isinstance(c.get("name"), str)
                                              for c in conds):
        raise BadInput("the manifest's conditions are damaged", file=str(path))
    stim = data.get("stimuli", [])
    if not isinstance(stim, list) or not all(
            isinstance(s, dict) and all(isinstance(s.get(k), str)
                                        for k in ("condition", "sentence", "file"))
            for s in stim):
        raise BadInput("the manifest's stimuli are damaged", file=str(path))
    return data


def write_manifest(path: Path, data: dict) -> None:
    """Write the manifest atomically (sorted keys, indented)."""
    from ..fileio import atomic_write_text
    atomic_write_text(path, json.dumps(data, indent=1, sort_keys=True, ensure_ascii=False) + "\n")
