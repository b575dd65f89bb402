"""Figures as SVG text: panels with linear or logarithmic axes, lines, markers, error bars,
bands, reference lines and legends — the few things a lab report's plots need.

Why not matplotlib here: the main job's report (18 panels) took 3.2 s of CPU with matplotlib,
of which importing it is about 0.5 s and drawing and encoding a 12-panel PNG another 0.5 s;
writing the same panels as SVG text takes a few milliseconds (issue 11: the whole report in
under a second).  SVG is also sharp at any zoom and needs no decoder beyond the browser's.

A :class:`Figure` is a grid of :class:`Panel` s; ``Figure.svg()`` gives a standalone SVG
document with its width and height in pixels.  Values are plotted as given (the caller converts
to display units); non-finite values break a line, and on a log axis non-positive values are
left out.  Text is escaped; fonts are the browser's sans-serif.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from html import escape

import numpy as np

#: colour cycle (colour-blind-safe: Okabe & Ito 2008), then greys
PALETTE = ("#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#000000", "#7f7f7f")
FONT = "DejaVu Sans, Helvetica, Arial, sans-serif"
CHAR_WIDTH = 0.58  # mean glyph width over the font size, for sizing legends and margins
MARGIN = {"left": 62.0, "right": 16.0, "top": 30.0, "bottom": 44.0}


def colour(i: int) -> str:
    return PALETTE[i % len(PALETTE)]


def _f(v: float) -> str:
    return f"{v:.1f}"


def text_width(text: str, size: float) -> float:
    return CHAR_WIDTH * size * len(text)


# --------------------------------------------------------------------------- scales and ticks
def nice_step(span: float, count: int) -> float:
    """A step of 1, 2, 2.5 or 5 × 10^k giving about ``count`` intervals over ``span``."""
    raw = span / max(count, 1)
    k = math.floor(math.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * 10**k >= raw * 0.999:
            return m * 10**k
    return 10.0 ** (k + 1)


def tick_text(v: float, step: float) -> str:
    """A tick value with the decimals its step needs (``0.25``, ``1500``, ``2e-05``)."""
    if v == 0:
        return "0"
    if abs(v) >= 1e6 or abs(v) < 1e-4:
        return f"{v:.3g}".replace("e-0", "e-").replace("e+0", "e")
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    if round(step / 10**math.floor(math.log10(step)), 6) == 2.5:
        decimals += 1
    return f"{v:.{decimals}f}"


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def decade_text(k: int) -> str:
    if 0 <= k <= 3:
        return str(10**k)
    return "10" + str(k).translate(_SUPERSCRIPT)


@dataclass
class Scale:
    """Data interval [lo, hi] onto pixels [p0, p1] (p1 < p0 for a vertical axis)."""

    lo: float
    hi: float
    log: bool
    p0: float = 0.0
    p1: float = 1.0

    def __call__(self, v):
        v = np.asarray(v, dtype=float)
        if self.log:
            with np.errstate(divide="ignore", invalid="ignore"):
                v = np.where(v > 0, np.log10(np.where(v > 0, v, 1.0)), np.nan)
            lo, hi = math.log10(self.lo), math.log10(self.hi)
        else:
            lo, hi = self.lo, self.hi
        return self.p0 + (v - lo) / (hi - lo) * (self.p1 - self.p0)

    def ticks(self, count: int = 5) -> list[tuple[float, str, bool]]:
        """(value, label, major) of the ticks inside the interval."""
        if self.log:
            k0, k1 = math.floor(math.log10(self.lo) + 1e-9), math.ceil(math.log10(self.hi) - 1e-9)
            inside = (lambda v: self.lo * (1 - 1e-9) <= v <= self.hi * (1 + 1e-9))
            decades = sum(1 for k in range(k0, k1 + 1) if inside(10.0**k))
            out = []
            every = max(1, math.ceil((k1 - k0) / 8))
            for k in range(k0, k1 + 1):
                for m in (1, 2, 5):
                    v = m * 10.0**k
                    if not inside(v):
                        continue
                    if m == 1:
                        out.append((v, decade_text(k) if (k - k0) % every == 0 else "", True))
                    elif k1 - k0 <= 3:
                        # label the 2s and 5s when fewer than two decades show
                        out.append((v, f"{v:g}" if decades < 2 else "", False))
            return out
        step = nice_step(self.hi - self.lo, count)
        first = math.ceil(self.lo / step - 1e-9)
        out = []
        for i in range(first, first + 2 * count + 3):
            v = i * step
            if v > self.hi + 1e-9 * step:
                break
            out.append((v, tick_text(v, step), True))
        return out


def data_limits(values: list[np.ndarray], log: bool, pad: float = 0.04,
                include: tuple[float, ...] = ()) -> tuple[float, float]:
    """[lo, hi] covering ``values`` (and ``include``), padded; linear limits snap outward to a tick."""
    parts = [np.asarray(v, float).ravel() for v in values] + [np.asarray(include, float)]
    allv = np.concatenate(parts) if parts else np.zeros(0)
    allv = allv[np.isfinite(allv)]
    if log:
        allv = allv[allv > 0]
    if allv.size == 0:
        return (1.0, 10.0) if log else (0.0, 1.0)
    lo, hi = float(allv.min()), float(allv.max())
    if log:
        if hi / lo < 1.5:
            lo, hi = lo / 1.5, hi * 1.5
        f = (hi / lo) ** pad
        return lo / f, hi * f
    if hi - lo <= 1e-12 * max(abs(hi), abs(lo), 1e-300):
        half = 0.05 * abs(hi) if hi != 0 else 1.0
        lo, hi = lo - half, hi + half
    span = hi - lo
    lo, hi = lo - pad * span, hi + pad * span
    step = nice_step(hi - lo, 5)
    lo2 = math.floor(lo / step) * step
    hi2 = math.ceil(hi / step) * step
    # snap only when it costs little room (keeps a curve from being squeezed)
    lo = lo2 if (lo - lo2) < 0.5 * step else lo
    hi = hi2 if (hi2 - hi) < 0.5 * step else hi
    return lo, hi


# --------------------------------------------------------------------------- panel items
@dataclass
class _Item:
    kind: str
    x: np.ndarray
    y: np.ndarray
    style: dict = field(default_factory=dict)
    label: str | None = None


class Panel:
    """One plot: axes, items, legend.  Add items, then the figure renders it."""

    def __init__(self, *, title: str = "", xlabel: str = "", ylabel: str = "", xlog: bool = False,
                 ylog: bool = False, xlim=None, ylim=None, legend: str = "upper left", background: str = "#ffffff",
                 grid: bool = True):
        self.title, self.xlabel, self.ylabel = title, xlabel, ylabel
        self.xlog, self.ylog, self.xlim, self.ylim = xlog, ylog, xlim, ylim
        self.legend, self.background, self.grid = legend, background, grid
        self.items: list[_Item] = []
        self.notes: list[tuple[str, str, str]] = []  # (text, corner, colour)
        self.top_axis = None  # (function x -> top value, label)
        self.include_x: tuple[float, ...] = ()
        self.include_y: tuple[float, ...] = ()

    # ----------------------------------------------------------------- items
    def line(self, x, y, *, color: str, width: float = 1.6, dash: str | None = None, label: str | None = None,
             opacity: float = 1.0) -> None:
        self.items.append(_Item("line", _arr(x), _arr(y), {"color": color, "width": width, "dash": dash,
                                                          "opacity": opacity}, label))

    def markers(self, x, y, *, color: str, shape: str = "circle", size: float = 3.2, filled: bool = True,
                label: str | None = None) -> None:
        self.items.append(_Item("markers", _arr(x), _arr(y), {"color": color, "shape": shape, "size": size,
                                                             "filled": filled}, label))

    def errorbars(self, x, y, low, high, *, color: str, vertical: bool = True) -> None:
        """Bars from ``low`` to ``high`` (absolute values) at each point, vertical or horizontal."""
        self.items.append(_Item("errorbars", _arr(x), _arr(y), {"color": color, "low": _arr(low), "high": _arr(high),
                                                               "vertical": vertical}))

    def band(self, x_lo, x_hi, y_lo, y_hi, *, color: str, opacity: float = 0.22, label: str | None = None) -> None:
        """The polygon through (x_lo, y_lo) forward and (x_hi, y_hi) back: a band around a curve."""
        xs = np.concatenate([_arr(x_lo), _arr(x_hi)[::-1]])
        ys = np.concatenate([_arr(y_lo), _arr(y_hi)[::-1]])
        self.items.append(_Item("band", xs, ys, {"color": color, "opacity": opacity}, label))

    def hline(self, y: float, *, color: str, dash: str | None = "5,4", width: float = 1.0,
              label: str | None = None, include: bool = True) -> None:
        self.items.append(_Item("hline", _arr([]), _arr([y]), {"color": color, "dash": dash, "width": width}, label))
        if include:
            self.include_y += (float(y),)

    def vlines(self, x, *, color: str, width: float = 0.5, opacity: float = 1.0) -> None:
        """Full-height vertical lines (timing lines of a strip), not part of the limits."""
        self.items.append(_Item("vlines", _arr(x), _arr([]), {"color": color, "width": width, "opacity": opacity}))

    def text(self, x: float, y: float, text: str, *, color: str = "#222222", size: float = 11.0,
             anchor: str = "start", baseline: str = "middle", box: str | None = None) -> None:
        """Text at a data point (``baseline``: top, middle, bottom); ``box`` fills a box behind it."""
        self.items.append(_Item("text", _arr([x]), _arr([y]), {"text": text, "color": color, "size": size,
                                                              "anchor": anchor, "baseline": baseline, "box": box}))

    def note(self, text: str, corner: str = "lower right", color: str = "#444444") -> None:
        self.notes.append((text, corner, color))

    # ----------------------------------------------------------------- rendering
    def _limits(self):
        xs, ys = [], []
        for it in self.items:
            if it.kind in ("line", "markers", "band"):
                ok = np.isfinite(it.x) & np.isfinite(it.y)
                xs.append(it.x[ok])
                ys.append(it.y[ok])
            elif it.kind == "errorbars":
                xs.append(it.x)
                ys.append(it.y)
                (ys if it.style["vertical"] else xs).extend([it.style["low"], it.style["high"]])
        xlim = self.xlim or data_limits(xs, self.xlog, include=self.include_x)
        ylim = self.ylim or data_limits(ys, self.ylog, include=self.include_y)
        return xlim, ylim

    def render(self, x0: float, y0: float, width: float, height: float, uid: str) -> str:
        left, right = x0 + MARGIN["left"], x0 + width - MARGIN["right"]
        top = y0 + MARGIN["top"] + (30.0 if self.top_axis else 0.0)
        bottom = y0 + height - MARGIN["bottom"]
        (xl0, xl1), (yl0, yl1) = self._limits()
        sx = Scale(xl0, xl1, self.xlog, left, right)
        sy = Scale(yl0, yl1, self.ylog, bottom, top)
        out = [f'<g class="panel">',
               f'<clipPath id="c{uid}"><rect x="{_f(left)}" y="{_f(top)}" width="{_f(right - left)}" '
               f'height="{_f(bottom - top)}"/></clipPath>',
               f'<rect x="{_f(left)}" y="{_f(top)}" width="{_f(right - left)}" height="{_f(bottom - top)}" '
               f'fill="{self.background}" stroke="none"/>']
        out += self._axes(sx, sy, left, right, top, bottom)
        out.append(f'<g clip-path="url(#c{uid})">')
        for it in self.items:
            out.append(_draw(it, sx, sy, top, bottom))
        out.append("</g>")
        out.append(f'<rect x="{_f(left)}" y="{_f(top)}" width="{_f(right - left)}" height="{_f(bottom - top)}" '
                   f'fill="none" stroke="#555555" stroke-width="0.8"/>')
        out += self._legend(left, right, top, bottom)
        out += self._notes(left, right, top, bottom)
        if self.title:
            out.append(_text(left, y0 + 16.0, self.title, size=12.5, weight="bold"))
        out.append("</g>")
        return "\n".join(out)

    def _axes(self, sx, sy, left, right, top, bottom) -> list[str]:
        out = []
        grid, marks = [], []
        # x ticks below the bottom edge, y ticks left of the left edge: (grid line, tick mark, label place)
        sides = ((sx, 6, lambda p: f"M{_f(p)} {_f(top)}V{_f(bottom)}", lambda p, t: f"M{_f(p)} {_f(bottom)}v{t}",
                  lambda p: (p, bottom + 15.0, "middle")),
                 (sy, 5, lambda p: f"M{_f(left)} {_f(p)}H{_f(right)}", lambda p, t: f"M{_f(left)} {_f(p)}h{-t}",
                  lambda p: (left - 6.0, p + 3.5, "end")))
        for scale, count, grid_line, mark, place in sides:
            for v, lab, major in scale.ticks(count):
                p = float(scale(v))
                if self.grid:
                    grid.append(grid_line(p))
                marks.append(mark(p, 4 if major else 2.5))
                if lab:
                    x, y, anchor = place(p)
                    out.append(_text(x, y, lab, size=10.5, anchor=anchor))
        if grid:
            out.insert(0, f'<path d="{"".join(grid)}" stroke="#000000" stroke-opacity="0.09" stroke-width="1"/>')
        out.append(f'<path d="{"".join(marks)}" stroke="#555555" stroke-width="0.8"/>')
        if self.xlabel:
            out.append(_text((left + right) / 2, bottom + 33.0, self.xlabel, size=11.5, anchor="middle"))
        if self.ylabel:
            cy = (top + bottom) / 2
            out.append(f'<text transform="translate({_f(left - 46.0)},{_f(cy)}) rotate(-90)" text-anchor="middle" '
                       f'font-size="11.5" fill="#222222">{escape(self.ylabel)}</text>')
        if self.top_axis:
            fn, label = self.top_axis
            lo, hi = fn(sx.lo), fn(sx.hi)
            step = nice_step(abs(hi - lo), 6)
            v = math.ceil(min(lo, hi) / step) * step
            while v <= max(lo, hi) + 1e-9 * step:
                p = left + (v - lo) / (hi - lo) * (right - left)
                out.append(f'<path d="M{_f(p)} {_f(top)}v-4" stroke="#555555" stroke-width="0.8"/>')
                out.append(_text(p, top - 6.0, tick_text(v, step), size=10, anchor="middle"))
                v += step
            out.append(_text((left + right) / 2, top - 20.0, label, size=10.5, anchor="middle", color="#444444"))
        return out

    def _legend(self, left, right, top, bottom) -> list[str]:
        entries = [it for it in self.items if it.label]
        if not entries or self.legend is None:
            return []
        size = 10.5
        row = 15.0
        w = 34.0 + max(text_width(it.label, size) for it in entries)
        h = 6.0 + row * len(entries)
        x = left + 6.0 if "left" in self.legend else right - 6.0 - w
        y = top + 6.0 if "upper" in self.legend else bottom - 6.0 - h
        out = [f'<rect x="{_f(x)}" y="{_f(y)}" width="{_f(w)}" height="{_f(h)}" fill="#ffffff" '
               f'fill-opacity="0.85" stroke="#bbbbbb" stroke-width="0.6"/>']
        for i, it in enumerate(entries):
            cy = y + 3.0 + row * (i + 0.5)
            st = it.style
            if it.kind == "markers":
                out.append(_marker(x + 14.0, cy, st["shape"], st["size"], st["color"], st["filled"]))
            elif it.kind == "band":
                out.append(f'<rect x="{_f(x + 5)}" y="{_f(cy - 5)}" width="18" height="10" fill="{st["color"]}" '
                           f'fill-opacity="{st["opacity"]}"/>')
            else:
                dash = f' stroke-dasharray="{st["dash"]}"' if st.get("dash") else ""
                out.append(f'<path d="M{_f(x + 5)} {_f(cy)}h18" stroke="{st["color"]}" '
                           f'stroke-width="{st.get("width", 1.5)}"{dash}/>')
            out.append(_text(x + 28.0, cy + 3.8, it.label, size=size))
        return out

    def _notes(self, left, right, top, bottom) -> list[str]:
        out = []
        corners: dict[str, int] = {}
        for text, corner, col in self.notes:
            k = corners.get(corner, 0)
            corners[corner] = k + 1
            anchor = "start" if "left" in corner else "end"
            x = left + 6.0 if anchor == "start" else right - 6.0
            y = (top + 15.0 + 14.0 * k) if "upper" in corner else (bottom - 7.0 - 14.0 * k)
            w = text_width(text, 10.0) + 6.0
            bx = x - 3.0 if anchor == "start" else x - w + 3.0
            out.append(f'<rect x="{_f(bx)}" y="{_f(y - 10.5)}" width="{_f(w)}" height="14" fill="#ffffff" '
                       f'fill-opacity="0.8"/>')
            out.append(_text(x, y, text, size=10.0, anchor=anchor, color=col))
        return out


def _arr(v) -> np.ndarray:
    return np.asarray(v, dtype=float).ravel()


def _text(x, y, text, *, size=11.0, anchor="start", color="#222222", weight=None) -> str:
    w = f' font-weight="{weight}"' if weight else ""
    return (f'<text x="{_f(x)}" y="{_f(y)}" font-size="{size}" text-anchor="{anchor}" fill="{color}"{w}>'
            f"{escape(text)}</text>")


def _runs(px: np.ndarray, py: np.ndarray) -> list[str]:
    """Point lists of the finite runs of a polyline."""
    ok = np.isfinite(px) & np.isfinite(py)
    out = []
    if not ok.any():
        return out
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a >= 1:
            out.append(" ".join(f"{u:.1f},{v:.1f}" for u, v in zip(px[a:b], py[a:b])))
    return out


def _marker(x, y, shape, size, color, filled) -> str:
    fill = color if filled else "none"
    if shape == "square":
        return (f'<rect x="{_f(x - size)}" y="{_f(y - size)}" width="{_f(2 * size)}" height="{_f(2 * size)}" '
                f'fill="{fill}" stroke="{color}" stroke-width="1"/>')
    if shape == "triangle":
        return (f'<path d="M{_f(x)} {_f(y - 1.2 * size)}L{_f(x + size)} {_f(y + 0.8 * size)}H{_f(x - size)}Z" '
                f'fill="{fill}" stroke="{color}" stroke-width="1"/>')
    return f'<circle cx="{_f(x)}" cy="{_f(y)}" r="{_f(size)}" fill="{fill}" stroke="{color}" stroke-width="1"/>'


def _draw(it: _Item, sx: Scale, sy: Scale, top: float, bottom: float) -> str:
    st = it.style
    if it.kind == "line":
        px, py = sx(it.x), sy(it.y)
        dash = f' stroke-dasharray="{st["dash"]}"' if st["dash"] else ""
        op = f' stroke-opacity="{st["opacity"]}"' if st["opacity"] != 1 else ""
        return "".join(f'<polyline points="{pts}" fill="none" stroke="{st["color"]}" stroke-width="{st["width"]}" '
                       f'stroke-linejoin="round"{dash}{op}/>' for pts in _runs(px, py))
    if it.kind == "markers":
        px, py = sx(it.x), sy(it.y)
        ok = np.isfinite(px) & np.isfinite(py)
        return "".join(_marker(u, v, st["shape"], st["size"], st["color"], st["filled"])
                       for u, v in zip(px[ok], py[ok]))
    if it.kind == "band":
        px, py = sx(it.x), sy(it.y)
        ok = np.isfinite(px) & np.isfinite(py)
        if ok.sum() < 3:
            return ""
        pts = " ".join(f"{u:.1f},{v:.1f}" for u, v in zip(px[ok], py[ok]))
        return f'<polygon points="{pts}" fill="{st["color"]}" fill-opacity="{st["opacity"]}" stroke="none"/>'
    if it.kind == "errorbars":
        segs = []
        vertical = st["vertical"]
        along, across = (sy, sx) if vertical else (sx, sy)  # the bar runs along one axis
        for x, y, lo, hi in zip(it.x, it.y, st["low"], st["high"]):
            a, b, c = float(across(x if vertical else y)), float(along(lo)), float(along(hi))
            if not all(map(math.isfinite, (a, b, c))):
                continue
            if vertical:
                segs.append(f"M{_f(a)} {_f(b)}V{_f(c)}M{_f(a - 3)} {_f(b)}h6M{_f(a - 3)} {_f(c)}h6")
            else:
                segs.append(f"M{_f(b)} {_f(a)}H{_f(c)}M{_f(b)} {_f(a - 3)}v6M{_f(c)} {_f(a - 3)}v6")
        return f'<path d="{"".join(segs)}" stroke="{st["color"]}" stroke-width="1" fill="none"/>' if segs else ""
    if it.kind == "hline":
        p = float(sy(it.y[0]))
        if not math.isfinite(p):
            return ""
        dash = f' stroke-dasharray="{st["dash"]}"' if st["dash"] else ""
        return (f'<path d="M{_f(sx.p0)} {_f(p)}H{_f(sx.p1)}" stroke="{st["color"]}" stroke-width="{st["width"]}"'
                f"{dash}/>")
    if it.kind == "vlines":
        px = sx(it.x)
        d = "".join(f"M{u:.1f} {_f(top)}V{_f(bottom)}" for u in px[np.isfinite(px)])
        return (f'<path d="{d}" stroke="{st["color"]}" stroke-width="{st["width"]}" stroke-opacity="{st["opacity"]}"/>'
                if d else "")
    if it.kind == "text":
        px, py = float(sx(it.x[0])), float(sy(it.y[0]))
        shift = {"top": st["size"] * 0.85, "middle": st["size"] * 0.35, "bottom": -2.0}[st["baseline"]]
        out = ""
        if st["box"]:
            w = text_width(st["text"], st["size"]) + 8.0
            bx = {"start": px - 4.0, "middle": px - w / 2, "end": px - w + 4.0}[st["anchor"]]
            out = (f'<rect x="{_f(bx)}" y="{_f(py + shift - st["size"] - 1)}" width="{_f(w)}" '
                   f'height="{_f(st["size"] + 5)}" rx="3" fill="{st["box"]}" stroke="#8c7f93" stroke-width="0.6"/>')
        return out + _text(px, py + shift, st["text"], size=st["size"], anchor=st["anchor"], color=st["color"])
    raise ValueError(it.kind)  # pragma: no cover - every kind above


class Figure:
    """A grid of panels (``cols`` per row, each ``width / cols`` by ``panel_height`` pixels)."""

    def __init__(self, width: float = 900.0, panel_height: float = 300.0, cols: int = 1, title: str = "",
                 footer: str = ""):
        self.width, self.panel_height, self.cols = float(width), float(panel_height), max(1, int(cols))
        self.title, self.footer = title, footer
        self.panels: list[Panel] = []

    def panel(self, **options) -> Panel:
        p = Panel(**options)
        self.panels.append(p)
        return p

    def _footer_lines(self) -> list[str]:
        """The footer broken into lines that fit the width."""
        if not self.footer:
            return []
        fit = max(20, int((self.width - 20.0) / (CHAR_WIDTH * 10.5)))
        lines, line = [], ""
        for word in self.footer.split():
            if line and len(line) + 1 + len(word) > fit:
                lines.append(line)
                line = word
            else:
                line = f"{line} {word}" if line else word
        return lines + [line]

    @property
    def height(self) -> float:
        rows = max(1, math.ceil(len(self.panels) / self.cols))
        foot = 14.0 * len(self._footer_lines()) + (6.0 if self.footer else 0.0)
        return (24.0 if self.title else 0.0) + rows * self.panel_height + foot

    def svg(self, uid: str = "f") -> str:
        """The figure as a standalone SVG document (``uid`` keeps clip ids unique on a page)."""
        w, h = self.width, self.height
        head = 24.0 if self.title else 0.0
        pw = w / self.cols
        parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0f}" height="{h:.0f}" '
                 f'viewBox="0 0 {w:.0f} {h:.0f}" font-family="{FONT}">',
                 f'<rect width="{w:.0f}" height="{h:.0f}" fill="#ffffff"/>']
        if self.title:
            parts.append(_text(10.0, 17.0, self.title, size=13.5, weight="bold"))
        for i, p in enumerate(self.panels):
            r, c = divmod(i, self.cols)
            parts.append(p.render(c * pw, head + r * self.panel_height, pw, self.panel_height, f"{uid}{i}"))
        for k, line in enumerate(reversed(self._footer_lines())):
            parts.append(_text(10.0, h - 6.0 - 14.0 * k, line, size=10.5, color="#444444"))
        parts.append("</svg>")
        return "\n".join(parts)
