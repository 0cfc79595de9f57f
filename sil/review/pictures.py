"""The plan's pictures on a controller page: headroom per variable and accumulator, the
coefficients' relative errors, the rounding bound's parts, the z-plane of the float and the
quantized closed loops. Each chart is drawn from a data function of the plan (tested on its
own), so the bars are the plan's numbers.

The axes' titles are placed at y = 1 (none of these axes has ticks or an offset above it), which
spares matplotlib its search, at every layout and drawing, for what a title might overlap."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.transforms import ScaledTranslation

from ctrlgen.sil.review.html import SIGNAL_UNITS
from ctrlgen.sil.review.svg import differences, log_labels, plt, save

EXACT_FLOOR = 1e-12  # where an exact coefficient's bar ends on the log axis when every one is exact


def headroom_data(plan) -> tuple[list[tuple[str, float]], list[tuple[str, float]]]:
    """(variables, accumulators): each (name, headroom in bits), smallest first; a variable
    that is always 0 (infinite headroom) is left out."""
    vs = [(v, plan.headroom_bits(v)) for v in plan.formats if math.isfinite(plan.headroom_bits(v))]
    accs = [(a.target, plan.acc_headroom_bits(a)) for a in plan.assigns]
    return sorted(vs, key=lambda x: (x[1], x[0])), sorted(accs, key=lambda x: (x[1], x[0]))


def coefficient_errors(plan) -> list[tuple[str, float]]:
    """Every term of every assignment as ("target: source", relative error), largest first."""
    rows = [(f"{a.target}: {t.source}", t.rel_error) for a in plan.assigns for t in a.terms]
    return sorted(rows, key=lambda x: (-x[1], x[0]))


def bound_parts(plan) -> tuple[str, float, list[tuple[str, float]]]:
    """(tracked output, its rounding bound, the bound's parts largest first: (source, value))."""
    names = [(f"input {s[2:]}" if s.startswith("q_") else f"rounding of {s[2:]}", v) for s, v in plan.bound_sources]
    return plan.tracked, plan.error_bound[plan.tracked], names


def z_poles(plan) -> tuple[np.ndarray, np.ndarray]:
    """The plan's closed-loop poles, ideal and quantized coefficients, in the z-plane:
    z = exp(s h) of the poles the plan holds as s = log(z)/h (the C header prints these s);
    a pole at s = -inf (a residue state's z = 0) is z = 0."""
    h = plan.program.h

    def z(s):
        s = np.asarray(s, dtype=complex)
        out = np.exp(np.where(np.isfinite(s.real), s, 0) * h)
        return np.where(np.isfinite(s.real), out, 0)

    return z(plan.ideal_poles), z(plan.quantized_poles)


def _height(n: int) -> float:
    return 0.9 + 0.13 * n


def _names_width(names: list[str]) -> float:
    """Inches a column of names at 5 pt takes left of its axes (at most 0.6 em a character)."""
    return max([len(n) for n in names] + [1]) * 0.6 * 5 / 72 + 0.1


def _margins(fig, widths: list[float], top: float = 0.3, bottom: float = 0.42) -> None:
    """Place the axes of one row left to right, each ``widths[i]`` inches of names to its left,
    ``top`` and ``bottom`` inches for the titles and the x axis: the layout a tight_layout
    would find, without measuring every text once more (the view box, measured at drawing,
    holds every text whatever these margins are)."""
    W, H = fig.get_size_inches()
    right = 0.15
    ax_w = (W - sum(widths) - right) / len(widths)
    fig.subplots_adjust(
        left=widths[0] / W,
        right=1 - right / W,
        top=1 - top / H,
        bottom=bottom / H,
        wspace=(sum(widths[1:]) / max(len(widths) - 1, 1)) / ax_w,
    )


def _row_names(ax, names: list[str]) -> None:
    """Each bar's name left of the axes, as a text in the bar's row: a tick per row would be
    five artists (two marks, a grid line, two labels), measured at every layout and drawing."""
    ax.set_yticks([])
    left = ax.get_yaxis_transform() + ScaledTranslation(-3 / 72, 0, ax.get_figure().dpi_scale_trans)
    for k, name in enumerate(names):
        ax.text(0, k, name, transform=left, ha="right", va="center", fontsize=5, clip_on=False)


def headroom_chart(variables, accumulators, margin: int, path: Path, title: str) -> Path:
    """Horizontal bars, smallest headroom on top, the plan's margin as a line."""
    n = max(len(variables), len(accumulators), 1)
    fig, axes = plt.subplots(1, 2, figsize=(8, _height(n)))
    for ax, rows, what in ((axes[0], variables, "variable"), (axes[1], accumulators, "accumulator of the assignment to")):
        names, bits = [r[0] for r in rows], [r[1] for r in rows]
        y = np.arange(len(rows))
        ax.barh(y, bits, color=["tab:red" if b < margin else "tab:blue" for b in bits], height=0.7)
        ax.axvline(margin, color="k", ls="--", lw=0.8, label=f"plan margin {margin} bit(s)")
        for k, b in enumerate(bits):
            ax.text(b, k, f" {b:.2f}", va="center", fontsize=5)
        _row_names(ax, names)
        ax.set_ylim(len(rows) - 0.5, -0.5)
        ax.set_xlim(0, max(bits + [margin]) * 1.18 + 0.5)
        ax.set_xlabel("headroom (bits)")
        ax.set_title(f"{what}", fontsize=7, y=1.0)
        ax.legend(fontsize=6, loc="upper right")  # (the smallest bars are on top)
    fig.suptitle(title, fontsize=8)
    _margins(fig, [_names_width([r[0] for r in variables]), _names_width([r[0] for r in accumulators]) + 0.2], top=0.5)
    return save(fig, path)


def coefficient_chart(rows, path: Path, title: str) -> Path:
    """One horizontal bar per term, largest relative error on top, on a log axis; an exact
    coefficient (error 0) is a stub marked "exact"."""
    fig, ax = plt.subplots(figsize=(8, _height(len(rows))))
    y = np.arange(len(rows))
    nonzero = [e for _, e in rows if e > 0]
    # a decade below the smallest error: where an exact coefficient's stub ends
    floor = 10.0 ** (math.floor(math.log10(min(nonzero))) - 1) if nonzero else EXACT_FLOOR
    vals = [max(e, floor) for _, e in rows]
    ax.barh(y, [v - floor / 2 for v in vals], left=floor / 2, height=0.7, color="tab:purple")
    for k, (_, e) in enumerate(rows):
        ax.text(vals[k], k, f" {e:.2g}" if e > 0 else " exact", va="center", fontsize=5)
    ax.set_xscale("log")
    log_labels(ax.xaxis)
    ax.set_xlim(floor / 2, max(vals + [floor * 10]) * 40)
    _row_names(ax, [r[0] for r in rows])
    ax.set_ylim(len(rows) - 0.5, -0.5)
    ax.set_xlabel("relative error |real − ideal| / |ideal| (1)")
    ax.set_title(title, y=1.0)
    _margins(fig, [_names_width([r[0] for r in rows])])
    return save(fig, path)


def bound_chart(tracked: str, total: float, parts, path: Path, title: str) -> Path:
    """The bound as one stacked bar of its parts (top) and the parts as sorted bars (below)."""
    unit = SIGNAL_UNITS.get(tracked, "")
    fig, (top, ax) = plt.subplots(
        2, 1, figsize=(8, 1.6 + 0.13 * len(parts)), gridspec_kw={"height_ratios": [1.0, max(2.0, 0.13 * len(parts))]}
    )
    left = 0.0
    for k, (name, v) in enumerate(parts):
        top.barh(0, v, left=left, color=f"C{k % 10}", edgecolor="w", lw=0.3)
        if v >= 0.06 * total:
            top.text(left + v / 2, 0, name.replace("rounding of ", ""), ha="center", va="center", fontsize=5, rotation=90)
        left += v
    top.set_xlim(0, max(total, left))
    top.set_yticks([])
    top.set_xlabel(f"|{tracked} fixed − float, same coefficients| bound ({unit}): the parts stacked, sum {left:.4g}")
    y = np.arange(len(parts))
    ax.barh(y, [v for _, v in parts], color=[f"C{k % 10}" for k in range(len(parts))], height=0.7)
    for k, (_, v) in enumerate(parts):
        ax.text(v, k, f" {v:.3g} ({v / total:.0%})", va="center", fontsize=5)
    _row_names(ax, [p[0] for p in parts])
    ax.set_ylim(len(parts) - 0.5, -0.5)
    ax.set_xlim(0, max([v for _, v in parts] + [0]) * 1.3 or 1)
    ax.set_xlabel(f"part of the bound on {tracked} ({unit})")
    top.set_title(title, y=1.0)
    H, gap = fig.get_size_inches()[1], 0.55  # (the stacked bar's x axis between the two)
    _margins(fig, [_names_width([p[0] for p in parts])])
    fig.subplots_adjust(hspace=gap / ((H - 0.3 - 0.42 - gap) / 2))
    return save(fig, path)


def zplane_chart(ideal, quantized, path: Path, title: str) -> Path:
    """The poles against the unit circle (left) and around the slowest ones (right)."""
    fig, axes = plt.subplots(1, 2, figsize=(8, 4))
    th = np.linspace(0, 2 * np.pi, 361)
    near0 = int(np.sum(np.abs(quantized) < 1e-6))
    for ax in axes:
        ax.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8, label="unit circle")
        ax.plot(ideal.real, ideal.imag, "x", color="tab:blue", ms=7, label="float design (ideal coefficients)")
        ax.plot(quantized.real, quantized.imag, "o", mfc="none", color="tab:red", ms=5, label="quantized coefficients")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
        ax.set_aspect("equal", adjustable="box")
    axes[0].set_xlim(-1.1, 1.1)
    axes[0].set_ylim(-1.1, 1.1)
    axes[0].set_title(f"z-plane ({near0} quantized pole(s) at |z| < 1e-6)", fontsize=7, y=1.0)
    # the zoom: the slow poles near z = 1 (where the period's dynamics are), else the largest |z|
    allz = np.concatenate([ideal, quantized])
    near1 = allz[(np.abs(allz) > 0.85) & (np.abs(np.angle(allz)) < 0.15)]
    if near1.size == 0:
        near1 = allz[np.argmax(np.abs(allz)) : np.argmax(np.abs(allz)) + 1]
    c = complex(float(np.mean([near1.real.min(), near1.real.max()])), 0.0)
    r = max(float(np.max(np.abs(near1 - c))) * 1.2, 0.01)
    axes[1].set_xlim(c.real - r, c.real + r)
    axes[1].set_ylim(-r, r)
    axes[1].set_title(
        f"near z = 1: max |z| float {np.max(np.abs(ideal)):.6f}, quantized {np.max(np.abs(quantized)):.6f}", fontsize=7, y=1.0
    )
    axes[0].legend(fontsize=6, loc="lower left")
    fig.suptitle(title, fontsize=8)
    _margins(fig, [0.6, 0.75], top=0.6, bottom=0.45)  # (y ticks and label left of each)
    return save(fig, path)


def peaks(t, e, buckets: int = 1000):
    """The largest ``e`` of each of ``buckets`` runs of samples, at its time: the upper edge a
    screen's width shows on a log axis."""
    t, e = np.asarray(t), np.asarray(e)
    if len(t) <= buckets:
        return t, e
    edges = np.linspace(0, len(t), buckets + 1).astype(int)
    idx = [a + int(np.argmax(e[a:b])) for a, b in zip(edges[:-1], edges[1:])]
    return t[idx], e[idx]


def error_log(fixed, ideal, bound: dict[str, float], path: Path, title: str) -> Path:
    """|fixed - float (the ideal design)| of u, y1, y2 on a log axis, the proven bound as a
    line: how far below the bound the error stays, which the linear plot cannot show."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    for ax, (name, d) in zip(axes, differences(fixed, ideal).items()):
        e = np.abs(d)
        B, unit = bound[name], SIGNAL_UNITS[name]
        floor = B * 1e-7
        ax.semilogy(
            *peaks(fixed.t, np.maximum(e, floor)),
            lw=0.7,
            color="tab:blue",
            label=f"|{name} fixed − float|, largest in each 1/1000 of the run (max {e.max():.3g})",
        )
        ax.axhline(B, color="tab:green", lw=1.0, label=f"proven bound {B:.3g} {unit}")
        ax.set_ylim(floor, B * 10)
        log_labels(ax.yaxis)
        ax.set_ylabel(f"|Δ{name}| ({unit})")
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_title(title, y=1.0)
    axes[-1].set_xlabel("t (s)")
    fig.subplots_adjust(left=0.1, right=0.97, top=0.93, bottom=0.09, hspace=0.15)
    return save(fig, path)
