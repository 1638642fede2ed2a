"""Save/load times of the project store against np.save/np.load to a BytesIO of the same arrays.

Run: .venv/bin/python benchmarks/bench_store.py  (prints a table; writes only to a temp folder)
"""
from __future__ import annotations

import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.model import CHANNELS, FeatureTrack, MarkerTrack, PointStatus, Recording  # noqa: E402
from core.store import Project  # noqa: E402


def make_track(n_frames: int, rng: np.random.Generator) -> MarkerTrack:
    t = MarkerTrack.empty(n_frames, 25.0)
    t.xy[:] = rng.uniform(0, 640, t.xy.shape)
    t.status[:] = PointStatus.AUTO
    t.conf[:] = rng.uniform(0, 1, t.conf.shape).astype(np.float32)
    return t


def make_features(n: int, rng: np.random.Generator) -> FeatureTrack:
    return FeatureTrack(CHANNELS, np.arange(n) / 25.0, rng.normal(size=(n, len(CHANNELS))))


def npy_save(arrays: list[np.ndarray]) -> list[bytes]:
    out = []
    for a in arrays:
        buf = io.BytesIO()
        np.save(buf, a, allow_pickle=False)
        out.append(buf.getvalue())
    return out


def npy_load(blobs: list[bytes]) -> list[np.ndarray]:
    return [np.load(io.BytesIO(b), allow_pickle=False) for b in blobs]


def arrays_of(track: MarkerTrack, feats: FeatureTrack | None) -> list[np.ndarray]:
    out = [track.times, track.xy, track.status, track.conf]
    return out + ([feats.times, feats.values] if feats is not None else [])


def timed(fn, repeat: int) -> float:
    """Median wall time of fn() in milliseconds."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000)
    return statistics.median(times)


def main() -> None:
    rng = np.random.default_rng(0)
    corpus = [(f"u{i:03d}", make_track(70, rng), make_features(70, rng)) for i in range(120)]
    long_track = make_track(5000, rng)
    rows: list[tuple[str, float, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.vlab"
        project = Project.create(path)

        def save_corpus_grouped() -> None:
            with project.transaction():
                for rec_id, track, feats in corpus:
                    project.save_markers(rec_id, track)
                    project.save_features(rec_id, feats)

        with project.transaction():
            for rec_id, _, _ in corpus:
                project.add_recording(Recording(rec_id, n_frames=70))
            project.add_recording(Recording("long", n_frames=5000))

        def save_corpus_each() -> None:   # every save its own durable commit (fsync)
            for rec_id, track, feats in corpus:
                project.save_markers(rec_id, track)
                project.save_features(rec_id, feats)

        def load_corpus() -> None:
            for rec_id, _, _ in corpus:
                project.load_markers(rec_id)
                project.load_features(rec_id)

        corpus_arrays = [a for _, t, f in corpus for a in arrays_of(t, f)]
        corpus_blobs = npy_save(corpus_arrays)
        base_save = timed(lambda: npy_save(corpus_arrays), 5)
        base_load = timed(lambda: npy_load(corpus_blobs), 5)
        rows.append(("120 rec x 70 frames: save, one transaction", timed(save_corpus_grouped, 5),
                     base_save))
        rows.append(("120 rec x 70 frames: save, 240 commits", timed(save_corpus_each, 3), base_save))
        rows.append(("120 rec x 70 frames: load markers+features", timed(load_corpus, 5), base_load))

        long_arrays = arrays_of(long_track, None)
        long_blobs = npy_save(long_arrays)
        rows.append(("5000-frame track: save", timed(lambda: project.save_markers("long", long_track),
                                                      7), timed(lambda: npy_save(long_arrays), 7)))
        rows.append(("5000-frame track: load", timed(lambda: project.load_markers("long"), 9),
                     timed(lambda: npy_load(long_blobs), 9)))
        k = iter(range(10**6))
        rows.append(("5000-frame track: update_points 1 point",
                     timed(lambda: project.update_points("long", [next(k) % 5000], [0],
                                                         [[1.0, 2.0]], [2], [1.0]), 21), float("nan")))
        project.close()
        size = path.stat().st_size
        rows.append(("open (with quick_check) + close", timed(lambda: Project.open(path).close(), 5),
                     float("nan")))
        rows.append(("open without quick_check + close",
                     timed(lambda: Project.open(path, quick_check=False).close(), 5), float("nan")))

    print(f"project file: {size / 1e6:.1f} MB (120 x 70-frame recordings + one 5000-frame track)")
    print(f"{'operation':48s} {'store ms':>9s} {'np.save ms':>11s} {'ratio':>7s}")
    for name, store_ms, base_ms in rows:
        ratio = store_ms / base_ms if base_ms == base_ms and base_ms > 0 else float("nan")
        base = f"{base_ms:11.2f}" if base_ms == base_ms else f"{'-':>11s}"
        print(f"{name:48s} {store_ms:9.2f} {base} {ratio:7.1f}")


if __name__ == "__main__":
    main()
