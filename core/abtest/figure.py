"""The A/B test figure (like thesis Fig. 7.5), drawn with matplotlib's Agg backend.

Left: per pair, a bar of the percentages preferring each condition and neither. Right: the
preference for the first condition among decided answers with its 95 % Wilson interval, and
the sign-test p. Below, with three or more conditions, the Bradley–Terry strengths.
The format follows the suffix (.png, .pdf or .svg, as for every figure: core.plots); the
figure has its own Agg canvas, without pyplot, so no global backend is touched.
"""
from __future__ import annotations

from pathlib import Path

from .analysis import Analysis

_A, _NONE, _B = "#3b75af", "#c8c8c8", "#e08a3c"


def write_figure(an: Analysis, path: str | Path, title: str = "A/B test preferences") -> Path:
    """Draw the figure and write it atomically to `path` (suffix .png, .pdf or .svg)."""
    from ..plots import figure_format
    fmt = figure_format(path)
    path = Path(path)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    pairs = an.pairs
    n = max(len(pairs), 1)
    has_bt = an.bt is not None
    height = 1.2 + 0.55 * n + (0.45 * len(an.bt.conditions) + 0.9 if has_bt else 0.0)
    fig = Figure(figsize=(9.0, height), dpi=120)
    FigureCanvasAgg(fig)
    rows = [0.55 * n + 0.6] + ([0.45 * len(an.bt.conditions) + 0.3] if has_bt else [])
    grid = fig.add_gridspec(len(rows), 2, height_ratios=rows, width_ratios=[1.6, 1.0],
                            hspace=0.45, wspace=0.08)
    ax = fig.add_subplot(grid[0, 0])
    ax_ci = fig.add_subplot(grid[0, 1], sharey=ax)
    ys = list(range(len(pairs)))[::-1]
    for y, p in zip(ys, pairs):
        if not p.n:
            ax.text(50, y, "no answers", ha="center", va="center", fontsize=8, color="0.4")
            continue
        a, none, b = p.pct("a"), p.pct("none"), p.pct("b")
        ax.barh(y, a, color=_A, height=0.6)
        ax.barh(y, none, left=a, color=_NONE, height=0.6)
        ax.barh(y, b, left=a + none, color=_B, height=0.6)
        for x0, w, label in ((0, a, p.a), (a, none, "none"), (a + none, b, p.b)):
            if w >= 9:
                ax.text(x0 + w / 2, y, f"{label}\n{w:.0f}%", ha="center", va="center",
                        fontsize=7, color="black" if label == "none" else "white")
    ax.set_yticks(ys, [f"{p.a} vs {p.b}" for p in pairs])
    ax.set_xlim(0, 100)
    ax.set_xlabel("answers (%)")
    ax.set_title("preference (both orders folded)", fontsize=9)
    for y, p in zip(ys, pairs):
        ci = p.ci_a
        if ci is None:
            continue
        s = 100 * p.share_a
        ax_ci.errorbar(s, y, xerr=[[s - 100 * ci[0]], [100 * ci[1] - s]], fmt="o", color=_A,
                       ecolor="0.25", capsize=3)
        ax_ci.text(101, y, f"p={p.p_value:.3g}\nn={p.decided}", va="center", fontsize=7)
    ax_ci.axvline(50, color="0.5", lw=0.8, ls="--")
    ax_ci.set_xlim(0, 100)
    ax_ci.set_xlabel("first of pair among decided (%), 95% Wilson")
    ax_ci.tick_params(labelleft=False)
    ax_ci.set_title("share and sign test", fontsize=9)
    if has_bt:
        bt = an.bt
        ax_bt = fig.add_subplot(grid[1, :])
        order = bt.ranking
        vals = [bt.strength[bt.conditions.index(c)] for c in order]
        yb = list(range(len(order)))[::-1]
        ax_bt.barh(yb, vals, color="#6a9f58", height=0.6)
        ax_bt.set_yticks(yb, order)
        ax_bt.set_xlim(0, max(vals) * 1.15 if vals else 1)
        for y, v in zip(yb, vals):
            ax_bt.text(v, y, f" {v:.3f}", va="center", fontsize=7)
        ax_bt.set_xlabel("Bradley-Terry strength (sum 1)"
                         + (", regularised" if bt.regularised else ""))
    fig.suptitle(f"{title} — {an.n_answers} answers, {len(an.raters)} rater(s)", fontsize=10)
    from ..fileio import atomic_path
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fig.savefig(fh, format=fmt, bbox_inches="tight",
                        metadata={"Software": "VisemeLab"} if fmt == "png" else None)
    return path
