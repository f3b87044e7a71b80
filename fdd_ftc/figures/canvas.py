"""What every figure shares: the canvas (size, fonts), line decimation, and :func:`save_figure`.

Figures are plain ``matplotlib.figure.Figure`` objects (no pyplot state; the Agg renderer), ``WIDTH_PX`` =
800 px wide at ``DPI`` = 100, so they read at README width without scaling. Text uses matplotlib's bundled
DejaVu Sans and mathtext, so the pixels do not depend on the fonts of the machine.

:func:`save_figure` writes a PNG atomically (`fdd_ftc.atomic`) and deterministically: no ``Software``
(matplotlib version) entry and no time in the metadata, fixed dpi and size, so the same inputs give the same
bytes. The figure's caption (``fig.get_label()``, set by every figure function) is stored in the PNG's
``Description`` text entry, where :mod:`fdd_ftc.report_page` reads it. A PNG above ``MAX_BYTES`` (300 kB) is
requantised to a 256-colour palette (Pillow, deterministic); if it is still too large, it is refused.
"""

from __future__ import annotations

import io
from contextlib import contextmanager
from pathlib import Path

import matplotlib
import matplotlib.image
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..atomic import atomic_path
from ..errors import ConfigError

WIDTH_PX = 800
DPI = 100
MAX_BYTES = 300_000
MAX_POINTS = 2000  # per line: min/max decimation above this keeps the envelope (chattering) at 800 px
RC = {
    "font.family": "DejaVu Sans",
    "font.size": 8.5,
    "axes.titlesize": 9,
    "axes.labelsize": 8.5,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.2,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
    "path.simplify": True,
    "svg.hashsalt": "fdd-ftc",
}


@contextmanager
def figure_style():
    """The project's matplotlib settings for the duration of a figure function (rcParams are global)."""
    with matplotlib.rc_context(RC):
        yield


def new_figure(height_px: int, *, width_px: int = WIDTH_PX, caption: str = "") -> Figure:
    """A white figure of ``width_px`` x ``height_px`` pixels with constrained layout; ``caption`` as its label."""
    fig = Figure(figsize=(width_px / DPI, height_px / DPI), dpi=DPI, layout="constrained")
    fig.set_label(caption)
    return fig


def decimate(t, y, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` unchanged when short; else per bin the first sample's time twice with the bin's min and max.

    A plain stride would alias a chattering torque into a thin line; the min/max pair of each of
    ``max_points / 2`` bins keeps the envelope a reader sees at full resolution. NaN samples are ignored
    within a bin (an all-NaN bin gives a gap).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = t.size
    if n <= max_points:
        return t, y
    bins = max_points // 2
    edges = np.linspace(0, n, bins + 1).astype(int)
    lo = np.full(bins, np.nan)
    hi = np.full(bins, np.nan)
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        seg = y[a:b]
        seg = seg[np.isfinite(seg)]
        if seg.size:
            lo[i], hi[i] = seg.min(), seg.max()
    tt = np.repeat(t[edges[:-1]], 2)
    yy = np.column_stack([lo, hi]).reshape(-1)
    return tt, yy


def envelope(t, y, bin_seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Per bin of ``bin_seconds``: the bin's start time and the max of ``|y|`` (NaN-free bins only).

    Used for tracking errors on a log axis, where ``|e|`` itself dips to 0 at every zero crossing.
    """
    t = np.asarray(t, dtype=float)
    y = np.abs(np.asarray(y, dtype=float))
    if t.size < 2:
        return t, y
    dt = float(t[1] - t[0])
    step = max(1, int(round(bin_seconds / dt)))
    starts = np.arange(0, t.size, step)
    with np.errstate(invalid="ignore"):
        peaks = np.array([np.nanmax(y[s : s + step]) if np.isfinite(y[s : s + step]).any() else np.nan for s in starts])
    return t[starts], peaks


def png_bytes(fig: Figure, caption: str | None = None) -> bytes:
    """The figure as deterministic PNG bytes (see the module docstring)."""
    caption = fig.get_label() if caption is None else caption
    meta = {"Software": None}
    if caption:
        meta["Description"] = caption
    # one Agg draw lays the figure out (constrained layout runs at the start of a draw) and renders it; the
    # positions it found are then frozen, because constrained layout moves the axes a little on every draw: drawing
    # the same figure again gives the same bytes as drawing a fresh copy once. (savefig would draw a second time;
    # the PNG is written from this draw's buffer as savefig's Agg path writes it: `image.imsave`, same bytes.)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    if fig.get_layout_engine() is not None:
        fig.set_layout_engine("none")
    buf = io.BytesIO()
    matplotlib.image.imsave(buf, canvas.buffer_rgba(), format="png", origin="upper", dpi=DPI, metadata=meta)
    data = buf.getvalue()
    if len(data) > MAX_BYTES:
        data = _palette_png(data, meta)
    return data


def _palette_png(data: bytes, meta: dict) -> bytes:
    from PIL import Image, PngImagePlugin

    img = Image.open(io.BytesIO(data)).convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    info = PngImagePlugin.PngInfo()
    for k, v in meta.items():
        if v is not None:
            info.add_text(k, v)
    out = io.BytesIO()
    img.save(out, format="PNG", optimize=True, pnginfo=info)
    return out.getvalue()


def save_figure(fig: Figure, path: str | Path, *, caption: str | None = None) -> Path:
    """Write ``fig`` to ``path`` (PNG) atomically and deterministically; return the path.

    ``caption`` defaults to the figure's label. Refuses (ConfigError) a PNG that stays above ``MAX_BYTES``.
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ConfigError("path", str(path), "figures are written as .png")
    data = png_bytes(fig, caption)
    if len(data) > MAX_BYTES:
        raise ConfigError("figure", str(path), f"the PNG is {len(data)} bytes, above the {MAX_BYTES}-byte limit; draw fewer points")
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path


def shade_intervals(ax, intervals, t_range=(-np.inf, np.inf), *, color: str = "#999999", alpha: float = 0.15,
                    label_first: bool = True) -> None:
    """Shade ``[(t0, t1, label), ...]`` on ``ax``, cut to ``t_range``; the labels go to the legend once each."""
    seen = set()
    lo, hi = t_range
    for t0, t1, text in intervals:
        t0, t1 = max(t0, lo), min(t1, hi)
        if t1 <= t0:
            continue
        lab = text if (label_first and text and text not in seen) else None
        seen.add(text)
        ax.axvspan(t0, t1, color=color, alpha=alpha, lw=0, label=lab)


def finite_limits(arrays, *, pad: float = 0.08, floor: float = 1e-12) -> tuple[float, float] | None:
    """Symmetric-ish y-limits covering every finite value of ``arrays`` (None when nothing is finite)."""
    vals = [np.asarray(a, dtype=float).ravel() for a in arrays]
    vals = np.concatenate([v[np.isfinite(v)] for v in vals]) if vals else np.array([])
    if vals.size == 0:
        return None
    lo, hi = float(vals.min()), float(vals.max())
    span = max(hi - lo, floor)
    return lo - pad * span, hi + pad * span


def decimate_band(t, lower, upper, max_points: int = MAX_POINTS, *, rms: bool = False):
    """A band ``(t, lower, upper)`` with at most ``max_points`` samples: per bin the mean of each edge.

    ``rms=True`` (for a ``±RMS`` band) takes the root of the bin's mean square instead, so a binned edge is
    still an RMS, over the runs and the bin's samples. Unlike the min/max of :func:`decimate`, a mean does
    not turn the sampling noise of a band estimated from few runs into a jagged envelope.
    """
    t = np.asarray(t, dtype=float)
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    if t.size <= max_points:
        return t, lower, upper
    edges = np.linspace(0, t.size, max_points + 1).astype(int)
    starts = edges[:-1]

    def binned(v):
        ok = np.isfinite(v)
        w = np.where(ok, v**2 if rms else v, 0.0)
        n = np.add.reduceat(ok.astype(float), starts)
        with np.errstate(invalid="ignore", divide="ignore"):
            m = np.add.reduceat(w, starts) / n
        m = np.where(n > 0, m, np.nan)
        return np.sqrt(m) if rms else m

    if rms:  # a ±RMS band is symmetric about 0
        hi = binned(upper)
        return t[starts], -hi, hi
    return t[starts], binned(lower), binned(upper)


def diverged_time(result, run: int) -> float:
    """``result.diverged_at[run]`` (the shared divergence convention) or inf when the result has none."""
    at = getattr(result, "diverged_at", None)
    if at is None:
        return float("inf")
    return float(np.asarray(at, dtype=float).reshape(-1)[run])
