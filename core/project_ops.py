"""Project-level operations: import a corpus (all or nothing), build the viseme database, summarise."""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

from .errors import BadInput
from .importers.corpus import read_corpus
from .jobs import Job
from .model import SILENCE, Utterance
from .visemes import BuildReport, coverage
from .visemes import build_database as _build_db


@dataclass
class ImportReport:
    """What an import did: counts, problems (warnings), and how long reading and writing took."""

    folder: str
    n_utterances: int = 0
    n_phones: int = 0
    n_with_features: int = 0
    n_with_markers: int = 0
    n_with_video: int = 0
    n_with_audio: int = 0
    replaced: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    read_seconds: float = 0.0
    write_seconds: float = 0.0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _absolute(rel: str | None, folder: Path) -> str | None:
    """A media path relative to the corpus folder → absolute (the store makes it relative to
    the project's folder)."""
    if rel is None:
        return None
    p = Path(rel)
    return str(p if p.is_absolute() else Path(folder).resolve() / p)


def import_utterances(project, utterances: Sequence[Utterance], folder: str | Path,
                      replace_existing: bool = False, job: Job | None = None) -> list[str]:
    """Write utterances (media relative to `folder`) in ONE transaction; returns ids replaced."""
    job = job or Job()
    existing = {r.id for r in project.recordings()}
    clash = [u.recording.id for u in utterances if u.recording.id in existing]
    if clash and not replace_existing:
        raise BadInput(f"{len(clash)} recording(s) already in the project: "
                       f"{', '.join(clash[:8])}{' ...' if len(clash) > 8 else ''}",
                       file=str(project.path),
                       hint="re-import them with replace (visemelab import --replace), or "
                            "remove them first")
    ids = [u.recording.id for u in utterances]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise BadInput(f"duplicate utterance id(s) {dup}", file=str(folder))
    with project.transaction():
        for k, u in enumerate(utterances):
            job.step(k, len(utterances), f"writing {u.recording.id}")
            rec = replace(u.recording, video=_absolute(u.recording.video, Path(folder)),
                          audio=_absolute(u.recording.audio, Path(folder)))
            if rec.id in existing:
                project.remove_recording(rec.id)
            project.add_recording(rec)
            if u.alignment is not None:
                project.save_alignment(rec.id, u.alignment)
            if u.markers is not None:
                project.save_markers(rec.id, u.markers)
            if u.features is not None:
                project.save_features(rec.id, u.features)
    job.step(len(utterances), len(utterances), "written")
    return clash


def import_corpus(project, folder: str | Path, job: Job | None = None, phone_tier: str = "phones",
                  replace_existing: bool = False, alphabet: str = "xsampa") -> ImportReport:
    """Read and validate the whole corpus folder first, then write it all in one transaction:
    any bad input raises BadInput and leaves the project unchanged."""
    job = job or Job()
    folder = Path(folder)
    t0 = time.perf_counter()
    read = read_corpus(folder, phone_tier=phone_tier, strict=True, job=job, alphabet=alphabet)
    t1 = time.perf_counter()
    replaced = import_utterances(project, read.utterances, folder, replace_existing, job)
    return _report(folder, read, replaced, t1 - t0, time.perf_counter() - t1)


def import_corpus_to(path: str | Path, folder: str | Path, job: Job | None = None,
                     phone_tier: str = "phones", replace_existing: bool = False,
                     alphabet: str = "xsampa") -> ImportReport:
    """import_corpus into the project file at `path`, made if it does not exist.

    A new project appears only once its first import is written (an interrupted or refused
    first import leaves no file). When another process makes the project meanwhile, this import
    is added to that one; when it keeps the project busy too long, ProjectError says so.
    """
    from .store import Project, ProjectExists
    job = job or Job()
    path, folder = Path(path), Path(folder)
    t0 = time.perf_counter()
    read = read_corpus(folder, phone_tier=phone_tier, strict=True, job=job, alphabet=alphabet)
    t1 = time.perf_counter()
    replaced = None
    if not path.exists():
        try:
            with Project.creating(path) as project:
                replaced = import_utterances(project, read.utterances, folder, replace_existing,
                                             job)
        except ProjectExists:
            replaced = None           # made by another import meanwhile: add to it below
    if replaced is None:
        with Project.open(path) as project:
            project.verify()      # never add to a project with damaged rows
            replaced = import_utterances(project, read.utterances, folder, replace_existing, job)
    return _report(folder, read, replaced, t1 - t0, time.perf_counter() - t1)


def _report(folder: Path, read, replaced: list[str], read_s: float, write_s: float
            ) -> ImportReport:
    us = read.utterances
    return ImportReport(
        folder=str(folder), n_utterances=len(us),
        n_phones=sum(len(u.alignment.phones) for u in us if u.alignment is not None),
        n_with_features=sum(u.features is not None for u in us),
        n_with_markers=sum(u.markers is not None for u in us),
        n_with_video=sum(u.recording.video is not None for u in us),
        n_with_audio=sum(u.recording.audio is not None for u in us),
        replaced=replaced, problems=list(read.problems), read_seconds=read_s, write_seconds=write_s)


def build_database(project, channels: Sequence[str] | None = None, job: Job | None = None
                   ) -> BuildReport:
    """Build the dynamic-viseme database from every utterance of the project and store it."""
    data_version = project.versions()["data"]        # before reading: a later edit makes it stale
    utts = list(project.utterances())
    if not utts:
        raise BadInput("the project has no utterances", file=str(project.path),
                       hint="import a corpus first: visemelab import CORPUS_DIR --project P.vlab")
    db, report = _build_db(utts, tuple(channels) if channels else None, job=job)
    if not db.items:
        raise BadInput(f"no trivisemes could be built from {len(utts)} utterance(s) "
                       f"({report.skipped_missing_data} segments with missing data, "
                       f"{report.skipped_past_end} past the end, "
                       f"{len(report.utterances_without_data)} utterances without alignment or "
                       "features)", file=str(project.path))
    project.save_viseme_db(db, report.as_dict(), data_version=data_version)
    return report


def project_info(project) -> dict:
    """Counts of utterances, phones, trivisemes and channels, and the database's coverage."""
    from .phonetics import Inventory
    from .staleness import staleness
    recs = project.recordings()
    n_phones = 0
    n_aligned = 0
    for r in recs:
        al = project.load_alignment(r.id)
        if al is not None:
            n_aligned += 1
            n_phones += len(al.phones)
    db = project.load_viseme_db()
    first = project.load_features(recs[0].id) if recs else None
    info: dict = {
        "project": str(project.path),
        "utterances": len(recs),
        "aligned_utterances": n_aligned,
        "phones": n_phones,
        "trivisemes": len(db) if db is not None else 0,
        "channels": list(db.channels) if db is not None else [],
        "n_channels": len(db.channels) if db is not None else 0,
        "feature_channels": list(first.channels) if first is not None else [],
        "sources": sorted({r.source or "?" for r in recs}),
        "missing_media": [list(m) for m in project.missing_media()],
        "coverage": None,
        "stale": staleness(project).as_dict(),
    }
    if db is not None:
        inventory = Inventory.default().phones
        cov = coverage(db, inventory)
        info["coverage"] = cov.as_dict()
        # phones are speech sounds: silence is counted apart, as the GUI's database panel does
        info["n_distinct_phones"] = len([p for p in cov.phone_counts if p != SILENCE])
        info["n_inventory_phones"] = len([p for p in set(inventory) if p != SILENCE])
        info["silence_tokens"] = int(cov.phone_counts.get(SILENCE, 0))
        info["n_distinct_triphones"] = len(cov.triphone_counts)
    return info
