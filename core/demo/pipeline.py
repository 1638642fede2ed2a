"""The headless demo pipeline (the README's main job): corpus → project → database → report.

Stages that need a module another part of VisemeLab provides (trees, evaluation, tracking) are
skipped with a line in the report while that module is not available; a stage that fails is
reported as FAILED and makes the run's `ok` false.
"""
from __future__ import annotations

import contextlib
import json
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import BadInput, Cancelled
from ..jobs import Job
from .corpus import GENERATOR, generate_corpus, is_demo_corpus

REPORT_GENERATOR = "visemelab demo-run"
ALGORITHMS = ("best", "md-cart", "km-cart", "ss-cart", "dtr", "static")
"""What the demo trains: the recommended model, the thesis's three trees, the two baselines."""
CORPUS_SUBDIR = "corpus"
PROJECT_NAME = "demo.vlab"


@dataclass
class Stage:
    """One step of the run: ok, skipped (with the reason) or failed (with the error)."""

    name: str
    status: str = "ok"                      # "ok" | "skipped" | "failed"
    seconds: float = 0.0
    note: str = ""
    data: dict = field(default_factory=dict)


@dataclass
class RunReport:
    """Everything the demo run did, for report.md / report.json."""

    out_dir: str
    corpus_dir: str
    project: str
    stages: list[Stage] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return all(s.status != "failed" for s in self.stages)

    def stage(self, name: str) -> Stage | None:
        return next((s for s in self.stages if s.name == name), None)

    def as_dict(self) -> dict:
        return {"generator": REPORT_GENERATOR, "out_dir": self.out_dir,
                "corpus_dir": self.corpus_dir, "project": self.project, "ok": self.ok,
                "seconds": round(self.seconds, 2),
                "stages": [{"name": s.name, "status": s.status, "seconds": round(s.seconds, 2),
                            "note": s.note, "data": s.data} for s in self.stages]}


def is_run_folder(folder: str | Path) -> bool:
    """Whether `folder` is (only) a previous demo-run output, so it may be written again."""
    f = Path(folder)
    if not f.exists():
        return True
    if not f.is_dir():
        return False
    allowed = {CORPUS_SUBDIR, PROJECT_NAME, "report.md", "report.json"}
    for p in f.iterdir():
        if p.name.startswith(PROJECT_NAME) or p.name in allowed or p.name.startswith(".report"):
            continue
        return False
    corpus = f / CORPUS_SUBDIR
    return not corpus.exists() or is_demo_corpus(corpus) or not any(corpus.iterdir())


@contextlib.contextmanager
def _stage(report: RunReport, name: str, optional: bool = False):
    """Run one stage: a required stage lets every error through, an optional one records it."""
    st = Stage(name)
    report.stages.append(st)
    t0 = time.perf_counter()
    try:
        yield st
    except _Skip as exc:
        st.status, st.note = "skipped", str(exc)
    except Cancelled:
        raise
    except BadInput as exc:
        st.seconds = time.perf_counter() - t0
        if not optional:
            raise
        st.status, st.note = "failed", str(exc)
    except Exception as exc:  # a bug in a later stage must not hide the earlier results
        st.seconds = time.perf_counter() - t0
        if not optional:
            raise
        st.status, st.note = "failed", f"{type(exc).__name__}: {exc}"
        st.data["traceback"] = traceback.format_exc(limit=6)
    st.seconds = time.perf_counter() - t0


class _Skip(Exception):
    """A stage cannot run (a module is not available yet, or too little data)."""


def _need(module: str, attr: str):
    import importlib
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        raise _Skip(f"skipped: {module} is not available yet ({exc})") from None
    if not hasattr(mod, attr):
        raise _Skip(f"skipped: {module}.{attr} is not available yet")
    return getattr(mod, attr)


def _corpus_args_match(corpus: Path, n: int, seed: int, size, codec: str, audio: bool) -> bool:
    try:
        meta = json.loads((corpus / "corpus.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    a = meta.get("args", {}) if isinstance(meta, dict) else {}
    return (meta.get("generator") == GENERATOR and a.get("n_utterances") == n
            and a.get("seed") == seed and list(a.get("size", [])) == list(size)
            and a.get("codec") == codec and a.get("with_audio") == audio)


def _reusable_project(proj_path: Path, corpus: Path) -> bool:
    """Whether OUT/demo.vlab opens and holds exactly the recordings of the corpus in OUT/corpus."""
    from ..store import Project
    try:
        meta = json.loads((corpus / "corpus.json").read_text(encoding="utf-8"))
        with Project.open(proj_path) as p:
            return sorted(r.id for r in p.recordings()) == sorted(
                u["id"] for u in meta["utterances"])
    except Exception:  # unusable, or not from this corpus: not ours to reuse
        return False


def run_pipeline(out_dir: str | Path, n_utterances: int = 8, seed: int = 0, size=(640, 480),
                 codec: str = "MJPG", with_audio: bool = True, build_only: bool = False,
                 job: Job | None = None, replace_project: bool = False) -> RunReport:
    """Generate (or reuse) the demo corpus in OUT/corpus, import it into OUT/demo.vlab, build the
    database; unless build_only, train and evaluate the trees and check the tracker too.

    An existing OUT/demo.vlab that cannot be reused (other settings, other recordings, or not
    openable) may hold the user's edits: it is replaced only with replace_project, else BadInput
    before anything is written.
    """
    from ..project_ops import build_database, import_corpus, project_info
    from ..store import Project
    job = job or Job()
    out = Path(out_dir)
    corpus = out / CORPUS_SUBDIR
    proj_path = out / PROJECT_NAME
    report = RunReport(str(out), str(corpus), str(proj_path))
    t_start = time.perf_counter()
    if proj_path.exists() and not replace_project and not (
            _corpus_args_match(corpus, n_utterances, seed, size, codec, with_audio)
            and _reusable_project(proj_path, corpus)):
        raise BadInput("the folder holds a project from an earlier run with other settings (or "
                       "one that does not open); it may hold your edits, so nothing was written",
                       file=proj_path, hint="pass --force to replace it, or choose another --out")
    from ..fileio import ensure_folder
    ensure_folder(out, "output folder")

    with _stage(report, "corpus") as st:
        reuse = _corpus_args_match(corpus, n_utterances, seed, size, codec, with_audio)
        if not reuse:
            generate_corpus(corpus, n_utterances, seed, size, 25, codec, with_audio, job=job)
        meta = json.loads((corpus / "corpus.json").read_text(encoding="utf-8"))
        st.note = "reused the corpus of a previous run" if reuse else "generated"
        st.data = _corpus_summary(meta)

    with _stage(report, "import") as st:
        fresh = not reuse or not proj_path.exists()
        if not fresh:
            try:
                with Project.open(proj_path) as p:
                    fresh = sorted(r.id for r in p.recordings()) != sorted(
                        u["id"] for u in meta["utterances"])
            except Exception:  # unusable leftover: rebuilt from the corpus below
                fresh = True
        if fresh:
            for f in out.glob(PROJECT_NAME + "*"):
                f.unlink()
            with Project.create(proj_path) as p:
                rep = import_corpus(p, corpus, job=job)
            st.note = "imported into a new project"
            st.data = {"utterances": rep.n_utterances, "phones": rep.n_phones,
                       "with_video": rep.n_with_video, "with_audio": rep.n_with_audio,
                       "problems": rep.problems[:20], "read_s": round(rep.read_seconds, 3),
                       "write_s": round(rep.write_seconds, 3)}
        else:
            st.note = "reused the project of a previous run (same corpus)"

    with _stage(report, "database") as st:
        with Project.open(proj_path) as p:
            b = build_database(p, job=job)
            info = project_info(p)
        cov = info.get("coverage") or {}
        st.data = {"utterances": b.n_utterances, "phones": b.n_phones,
                   "trivisemes": b.n_trivisemes, "channels": info.get("channels", []),
                   "skipped_missing_data": b.skipped_missing_data,
                   "skipped_past_end": b.skipped_past_end,
                   "distinct_phones": info.get("n_distinct_phones"),
                   "distinct_triphones": info.get("n_distinct_triphones"),
                   "unseen_phones": cov.get("unseen_phones", [])}

    if not build_only:
        with _stage(report, "trees", optional=True) as st:
            _trees_stage(st, proj_path, job)
        with _stage(report, "tracking", optional=True) as st:
            _tracking_stage(st, corpus, meta, job)
    report.seconds = time.perf_counter() - t_start
    return report


def _corpus_summary(meta: dict) -> dict:
    utts = meta.get("utterances", [])
    phones = [p for u in utts for p in u["phones"].split()]
    return {"utterances": len(utts), "duration_s": meta.get("total_duration_s"),
            "frames": sum(u["n_frames"] for u in utts), "phones": len(phones),
            "distinct_phones": len(set(phones)), "audio": meta.get("audio"),
            "frame_size": meta.get("frame_size"), "fps": meta.get("fps"),
            "occlusions": sum(len(u["events"]["occlusions"]) for u in utts),
            "flicker": sum(len(u["events"]["flicker"]) for u in utts),
            "example": utts[0]["text"] if utts else ""}


def split_ids(ids: list[str]) -> tuple[list[str], list[str]]:
    """Train / test split of the demo: every fourth utterance is held out (at least one)."""
    test = ids[3::4] or ids[-1:]
    return [i for i in ids if i not in test], test


def _trees_stage(st: Stage, proj_path: Path, job: Job) -> None:
    """Train `best`, the thesis's trees and the two baselines (DecisionTreeRegressor, static
    viseme) on the same training list and score them on the same held-out list."""
    from ..staleness import stamp_model_meta
    from ..store import Project
    _need("core.phonetics", "question_set")   # the trees ask its questions
    models = _need("core.models", "train_model")
    evaluate = _need("core.evaluation", "evaluate")
    from ..models import BEST, label, model_text
    from ..models.workflow import project_groups, split_ids as repeat_safe_split
    with Project.open(proj_path) as p:
        db, db_version = p.load_viseme_db_versioned()
        if db is None or len(db) == 0:
            raise _Skip("skipped: the database is empty")
        ids = db.utterance_ids()
        if len(ids) < 2:
            raise _Skip("skipped: needs at least 2 utterances (train and test)")
        train_ids, test_ids = split_ids(ids)
        groups = project_groups(p)
        if any(groups.get(a) == groups.get(b) for a in train_ids for b in test_ids):
            train_ids, test_ids = repeat_safe_split(ids, 0.25, 0, groups)
        train_utts = [p.utterance(i) for i in train_ids]
        test_utts = [p.utterance(i) for i in test_ids]
        rows = {}
        for alg in ALGORITHMS:
            family = BEST if alg == "best" else alg
            model = models(family, train_utts, db=db.subset(train_ids), job=job,
                           database_version=db_version)
            p.save_model(f"demo-{alg}", model_text(model),
                         stamp_model_meta({"algorithm": family, "requested": alg,
                                           "train": train_ids, "source": REPORT_GENERATOR},
                                          db_version))
            res = evaluate(model, test_utts, label=alg, job=job)
            p.save_evaluation(f"demo-{alg}", res.as_dict())
            rmse = res.channel_mean("rmse")
            trees = getattr(model, "trees", None)
            leaves = sum(len(t.leaves) for t in trees) if trees else None
            rows[alg] = {"label": label(alg), "rmse": {c: _r(v) for c, v in zip(res.channels, rmse)},
                         "mean_rmse": _r(res.mean("rmse")), "mean_r": _r(res.mean("r")),
                         "mean_uai": _r(res.mean("uai")), "leaves": leaves,
                         "baseline": alg in ("dtr", "static")}
        peer = rows.get("dtr", {}).get("mean_rmse")
        for row in rows.values():
            row["x_dtr"] = _r(row["mean_rmse"] / peer) if peer and row["mean_rmse"] else None
        st.data = {"train": train_ids, "test": test_ids, "channels": list(db.channels),
                   "models": rows, "protocol": "thesis"}
        st.note = (f"trained on {len(train_ids)} utterances, evaluated on {len(test_ids)} "
                   "(thesis protocol); baselines: DecisionTreeRegressor and the static viseme")


def _r(v) -> float | None:
    v = float(v)
    return None if not np.isfinite(v) else round(v, 3)


def _tracking_stage(st: Stage, corpus: Path, meta: dict, job: Job) -> None:
    track_video = _need("core.tracking", "track_video")
    from ..importers.csvio import read_markers_csv
    utts = meta.get("utterances", [])
    if not utts:
        raise _Skip("skipped: no utterances")
    u = utts[-1]
    video = corpus / u["video"]["file"]
    truth = read_markers_csv(corpus / f"{u['id']}.markers.csv")
    result = track_video(video, job=job)
    track = result.track
    n = min(track.n_frames, truth.n_frames)
    idx = [track.markers.index(m) for m in truth.markers]
    d = np.hypot(*(track.xy[:n, idx] - truth.xy[:n]).transpose(2, 0, 1))
    ok = np.isfinite(d)
    if not ok.any():
        raise BadInput("the tracker found no marker in the demo video", file=video)
    per_marker = {m: _r(np.median(d[:, j][ok[:, j]])) if ok[:, j].any() else None
                  for j, m in enumerate(truth.markers)}
    st.data = {"video": video.name, "frames": int(n), "median_px": _r(np.median(d[ok])),
               "p95_px": _r(np.percentile(d[ok], 95)), "missing_points": int((~ok).sum()),
               "per_marker_median_px": per_marker,
               "occlusions": u["events"]["occlusions"]}
    st.note = f"tracked {video.name} without help, compared with its markers.csv"


# ---------------------------------------------------------------------------------------------
# report

def report_markdown(rep: RunReport) -> str:
    """The report as Markdown."""
    lines = ["# VisemeLab demo run", "",
             f"Output folder `{rep.out_dir}`; corpus `{rep.corpus_dir}`; project `{rep.project}`.",
             f"Finished in {rep.seconds:.1f} s; "
             + ("every stage that ran succeeded." if rep.ok else "**some stages FAILED** (below)."),
             ""]
    for st in rep.stages:
        lines.append(f"## {st.name.capitalize()}  ({st.status}, {st.seconds:.2f} s)")
        if st.note:
            lines.append(st.note if st.status != "failed" else f"FAILED: {st.note}")
        lines.append("")
        body = _SECTIONS.get(st.name)
        if body is not None and st.status == "ok":
            lines.extend(body(st.data))
            lines.append("")
        if st.status == "failed" and "traceback" in st.data:
            lines += ["```", st.data["traceback"].rstrip(), "```", ""]
    return "\n".join(lines).rstrip() + "\n"


def _md_corpus(d: dict) -> list[str]:
    return ["| utterances | duration (s) | frames | phones | distinct phones | occlusions | flicker |",
            "|---|---|---|---|---|---|---|",
            f"| {d['utterances']} | {d['duration_s']} | {d['frames']} | {d['phones']} | "
            f"{d['distinct_phones']} | {d['occlusions']} | {d['flicker']} |", "",
            f"Video {d['frame_size'][0]}×{d['frame_size'][1]} at {d['fps']:g} fps; audio: {d['audio']}.",
            f"Example sentence: “{d['example']}”"]


def _md_import(d: dict) -> list[str]:
    if not d:
        return []
    out = [f"{d['utterances']} utterances, {d['phones']} phones ({d['with_video']} with video, "
           f"{d['with_audio']} with audio); read {d['read_s']} s, written {d['write_s']} s."]
    out += [f"- warning: {p}" for p in d.get("problems", [])]
    return out


def _md_database(d: dict) -> list[str]:
    unseen = d.get("unseen_phones") or []
    return [f"{d['trivisemes']} trivisemes from {d['utterances']} utterances ({d['phones']} phones), "
            f"channels {', '.join(d['channels'])}.",
            f"Coverage: {d['distinct_phones']} distinct phones, {d['distinct_triphones']} distinct "
            f"triphones; {len(unseen)} inventory phones unseen"
            + (f" ({' '.join(unseen[:30])}{' …' if len(unseen) > 30 else ''})." if unseen else "."),
            f"Left out: {d['skipped_missing_data']} segments with missing data, "
            f"{d['skipped_past_end']} past the end of their track."]


def _md_trees(d: dict) -> list[str]:
    chans = d["channels"]
    out = [f"Test utterances: {', '.join(d['test'])} ({d.get('protocol', 'thesis')} protocol). "
           "RMSE (pixels) per channel; × DTR = mean RMSE over DecisionTreeRegressor's "
           "(the baselines are marked):", "",
           "| model | " + " | ".join(chans) + " | mean | × DTR | r | UAI | leaves |",
           "|---" * (len(chans) + 6) + "|"]
    for alg, row in d["models"].items():
        cells = [_fmt(row["rmse"].get(c)) for c in chans]
        name = row.get("label", alg)
        if row.get("baseline") and "baseline" not in name:
            name += " *(baseline)*"
        leaves = "–" if row.get("leaves") is None else str(row["leaves"])
        out.append(f"| {name} | " + " | ".join(cells) +
                   f" | {_fmt(row['mean_rmse'])} | {_fmt(row.get('x_dtr'))} | "
                   f"{_fmt(row['mean_r'])} | {_fmt(row.get('mean_uai'))} | {leaves} |")
    return out


def _md_tracking(d: dict) -> list[str]:
    pm = d["per_marker_median_px"]
    return [f"{d['video']}: {d['frames']} frames; error vs ground truth: median {_fmt(d['median_px'])} px, "
            f"95th percentile {_fmt(d['p95_px'])} px; {d['missing_points']} points not tracked.",
            "Median per marker: " + ", ".join(f"{m} {_fmt(v)}" for m, v in pm.items()) + " px."]


def _fmt(v) -> str:
    return "–" if v is None else f"{v:.2f}"


_SECTIONS = {"corpus": _md_corpus, "import": _md_import, "database": _md_database,
             "trees": _md_trees, "tracking": _md_tracking}


def write_report(rep: RunReport) -> tuple[Path, Path]:
    """Write OUT/report.md and OUT/report.json; returns their paths."""
    out = Path(rep.out_dir)
    md, js = out / "report.md", out / "report.json"
    md.write_text(report_markdown(rep), encoding="utf-8")
    js.write_text(json.dumps(rep.as_dict(), indent=1) + "\n", encoding="utf-8")
    return md, js


def summary_lines(rep: RunReport) -> list[str]:
    """A few lines for the terminal."""
    out = []
    c, db = rep.stage("corpus"), rep.stage("database")
    if c is not None and c.status == "ok":
        out.append(f"corpus: {c.data['utterances']} utterances, {c.data['duration_s']} s ({c.note})")
    if db is not None and db.status == "ok":
        out.append(f"database: {db.data['trivisemes']} trivisemes, {len(db.data['channels'])} "
                   f"channels, {db.data['distinct_phones']} distinct phones")
    for name in ("trees", "tracking"):
        st = rep.stage(name)
        if st is None:
            continue
        if st.status == "ok" and name == "trees":
            best = min(st.data["models"].items(),
                       key=lambda kv: kv[1]["mean_rmse"] if kv[1]["mean_rmse"] is not None else 1e9)
            out.append("models: mean RMSE " + ", ".join(
                f"{a} {_fmt(r['mean_rmse'])}" for a, r in st.data["models"].items())
                + f" px (lowest: {best[0]}; baselines dtr and static)")
        elif st.status == "ok":
            out.append(f"tracking: median error {_fmt(st.data['median_px'])} px on {st.data['video']}")
        else:
            out.append(f"{name}: {st.status} — {st.note}")
    return out
