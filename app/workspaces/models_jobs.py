"""What the models workspace computes (no Qt): DB summary, provenance, the fit view's list.

Training and evaluation live in core.models.workflow (the CLI and the GUI share them) and are
re-exported here; the job functions run in the worker thread, their results are applied on the
GUI thread (a trained model through an undoable command).
"""
from __future__ import annotations

from core.errors import BadInput
from core.models.workflow import (SUBSETS, Subset, TrainResult, TrainSettings, evaluate_job,
                                  evaluation_key, model_sha, split_ids, sub_job, subset_ids,
                                  train_job)

__all__ = ["SUBSETS", "Subset", "TrainResult", "TrainSettings", "evaluate_job", "evaluation_key",
           "model_sha", "split_ids", "sub_job", "subset_ids", "train_job", "database_summary",
           "parse_triphone", "utterance_items"]


def database_summary(db, report: dict | None) -> dict:
    """Counts and coverage of the viseme database for the database panel."""
    from core.phonetics import Inventory
    from core.visemes import coverage
    inv = Inventory.default().phones
    cov = coverage(db, inv)
    n_inv = len([p for p in inv if p != "sil"])
    seen = [p for p in cov.phone_counts if p != "sil"]
    unseen = [p for p in cov.unseen_phones if p != "sil"]
    n_left = sum(len(v) for v in cov.unseen_left_contexts.values())
    n_right = sum(len(v) for v in cov.unseen_right_contexts.values())
    centres = len(cov.unseen_left_contexts)
    possible = 2 * centres * len(set(inv))
    rep = report or {}
    rare = sorted((c, p) for p, c in cov.phone_counts.items() if p != "sil")[:5]
    return {
        "n_utterances": len(db.utterance_ids()), "n_trivisemes": len(db),
        "channels": list(db.channels), "n_phones_seen": len(seen), "n_inventory": n_inv,
        "unseen_phones": unseen, "n_triphones": len(cov.triphone_counts),
        "unseen_contexts": n_left + n_right, "possible_contexts": possible,
        "seen_contexts": possible - n_left - n_right,
        "rarest": [(p, c) for c, p in rare],
        "skipped": int(rep.get("skipped_missing_data", 0)) + int(rep.get("skipped_past_end", 0)),
        "without_data": list(rep.get("utterances_without_data", [])),
    }


def parse_triphone(text: str) -> tuple[str, str, str]:
    """'l-c+r' → (l, c, r); a lone phone 'c' → ('sil', c, 'sil')."""
    t = text.strip()
    if "-" in t and "+" in t:
        left, rest = t.split("-", 1)
        centre, right = rest.rsplit("+", 1)
        return left.strip(), centre.strip(), right.strip()
    if not t:
        raise BadInput("type a triphone as l-c+r (e.g. sil-p+a) or a phone")
    return "sil", t, "sil"


def utterance_items(utt_ids: Sequence[str], meta: dict, channel: str) -> list[tuple[str, str]]:
    """(id, label) for the fit view's utterance box: held-out first, with their test RMSE."""
    split = meta.get("split") or {}
    test, train = set(split.get("test", [])), set(split.get("train", []))
    ids = [u for u in utt_ids if u in test] + [u for u in utt_ids if u not in test]
    per = {row.get("id"): row.get("channels", {}).get(channel, {}).get("rmse")
           for row in (meta.get("test") or {}).get("per_utterance", [])}
    items = []
    for u in ids:
        tag = "held-out" if u in test else ("training" if u in train else "")
        rmse = per.get(u)
        extra = f"   RMSE {rmse:.3f}" if isinstance(rmse, (int, float)) else ""
        items.append((u, f"{u}   {tag}{extra}".rstrip()))
    return items
