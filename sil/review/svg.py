"""SVG figures for the report (matplotlib, reproducible bytes: no date, fixed hash salt)."""

from __future__ import annotations

import io
import math
import os
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.artist import Artist  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402

from ctrlgen.sil.review.html import SIGNAL_UNITS  # noqa: E402

plt.rcParams.update({"svg.hashsalt": "ctrlgen", "svg.fonttype": "none", "font.size": 8, "axes.grid": True, "grid.alpha": 0.3})


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def _decade(x: float, pos=None) -> str:
    """10 to the power of a decade's exponent in plain text (10⁻⁵), nothing between decades:
    matplotlib's log labels are mathtext, parsed and laid out at every drawing of a figure."""
    if x <= 0 or abs(math.log10(x) - round(math.log10(x))) > 1e-9:
        return ""
    return "10" + str(round(math.log10(x))).translate(_SUPERSCRIPT)


def log_labels(axis) -> None:
    """Plain-text decade labels on a log ``axis`` (ax.xaxis or ax.yaxis)."""
    axis.set_major_formatter(FuncFormatter(_decade))


MAX_POINTS = 2000  # per drawn line: about two points per pixel of the figure; the SVG stays light


class _TightBox(Artist):
    """The figure's tight box, measured as the figure's last artist while it is drawn, with the
    renderer that draws it: every text's extent is then known, not measured again."""

    def __init__(self):
        super().__init__()
        self.set_in_layout(False)
        self.set_zorder(math.inf)
        self.box = None

    def draw(self, renderer) -> None:
        self.box = self.get_figure().get_tightbbox(renderer)


_SIZE = re.compile(rb'width="[\d.]+pt" height="([\d.]+)pt" viewBox="0 0 [\d.]+ [\d.]+"')


def save(fig, path: Path, pad: float = 0.05) -> Path:
    """Write to a temporary name, then rename: never a partial file. The view box is the tight
    box (every label inside it, whatever the figure's margins) with ``pad`` inches around."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    fig.set_layout_engine(None)  # (a done tight_layout would have savefig draw the figure again)
    box = fig.add_artist(_TightBox())
    buf = io.BytesIO()
    fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    b = box.box.padded(pad)
    svg = buf.getvalue()
    height = float(_SIZE.search(svg).group(1))  # (points: the SVG is drawn at 72 dpi, y down)
    x0, y0, w, h = (f"{v * 72:g}" for v in (b.x0, 0, b.width, b.height))
    y0 = f"{height - b.y1 * 72:g}"
    svg = _SIZE.sub(f'width="{w}pt" height="{h}pt" viewBox="{x0} {y0} {w} {h}"'.encode(), svg, count=1)
    tmp.write_bytes(svg)
    os.replace(tmp, path)
    return path


def envelope(t, e, buckets: int = 1000):
    """``(t, e)`` reduced to the smallest and largest value of each of ``buckets`` runs of
    samples, in time order: a screen's width of points that keeps every peak."""
    t, e = np.asarray(t), np.asarray(e)
    n = len(t)
    if n <= 2 * buckets:
        return t, e
    edges = np.linspace(0, n, buckets + 1).astype(int)
    idx = []
    for a, b in zip(edges[:-1], edges[1:]):
        lo, hi = a + int(np.argmin(e[a:b])), a + int(np.argmax(e[a:b]))
        idx += sorted({lo, hi})
    return t[idx], e[idx]


def differences(fixed, ideal) -> dict[str, np.ndarray]:
    """fixed - ideal of u, y1 and y2 at the samples, the series the error plots draw."""
    pairs = {"u": (fixed.u, ideal.u), "y1": (fixed.y[:, 0], ideal.y[:, 0]), "y2": (fixed.y[:, 1], ideal.y[:, 1])}
    return {name: np.asarray(a) - np.asarray(b) for name, (a, b) in pairs.items()}


def error_band(fixed, ideal, bound: dict[str, float], path: Path, title: str) -> Path:
    """fixed - float (the ideal design) for u, y1, y2 at the samples, with the proven bound
    |fixed - ideal| <= rounding bound + coefficient bound drawn as a band."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    for ax, (name, e) in zip(axes, differences(fixed, ideal).items()):
        B = bound[name]
        ax.fill_between(
            [fixed.t[0], fixed.t[-1]],
            -B,
            B,
            color="tab:green",
            alpha=0.15,
            lw=0,
            label=f"proven bound ±{B:.3g} {SIGNAL_UNITS[name]}",
        )
        ax.plot(*envelope(fixed.t, e), lw=0.7, color="tab:blue", label=f"{name} fixed − float (max |·| {np.abs(e).max():.3g})")
        ax.set_ylabel(f"Δ{name} ({SIGNAL_UNITS[name]})")
        ax.legend(fontsize=7, loc="upper right")
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")
    fig.subplots_adjust(left=0.1, right=0.97, top=0.93, bottom=0.09, hspace=0.15)
    return save(fig, path)


def trajectories(
    runs: dict[str, object], path: Path, title: str, window: tuple[float, float] | None = None, reference=None
) -> Path:
    """Positions y1 (full), y2 (dashed) on top, u below, for each labelled run; fixed-point
    runs (label containing 'C') drawn thin and dotted on top of the float ones. ``reference``:
    a C run's label -> the float run it is compared with; each such C run's residual (C minus
    float, at the samples) is drawn below, positions and u apart."""
    pairs = {k: v for k, v in (reference or {}).items() if k in runs}
    n = 4 if pairs else 2
    fig, axes = plt.subplots(n, 1, figsize=(8, 5.5 if n == 2 else 8), sharex=True, height_ratios=[2, 1.4, 1, 1][:n])
    ax1, ax2 = axes[0], axes[1]
    for k, (label, tr) in enumerate(runs.items()):
        t, y, u = tr.t_fine, tr.y_fine, tr.u_fine
        if window:
            sel = (t >= window[0]) & (t <= window[1])
            t, y, u = t[sel], y[sel], u[sel]
        step = max(1, len(t) // MAX_POINTS)
        t, y, u = t[::step], y[::step], u[::step]
        fixed = " C" in label
        kw = {"lw": 0.8, "ls": ":", "color": "k" if "32" in label else "tab:gray"} if fixed else {"lw": 1.0, "color": f"C{k}"}
        ax1.plot(t, y[:, 0], label=f"y1 {label}", **kw)
        ax1.plot(t, y[:, 1], label=f"y2 {label}", **(kw | {"ls": ":" if fixed else "--"}))
        ax2.plot(t, u, label=f"u {label}", **kw)
    ax1.set_ylabel("position (m)")
    ax1.set_title(title)
    ax1.legend(fontsize=6, ncol=2)
    ax2.set_ylabel("u (sqrt(N m))")
    ax2.legend(fontsize=6)
    if pairs:
        _residuals(axes[2], axes[3], runs, pairs, window)
    axes[-1].set_xlabel("t (s)")
    fig.subplots_adjust(left=0.1, right=0.97, top=0.95 if pairs else 0.93, bottom=0.07 if pairs else 0.09, hspace=0.15)
    return save(fig, path)


def _residuals(ay, au, runs, pairs, window) -> None:
    for k, (label, ref) in enumerate(pairs.items()):
        c = runs[label]
        m = min(len(c.t), len(ref.t))
        t, dy, du = c.t[:m], c.y[:m] - ref.y[:m], c.u[:m] - ref.u[:m]
        if window:
            sel = (t >= window[0]) & (t <= window[1])
            t, dy, du = t[sel], dy[sel], du[sel]
        color = ("k", "tab:orange", "tab:purple", "tab:green")[k % 4]
        ay.plot(*envelope(t, dy[:, 0], 300), lw=0.6, color=color, label=f"y1 {label} − float")
        ay.plot(*envelope(t, dy[:, 1], 300), lw=0.6, ls="--", color=color, label=f"y2 {label} − float")
        au.plot(*envelope(t, du, 300), lw=0.6, color=color, label=f"u {label} − float")
    ay.set_ylabel("Δ position (m)")
    au.set_ylabel("Δu (sqrt(N m))")
    ay.legend(fontsize=6, ncol=2)
    au.legend(fontsize=6)


def bode(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: Path, title: str, ylabel: str) -> Path:
    """Magnitude in dB over frequency (rad/s), one curve per label."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, (w, mag) in curves.items():
        ax.semilogx(w, 20 * np.log10(np.abs(mag)), lw=1.0, label=label)
    log_labels(ax.xaxis)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7)
    fig.subplots_adjust(left=0.1, right=0.97, top=0.93, bottom=0.09, hspace=0.15)
    return save(fig, path)


def staircase(t_ramp, u_ramp, t_stairs, u_stairs, path: Path, title: str) -> Path:
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t_ramp, u_ramp, lw=1.0, label="ideal first-order hold (ramp between u_k and u_k+1)")
    ax.step(t_stairs, u_stairs, where="post", lw=1.0, color="k", label="DAC staircase: generated C's ramp(j)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("u (sqrt(N m))")
    ax.set_title(title)
    ax.legend(fontsize=7)
    fig.subplots_adjust(left=0.1, right=0.97, top=0.93, bottom=0.09, hspace=0.15)
    return save(fig, path)
