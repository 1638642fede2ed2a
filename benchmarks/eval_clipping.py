"""Shape-key clipping on held-out sentences: the shipped map as is vs fitted to the training data.

Run: .venv/bin/python benchmarks/eval_clipping.py [CORPUS_DIR ...] [--algorithm md-cart]
For each corpus (default: ../shared/corpus/vtl-speaker-a and grid-s1), holds out the fixed 10 %
test set (core.experiments.make_split, seed 0), trains a model on the rest, and prints, per
shape key, the share of held-out frames whose raw value falls outside [0, 1]:
- "shipped": resources/shapekeys/default.json as is (fitted to the demo corpus);
- "leaves": the default map fitted to the model alone (statistics its tree leaves summarise);
- "train": fitted to the training utterances' measured channels (what a model records);
each on the measured held-out tracks ("meas") and on the model's synthesis over their phones
("synth"). Target: every key ≤ 5 %.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from core.evaluation import synthesise_any  # noqa: E402
from core.experiments.protocol import make_split  # noqa: E402
from core.export import ShapeKeyMap  # noqa: E402
from core.export.autofit import clipping, default_map_for  # noqa: E402
from core.importers.corpus import read_corpus  # noqa: E402
from core.model import FeatureTrack  # noqa: E402
from core.trees import train  # noqa: E402
from core.visemes import build_database  # noqa: E402

import numpy as np  # noqa: E402


def pooled(tracks: list[FeatureTrack], skmap: ShapeKeyMap) -> dict[str, float]:
    """Clipped share per key over all frames of all tracks."""
    t = FeatureTrack(tracks[0].channels, np.concatenate([x.times for x in tracks]),
                     np.concatenate([x.values for x in tracks]))
    return clipping(t, skmap)


def run(corpus: Path, algorithm: str) -> int:
    utts = read_corpus(corpus, strict=False).utterances
    split = make_split([u.recording.id for u in utts], seed=0)
    test = set(split.test)
    tr = [u for u in utts if u.recording.id not in test]
    te = [u for u in utts if u.recording.id in test and u.features is not None and u.alignment]
    db, _ = build_database(tr)
    model = train(db, algorithm)
    meas = [u.features for u in te]
    synth = [synthesise_any(model, u.alignment.phones, rate=25.0) for u in te]
    maps = {"shipped": ShapeKeyMap.default(), "leaves": default_map_for(model),
            "train": default_map_for(model, tr)}
    n_frames = sum(len(t.times) for t in meas)
    print(f"\n{corpus.name}: {algorithm} on {len(tr)} utterances, {len(te)} held out "
          f"({n_frames} measured frames); % of frames clipped")
    head = "".join(f"{m + ' ' + k:>15}" for m in maps for k in ("meas", "synth"))
    print(f"{'key':<18}{head}")
    worst = 0.0
    res = {m: (pooled(meas, mp), pooled(synth, mp)) for m, mp in maps.items()}
    for key in maps["shipped"].names:
        cells = []
        for m in maps:
            for part in res[m]:
                cells.append(f"{100 * part[key]:15.1f}")
                if m != "shipped":
                    worst = max(worst, part[key])
        print(f"{key:<18}{''.join(cells)}")
    print("values used (5th-95th percentile) with the map fitted to the training utterances:")
    for key in maps["train"].keys:
        parts = []
        for name, tracks in (("meas", meas), ("synth", synth)):
            v = np.concatenate([key.value(t) for t in tracks])
            v = v[np.isfinite(v)]
            lo, hi = np.percentile(v, [5, 95])
            parts.append(f"{name} {lo:.2f}-{hi:.2f}")
        print(f"  {key.name:<18}{'   '.join(parts)}")
    print(f"worst fitted key: {100 * worst:.1f} % (target ≤ 5 %)")
    return 0 if worst <= 0.05 else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpora", nargs="*", type=Path)
    ap.add_argument("--algorithm", default="md-cart")
    a = ap.parse_args(argv)
    import os
    shared = Path(os.environ.get("VISEMELAB_SHARED", REPO.parent / "shared")) / "corpus"
    corpora = a.corpora or [p for p in (shared / "vtl-speaker-a", shared / "grid-s1") if p.exists()]
    if not corpora:
        print("no corpus given and ../shared/corpus is absent")
        return 2
    return max(run(c, a.algorithm) for c in corpora)


if __name__ == "__main__":
    sys.exit(main())
