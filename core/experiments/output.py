"""Writing experiment results: CSV with a commented header, a JSON sidecar, PNG curves, a table.

Every file is written to a temporary file beside it and renamed, so an interrupted run leaves
no half-written result.
"""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..fileio import atomic_write_text, ensure_folder
from ..jsonvalues import plain_finite as _clean
from ..plots import PALETTE, PlotData, Series, render_png

if TYPE_CHECKING:
    from .suites import ExperimentOutput

ALGO_STYLE = {
    "md-cart": (PALETTE[0], "solid"), "km-cart": (PALETTE[1], "solid"),
    "ss-cart": (PALETTE[2], "solid"), "dtr": (PALETTE[3], "dashed"),
    "static": ((110, 110, 110), "dotted"), "window": (PALETTE[4], "solid"),
    "trivi-forest": (PALETTE[5 % len(PALETTE)], "solid"),
    "blend": (PALETTE[6 % len(PALETTE)], "solid"),
}
LABELS = {"md-cart": "MD-CART (thesis)", "km-cart": "KM-CART (thesis)",
          "ss-cart": "SS-CART (thesis)", "dtr": "DecisionTreeRegressor", "static": "static viseme",
          "window": "context window", "trivi-forest": "triviseme forest",
          "blend": "blend (window + triviseme forest)"}
METRIC_COLUMNS = ("rmse", "rmse_std", "rmse_offset", "rmse_offset_std", "r2", "r2_std", "r",
                  "r_std", "uai", "uai_std")


def _cell(v) -> str:
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(float(v)) else f"{float(v):.6g}"
    return str(v)


def rows_to_csv(rows: list[dict], header_lines: list[str]) -> str:
    """CSV text: `# ` comment lines, then a header row and the rows (union of keys, in order)."""
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    buf = io.StringIO()
    for line in header_lines:
        buf.write(f"# {line}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c, "")) for c in cols])
    return buf.getvalue()


def header_lines(meta: dict) -> list[str]:
    """The settings, seed, and train/test lists a result file records."""
    split = meta.get("split", {})
    lines = [f"experiment: {meta.get('experiment')}",
             f"seed: {meta.get('seed')}",
             f"settings: {json.dumps(_clean(meta.get('config', {})), sort_keys=True)}",
             f"channels: {' '.join(meta.get('channels', []))}",
             f"normalised: {meta.get('normalised')}",
             f"test ({len(split.get('test', []))}): {' '.join(split.get('test', []))}"]
    for k, s in enumerate(split.get("subsets", [])):
        lines.append(f"train subset {k} ({len(s)}): {' '.join(s)}")
    lines.append("folds hold out one train subset; the final table trains on all subsets")
    lines.append(f"full record: {meta.get('experiment')}.json")
    return lines


def read_sidecar(out_dir: Path, kind: str) -> dict | None:
    """The JSON sidecar of an earlier run of `kind` in out_dir, or None."""
    p = Path(out_dir) / f"{kind}.json"
    if not p.exists():
        return None
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def write_output(out_dir: Path, out: "ExperimentOutput") -> list[Path]:
    """Write `<kind>.csv`, `<kind>.json` and the plot or table of one experiment."""
    out_dir = ensure_folder(out_dir, "experiment output folder")
    files = []
    csv_path = out_dir / f"{out.kind}.csv"
    atomic_write_text(csv_path, rows_to_csv(out.rows, header_lines(out.meta)))
    files.append(csv_path)
    record = {**out.meta, "rows": out.rows, "task_rows": out.task_rows, "best": out.best}
    if out.per_channel:
        record["per_channel"] = out.per_channel
    if out.grid:
        record["grid"] = out.grid
        record["grid_tasks"] = out.grid_tasks
    js = out_dir / f"{out.kind}.json"
    atomic_write_text(js, json.dumps(_clean(record), indent=1, sort_keys=True))
    files.append(js)
    split = out.meta.get("split", {})
    for name, ids in (("test_ids.txt", split.get("test", [])),
                      ("train_ids.txt", sorted(i for s in split.get("subsets", []) for i in s))):
        atomic_write_text(out_dir / name, "".join(f"{i}\n" for i in ids))
    plot = curve_plot(out)
    if plot is not None:
        files.append(render_png(plot, out_dir / f"{out.kind}.png", (1000, 600)))
    if out.kind == "final":
        md = out_dir / "final.md"
        atomic_write_text(md, final_table_markdown(out.rows, out.meta, out.best))
        files.append(md)
    return files


def curve_plot(out: "ExperimentOutput") -> PlotData | None:
    """The curve of a sweep or of the training-size experiment (Figs 7.1–7.3)."""
    xkey = {"training-size": "n_train", "sweep-occupancy": "min_occupancy",
            "sweep-improvement": "min_improvement", "sweep-eps": "eps_rel"}.get(out.kind)
    if xkey is None:
        return None
    series = []
    algs = list(dict.fromkeys(r["algorithm"] for r in out.rows))
    for alg in algs:
        rs = [r for r in out.rows if r["algorithm"] == alg]
        x = np.array([float(r[xkey]) for r in rs])
        y = np.array([float(r["rmse"]) if r["rmse"] is not None else np.nan for r in rs])
        err = None
        if out.kind == "training-size":
            err = np.array([float(r.get("rmse_std_groups", 0.0) or 0.0) for r in rs])
        col, style = ALGO_STYLE.get(alg, (PALETTE[4], "solid"))
        series.append(Series(LABELS.get(alg, alg), x, y, col, style, 2, markers=True, yerr=err))
    split = out.meta.get("split", {})
    if out.kind == "training-size":
        xs = sorted({float(r[xkey]) for r in out.rows})
        n_test = len(split.get("test", []))
        return PlotData(f"RMSE on the {n_test} test utterances vs training size",
                        "training utterances", "RMSE (mean over channels)", series, xlog=True,
                        xticks=xs)
    if out.kind == "sweep-occupancy":
        xs = sorted({float(r[xkey]) for r in out.rows})
        return PlotData(f"{split.get('n_subsets')}-fold CV RMSE vs minimum occupancy",
                        "min_occupancy", "CV RMSE (mean over channels)", series, xlog=True,
                        xticks=xs)
    if out.kind == "sweep-eps":
        xs = sorted({float(r[xkey]) for r in out.rows})
        return PlotData(f"{split.get('n_subsets')}-fold CV RMSE of SS-CART vs its regulariser",
                        "eps_rel (fraction of the root variance)", "CV RMSE (mean over channels)",
                        series, xlog=True, xticks=xs)
    return PlotData(f"{split.get('n_subsets')}-fold CV RMSE vs minimum improvement "
                    "(at each tree's best occupancy)",
                    "min_improvement (fraction of the root deviation)",
                    "CV RMSE (mean over channels)", series)


def final_table_markdown(rows: list[dict], meta: dict, best: dict | None = None) -> str:
    """The final table (Tables 7.1 and 7.2) as Markdown."""
    split = meta.get("split", {})
    lines = [f"# Final table: trained on {split.get('n_train')} utterances, tested on "
             f"{split.get('n_test')} (seed {meta.get('seed')})", ""]
    from ..models.registry import BEST
    protocols = meta.get("protocols", {})
    lines += ["Best model (`--algorithm best`): " + LABELS.get(BEST, BEST) + ". Ratios are "
              "RMSE / DecisionTreeRegressor's RMSE at the same setting and protocol.", ""]
    for proto in dict.fromkeys(r["protocol"] for r in rows):
        lines += [f"## protocol: {proto}", "", f"{protocols.get(proto, '')}".strip(), "",
                  "| algorithm | setting | occ | thr | ε | RMSE ± sd | × DTR | RMSE offset removed "
                  "| × DTR | R² | r | under-art. | leaves |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        peer = {r["setting"]: r for r in rows if r["protocol"] == proto and r["algorithm"] == "dtr"}
        for r in rows:
            if r["protocol"] != proto:
                continue

            def f(k, nd=4):
                v = r.get(k)
                return "–" if v is None or not math.isfinite(float(v)) else f"{float(v):.{nd}f}"

            def ratio(k):
                p = peer.get(r["setting"]) or peer.get("default")
                if not p or not p.get(k) or r.get(k) is None:
                    return "–"
                return f"{float(r[k]) / float(p[k]):.3f}"
            occ = "–" if r["algorithm"] == "static" else str(r["min_occupancy"])
            thr = f"{r['min_improvement']:g}" if r["algorithm"] in ("md-cart", "km-cart",
                                                                     "ss-cart") else "–"
            eps = f"{r['eps_rel']:g}" if r["algorithm"] == "ss-cart" else "–"
            lines.append(f"| {LABELS.get(r['algorithm'], r['algorithm'])} | {r['setting']} | "
                         f"{occ} | {thr} | {eps} | {f('rmse')} ± {f('rmse_std')} | "
                         f"{ratio('rmse')} | {f('rmse_offset')} | {ratio('rmse_offset')} | "
                         f"{f('r2', 3)} | {f('r', 3)} | {f('uai', 3)} | {f('n_leaves', 1)} |")
        lines.append("")
    notes = [f"- {LABELS.get(a, a)}: {b['edge']}" for a, b in (best or {}).items()
             if isinstance(b, dict) and b.get("edge")]
    if notes:
        lines += ["## tuned values at the edge of their grid", ""] + notes + [""]
    return "\n".join(lines)
