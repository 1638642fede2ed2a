"""Where utterances come from: a `.vlab` project or a corpus folder, behind one call."""
from __future__ import annotations

from pathlib import Path
from typing import Literal

from .errors import BadInput
from .jobs import Job
from .model import Utterance


def load_utterances(path: str | Path, job: Job | None = None,
                    kind: Literal["project", "corpus"] | None = None) -> list[Utterance]:
    """Every utterance of a `.vlab` project (path is a file) or of a corpus folder (a directory).

    `kind` says which the user named (e.g. --project), so the other is refused by name.
    """
    p = Path(path)
    if kind == "project" and p.is_dir():
        raise BadInput("is a folder, not a project file (a project is one .vlab file)", file=p,
                       hint="give the .vlab file, or the folder as a CORPUS_DIR")
    if kind == "corpus" and p.is_file():
        raise BadInput("is a file, not a corpus folder", file=p,
                       hint="give a .vlab project with --project" if p.suffix == ".vlab" else
                       "a corpus is a folder of <id>.TextGrid + CSV files")
    if p.is_dir():
        from .importers.corpus import read_corpus
        return read_corpus(p, job=job).utterances
    if not p.exists():
        raise BadInput("no such project file or corpus folder", file=p,
                       hint="give a .vlab project or a folder of <id>.TextGrid + CSV files")
    from .store import Project
    with Project.open(p) as project:
        utts = []
        recs = project.recordings()
        for k, u in enumerate(project.utterances()):
            if job is not None:
                job.step(k, len(recs), f"loading {u.recording.id}")
            utts.append(u)
    if job is not None:
        job.step(len(utts), len(utts), f"loaded {len(utts)} utterances")
    return utts
