"""Plot data (fit plot of Fig. 7.6, experiment curves) and a headless OpenCV PNG renderer.

The data classes hold only numbers and labels, so a Qt view (pyqtgraph) can draw the same
`PlotData`/`FitPlotData`; `render_image`/`render_png` draw them without Qt.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Sequence

import cv2
import numpy as np

from .errors import BadInput
from .fileio import atomic_path
from .model import Interval, Utterance

Color = tuple[int, int, int]                 # RGB, 0..255
LineStyle = Literal["solid", "dashed", "dotted"]

PALETTE: tuple[Color, ...] = ((31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189),
                              (255, 127, 14), (140, 86, 75), (227, 119, 194), (127, 127, 127))
"""Default series colours (RGB)."""


@dataclass
class Series:
    """One line of a plot: points, style and legend name (legend=False hides it there)."""

    name: str
    x: np.ndarray
    y: np.ndarray
    color: Color = (0, 0, 0)
    style: LineStyle = "solid"
    width: int = 2
    markers: bool = False
    yerr: np.ndarray | None = None
    legend: bool = True


@dataclass
class VLine:
    """A vertical line across the plot (e.g. a phone boundary)."""

    x: float
    color: Color = (60, 170, 60)
    style: LineStyle = "solid"
    width: int = 1


@dataclass
class TextMark:
    """A label placed at data x, in the band above the plot (row 0 or 1, to stagger)."""

    x: float
    text: str
    row: int = 0


@dataclass
class PlotData:
    """Everything a renderer needs for one x/y plot."""

    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    series: list[Series] = field(default_factory=list)
    vlines: list[VLine] = field(default_factory=list)
    top_labels: list[TextMark] = field(default_factory=list)
    xlim: tuple[float, float] | None = None
    ylim: tuple[float, float] | None = None
    xlog: bool = False
    xticks: list[float] | None = None        # fixed tick positions (e.g. training sizes)


# ---------------------------------------------------------------------------------------------
# fit plot (Fig. 7.6)

@dataclass
class VisemePiece:
    """One triviseme's leaf mean stretched over its segment."""

    index: int
    triphone: tuple[str, str, str]
    times: np.ndarray                        # (10,)
    values: np.ndarray                       # (10,)


@dataclass
class FitPlotData:
    """Measured vs synthesised track of one channel of one utterance, with visemes and phones."""

    utterance: str
    channel: str
    model_label: str
    measured_times: np.ndarray
    measured: np.ndarray
    synth_times: np.ndarray
    synth: np.ndarray
    pieces: list[VisemePiece]
    phones: list[Interval]
    units: str = "px"

    def to_plot(self) -> PlotData:
        """The generic plot: measured solid black, synthesised dashed blue, visemes red,
        phone boundaries green."""
        series = [
            Series("measured", self.measured_times, self.measured, (0, 0, 0), "solid", 2),
            Series("synthesised", self.synth_times, self.synth, (30, 80, 220), "dashed", 2),
        ]
        for k, p in enumerate(self.pieces):
            series.append(Series("dynamic visemes", p.times, p.values, (215, 40, 40), "solid", 1,
                                 legend=(k == 0)))
        bounds = sorted({round(p.start, 6) for p in self.phones} |
                        {round(p.end, 6) for p in self.phones})
        vlines = [VLine(b) for b in bounds]
        labels = [TextMark(0.5 * (p.start + p.end), p.label, row=k % 2)
                  for k, p in enumerate(self.phones)]
        xs = [p.start for p in self.phones[:1]] + [p.end for p in self.phones[-1:]]
        xlim = (min(xs), max(xs)) if xs else None
        title = f"{self.utterance}  {self.channel}  ({self.model_label})" if self.model_label \
            else f"{self.utterance}  {self.channel}"
        return PlotData(title=title, xlabel="time (s)", ylabel=f"{self.channel} ({self.units})",
                        series=series, vlines=vlines, top_labels=labels, xlim=xlim)


def fit_plot_data(predictor, utterance: Utterance, channel: str, beta: float = 0.5,
                  step: float = 0.0024, model_label: str = "") -> FitPlotData:
    """Synthesise one utterance and collect what Fig. 7.6 shows for one channel."""
    from .evaluation import grid_times, synthesise_any
    from .visemes import triphones
    uid = utterance.recording.id
    if utterance.alignment is None or not utterance.alignment.phones:
        raise BadInput("utterance has no phone alignment", file=uid)
    if channel not in predictor.channels:
        raise BadInput(f"the model has no channel {channel!r}", file=uid,
                       hint=f"channels: {', '.join(predictor.channels)}")
    feat = utterance.features
    if feat is None or channel not in feat.channels:
        raise BadInput(f"utterance has no measured {channel!r} track", file=uid)
    phones = utterance.alignment.phones
    c = list(predictor.channels).index(channel)
    g = grid_times(phones[0].start, phones[-1].end, step)
    synth = synthesise_any(predictor, phones, beta=beta, times=g)
    tps = triphones(phones)
    pred = np.asarray(predictor.predict([tp.labels for tp in tps]))
    pieces = []
    for tp, traj in zip(tps, pred):
        t0, _, _, t3 = tp.times
        pieces.append(VisemePiece(tp.index, tp.labels, np.linspace(t0, t3, traj.shape[-1]),
                                  np.asarray(traj[c], dtype=np.float64)))
    return FitPlotData(uid, channel, model_label, np.asarray(feat.times, dtype=np.float64),
                       np.asarray(feat.channel(channel), dtype=np.float64), synth.times,
                       synth.values[:, c], pieces, list(phones))


# ---------------------------------------------------------------------------------------------
# renderer

def nice_ticks(lo: float, hi: float, target: int = 6) -> list[float]:
    """Round tick positions (1, 2, 5 × 10^k steps) covering [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo]
    raw = (hi - lo) / max(target, 1)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    k0 = math.ceil(lo / step - 1e-9)
    ticks = []
    k = k0
    while k * step <= hi + step * 1e-9:
        v = round(k * step, 12)
        ticks.append(0.0 if abs(v) < step * 1e-9 else v)
        k += 1
    return ticks


def _fmt(v: float, ticks: Sequence[float]) -> str:
    """A tick label with just enough decimals for the tick step (0.25 → 2, 0.5 → 1)."""
    span = max(abs(t) for t in ticks) if ticks else abs(v)
    if len(ticks) > 1 and 1e-4 <= span < 1e6:
        step = abs(ticks[1] - ticks[0])
        dec = 6
        for d in range(7):
            x = step * 10 ** d
            if abs(x - round(x)) < 1e-6 * max(1.0, x):
                dec = d
                break
        return f"{v:.{dec}f}"
    return f"{v:.3g}"


def _bgr(c: Color) -> tuple[int, int, int]:
    return (int(c[2]), int(c[1]), int(c[0]))


def _polyline(img, pts: np.ndarray, color, width: int, style: LineStyle) -> None:
    """Draw a pixel polyline, dashed or dotted by walking along its length."""
    if len(pts) < 2:
        if len(pts) == 1:
            cv2.circle(img, tuple(int(round(v)) for v in pts[0]), max(1, width), color, -1,
                       cv2.LINE_AA)
        return
    if style == "solid":
        cv2.polylines(img, [np.round(pts * 16).astype(np.int32)], False, color, width,
                      cv2.LINE_AA, shift=4)
        return
    on, off = (10.0, 6.0) if style == "dashed" else (2.0, 4.0)
    seg = np.diff(pts, axis=0)
    lens = np.hypot(seg[:, 0], seg[:, 1])
    pos, drawing, left = 0.0, True, on
    for (a, d, L) in zip(pts[:-1], seg, lens):
        t = 0.0
        while t < L - 1e-9:
            run = min(left, L - t)
            if drawing:
                p0 = a + d * (t / L)
                p1 = a + d * ((t + run) / L)
                cv2.line(img, (int(round(p0[0] * 16)), int(round(p0[1] * 16))),
                         (int(round(p1[0] * 16)), int(round(p1[1] * 16))), color, width,
                         cv2.LINE_AA, shift=4)
            t += run
            left -= run
            if left <= 1e-9:
                drawing = not drawing
                left = on if drawing else off
        pos += L


FONT = cv2.FONT_HERSHEY_SIMPLEX


def _text(img, text: str, org, scale: float, color=(0, 0, 0), thick: int = 1,
          anchor: str = "left") -> None:
    """Put text with its baseline-left at org; anchor 'center' or 'right' shifts it."""
    (w, h), _ = cv2.getTextSize(text, FONT, scale, thick)
    x, y = org
    if anchor == "center":
        x -= w // 2
    elif anchor == "right":
        x -= w
    cv2.putText(img, text, (int(x), int(y)), FONT, scale, _bgr(color), thick, cv2.LINE_AA)


def _limits(plot: PlotData) -> tuple[float, float, float, float]:
    xs = [np.asarray(s.x, dtype=float) for s in plot.series]
    ys = [np.asarray(s.y, dtype=float) for s in plot.series]
    ys += [np.asarray(s.y, float) + np.asarray(s.yerr, float) for s in plot.series
           if s.yerr is not None]
    ys += [np.asarray(s.y, float) - np.asarray(s.yerr, float) for s in plot.series
           if s.yerr is not None]
    allx = np.concatenate(xs) if xs else np.zeros(0)
    ally = np.concatenate(ys) if ys else np.zeros(0)
    allx, ally = allx[np.isfinite(allx)], ally[np.isfinite(ally)]
    if plot.xlog:
        allx = allx[allx > 0]
    x0, x1 = plot.xlim or ((float(allx.min()), float(allx.max())) if len(allx) else (0.0, 1.0))
    if plot.ylim:
        y0, y1 = plot.ylim
    else:
        y0, y1 = (float(ally.min()), float(ally.max())) if len(ally) else (0.0, 1.0)
        pad = 0.06 * (y1 - y0) if y1 > y0 else max(abs(y0) * 0.05, 1e-6)
        y0, y1 = y0 - pad, y1 + pad
    if x1 <= x0:
        x0, x1 = (x0 / 2, x1 * 2) if plot.xlog else (x0 - 0.5, x1 + 0.5)
    elif plot.xlim is None:                  # room for the end markers
        if plot.xlog:
            f = (x1 / x0) ** 0.04
            x0, x1 = x0 / f, x1 * f
        else:
            pad = 0.04 * (x1 - x0)
            x0, x1 = x0 - pad, x1 + pad
    return x0, x1, y0, y1


def render_image(plot: PlotData, size: tuple[int, int] = (1400, 620)) -> np.ndarray:
    """Draw the plot into a (H, W, 3) BGR uint8 image."""
    W, H = size
    img = np.full((H, W, 3), 255, np.uint8)
    band = 46 if plot.top_labels else 0
    left, right, top, bottom = 92, 24, 44 + band, 64
    px0, px1, py0, py1 = left, W - right, top, H - bottom
    x0, x1, y0, y1 = _limits(plot)
    fx = (lambda v: np.log10(np.maximum(v, 1e-300))) if plot.xlog else (lambda v: v)
    fx0, fx1 = float(fx(np.float64(x0))), float(fx(np.float64(x1)))
    if plot.xlog and fx1 <= fx0:
        fx1 = fx0 + 1

    def to_px(x, y):
        X = px0 + (fx(np.asarray(x, float)) - fx0) / (fx1 - fx0) * (px1 - px0)
        Y = py1 - (np.asarray(y, float) - y0) / (y1 - y0) * (py1 - py0)
        return X, Y

    grey, dark = (225, 225, 225), (0, 0, 0)
    # grid and ticks
    if plot.xticks is not None:
        xt = [t for t in plot.xticks if x0 <= t <= x1]
    elif plot.xlog:
        xt = [10.0 ** k for k in range(math.floor(fx0), math.ceil(fx1) + 1)
              if x0 <= 10.0 ** k <= x1]
        xt = xt or [x0, x1]
    else:
        xt = nice_ticks(x0, x1, max(4, (px1 - px0) // 110))
    yt = nice_ticks(y0, y1, max(3, (py1 - py0) // 70))
    for t in xt:
        X, _ = to_px(t, y0)
        cv2.line(img, (int(X), py0), (int(X), py1), _bgr(grey), 1)
    for t in yt:
        _, Y = to_px(x0, t)
        cv2.line(img, (px0, int(Y)), (px1, int(Y)), _bgr(grey), 1)
    # series and vertical lines on a layer, then clipped to the plot rectangle
    layer = img.copy()
    for v in plot.vlines:
        X, _ = to_px(v.x, y0)
        _polyline(layer, np.array([[X, py0], [X, py1]], float), _bgr(v.color), v.width, v.style)
    for s in plot.series:
        x = np.asarray(s.x, float)
        y = np.asarray(s.y, float)
        X, Y = to_px(x, y)
        ok = np.isfinite(X) & np.isfinite(Y)
        # split at NaN: a gap in the data stays a gap in the line
        runs = np.split(np.arange(len(x)), np.where(~ok)[0])
        for run in runs:
            run = run[ok[run]]
            if len(run):
                _polyline(layer, np.stack([X[run], Y[run]], 1), _bgr(s.color), s.width, s.style)
        if s.markers:
            for a, b in zip(X[ok], Y[ok]):
                cv2.circle(layer, (int(round(a)), int(round(b))), s.width + 2, _bgr(s.color), -1,
                           cv2.LINE_AA)
        if s.yerr is not None:
            _, Ylo = to_px(x, y - np.asarray(s.yerr, float))
            _, Yhi = to_px(x, y + np.asarray(s.yerr, float))
            for a, lo, hi in zip(X, Ylo, Yhi):
                if np.isfinite(a) and np.isfinite(lo) and np.isfinite(hi):
                    cv2.line(layer, (int(a), int(lo)), (int(a), int(hi)), _bgr(s.color), 1,
                             cv2.LINE_AA)
                    for yy in (lo, hi):
                        cv2.line(layer, (int(a) - 4, int(yy)), (int(a) + 4, int(yy)),
                                 _bgr(s.color), 1, cv2.LINE_AA)
    img[py0:py1 + 1, px0:px1 + 1] = layer[py0:py1 + 1, px0:px1 + 1]
    # frame, tick labels, axis labels, title
    cv2.rectangle(img, (px0, py0), (px1, py1), _bgr(dark), 1)
    for t in xt:
        X, _ = to_px(t, y0)
        cv2.line(img, (int(X), py1), (int(X), py1 + 5), _bgr(dark), 1)
        lab = (f"{t:g}" if plot.xlog or plot.xticks is not None else _fmt(t, xt))
        _text(img, lab, (int(X), py1 + 22), 0.5, dark, 1, "center")
    for t in yt:
        _, Y = to_px(x0, t)
        cv2.line(img, (px0 - 5, int(Y)), (px0, int(Y)), _bgr(dark), 1)
        _text(img, _fmt(t, yt), (px0 - 8, int(Y) + 5), 0.5, dark, 1, "right")
    if plot.xlabel:
        _text(img, plot.xlabel, ((px0 + px1) // 2, H - 14), 0.6, dark, 1, "center")
    if plot.ylabel:
        (tw, th), _ = cv2.getTextSize(plot.ylabel, FONT, 0.6, 1)
        tmp = np.full((th + 10, tw + 4, 3), 255, np.uint8)
        cv2.putText(tmp, plot.ylabel, (2, th + 3), FONT, 0.6, _bgr(dark), 1, cv2.LINE_AA)
        rot = cv2.rotate(tmp, cv2.ROTATE_90_COUNTERCLOCKWISE)
        yy = max(0, (py0 + py1) // 2 - rot.shape[0] // 2)
        hh = min(rot.shape[0], H - yy)
        img[yy:yy + hh, 8:8 + rot.shape[1]] = np.minimum(img[yy:yy + hh, 8:8 + rot.shape[1]],
                                                          rot[:hh])
    if plot.title:
        _text(img, plot.title, ((px0 + px1) // 2, 28), 0.7, dark, 2, "center")
    for m in plot.top_labels:
        X, _ = to_px(m.x, y0)
        if px0 - 10 <= X <= px1 + 10:
            _text(img, m.text, (int(X), py0 - 10 - 20 * (1 - m.row)), 0.5, (20, 110, 20), 1,
                  "center")
    pts = []
    for s in plot.series:
        p = np.stack(to_px(np.asarray(s.x, float), np.asarray(s.y, float)), 1)
        pts.append(_densify(p[np.isfinite(p).all(axis=1)]))
    _legend(img, plot, (px0, py0, px1, py1), np.concatenate(pts) if pts else None)
    return img


def _legend(img, plot: PlotData, rect, points: np.ndarray | None = None) -> None:
    items = [s for s in plot.series if s.legend and s.name]
    if not items:
        return
    px0, py0, px1, py1 = rect
    scale = 0.5
    w = max(cv2.getTextSize(s.name, FONT, scale, 1)[0][0] for s in items) + 62
    h = 22 * len(items) + 10
    corners = [(px1 - w - 10, py0 + 10), (px0 + 10, py0 + 10), (px1 - w - 10, py1 - h - 10),
               (px0 + 10, py1 - h - 10)]
    if points is not None and len(points):
        def covered(c):
            cx, cy = c
            inside = ((points[:, 0] >= cx - 6) & (points[:, 0] <= cx + w + 6) &
                      (points[:, 1] >= cy - 6) & (points[:, 1] <= cy + h + 6))
            return int(inside.sum())
        x, y = min(corners, key=covered)      # the corner hiding the fewest data points
    else:
        x, y = corners[0]
    sub = img[y:y + h, x:x + w]
    cv2.addWeighted(sub, 0.15, np.full_like(sub, 255), 0.85, 0, dst=sub)
    cv2.rectangle(img, (x, y), (x + w, y + h), (120, 120, 120), 1)
    for k, s in enumerate(items):
        yy = y + 16 + 22 * k
        _polyline(img, np.array([[x + 8, yy - 4], [x + 46, yy - 4]], float), _bgr(s.color),
                  s.width, s.style)
        if s.markers:
            cv2.circle(img, (x + 27, yy - 4), s.width + 2, _bgr(s.color), -1, cv2.LINE_AA)
        _text(img, s.name, (x + 54, yy), scale, (0, 0, 0), 1)


def _densify(pts: np.ndarray, step: float = 8.0) -> np.ndarray:
    """Points along a polyline every ~step pixels (so sparse curves still count as covering)."""
    if len(pts) < 2:
        return pts
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = int(min(200, max(1, np.hypot(*(b - a)) // step)))
        out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.concatenate(out)


def stack_images(images: Sequence[np.ndarray]) -> np.ndarray:
    """Panels one above the other (e.g. MD, KM and SS fits as in Fig. 7.6)."""
    w = max(i.shape[1] for i in images)
    padded = [np.pad(i, ((0, 0), (0, w - i.shape[1]), (0, 0)), constant_values=255) for i in images]
    return np.concatenate(padded, axis=0)


def write_png(image: np.ndarray, path: str | os.PathLike) -> Path:
    """Write a PNG atomically (temp file in the same folder, then os.replace)."""
    path = Path(path)
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise BadInput("could not encode the PNG", file=str(path))
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.tobytes())
    return path


def render_png(plot: PlotData | FitPlotData, path: str | os.PathLike,
               size: tuple[int, int] = (1400, 620)) -> Path:
    """Render a plot (or a fit plot) headless to a PNG file."""
    data = plot.to_plot() if isinstance(plot, FitPlotData) else plot
    return write_png(render_image(data, size), path)
