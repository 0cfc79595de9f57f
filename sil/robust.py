"""Robustness next to the simulation: classic margins of the sampled loop and the stability
region of each controller in the (k, m2) plane, float and fixed point side by side.

Margins. The loop is broken at the plant input: L(z) = -K(z) P(z), with P the exact sampled
plant from the controller's output to its measurements (for the PFOH the output is the ramp's
end point u_{k+1} and the ramp's start is the previous one, a one-sample state) and K the
controller's linear map from the measurements to that output (output limits inactive). Gain,
phase and delay margins and the sensitivity peak Ms = max |1 / (1 + L)| (up to the Nyquist
frequency) come from python-control's stability_margins; the delay margin is the phase margin
over the crossover frequency, in seconds.

Stability region. The closed-loop spectral radius (ctrlgen.sil.batch.LoopRadius: the ideal program for
float, the quantized coefficients for 16 and 32 bits) on a grid of relative changes of k and
m2, and the interval of each parameter (the other nominal) over which it stays below 1, with
the edges found by bisection.
"""

from __future__ import annotations

import math

import control
import numpy as np

from ctrlgen.design.designs import Design
from ctrlgen.design.sampling import pfoh
from ctrlgen.fixed.linear import program_rows
from ctrlgen.pipeline import plan_controller, realize
from ctrlgen.realization.program import Program
from ctrlgen.sil.batch import LoopRadius
from ctrlgen.sil.effects import PlantEffects


def controller_ss(p: Program) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(Ac, Bc, Cc, Dc) of the program from its measurements to its hold's end variable."""
    rows = program_rows(p)
    ns = len(p.states)
    meas = slice(ns + 1, ns + len(p.inputs))  # inputs[0] is r
    Ac = np.array([rows[p.next_of(s)][:ns] for s in p.states]).reshape(ns, ns)
    Bc = np.array([rows[p.next_of(s)][meas] for s in p.states]).reshape(ns, -1)
    out = rows[p.hold[1]]
    return Ac, Bc, out[:ns].reshape(1, ns), out[meas].reshape(1, -1)


def plant_ss(d: Design, p: Program, plant=None):
    """Sampled plant from the controller's output to its measurements."""
    pl = plant or d.plant
    s = pfoh(pl.A, pl.B, p.h)
    C = pl.C if len(p.measures) == 2 else pl.C[1:2]
    if p.hold[0] == p.hold[1]:
        return s.Phi, s.Gamma, C, np.zeros((C.shape[0], 1))
    gs, ge = s.Gamma - s.Gamma1 / p.h, s.Gamma1 / p.h
    A = np.block([[s.Phi, gs], [np.zeros((1, 5))]])
    B = np.vstack([ge, [[1.0]]])
    return A, B, np.hstack([C, np.zeros((C.shape[0], 1))]), np.zeros((C.shape[0], 1))


def loop_transfer(d: Design, name: str, p: Program | None = None):
    """L = -K P as a python-control discrete state space (dt = h)."""
    p = p or realize(d, name)
    P = control.ss(*plant_ss(d, p), p.h)
    K = control.ss(*controller_ss(p), p.h)
    return -control.series(P, K)


def margins(d: Design, name: str, p: Program | None = None, points: int = 20000) -> dict:
    """Margins over every crossover (the state feedback loops are conditionally stable: gain
    may be lost as well as gained).

    L(e^{jwh}) is evaluated by python-control on a log grid up to the Nyquist frequency, and
    each crossing is refined by bisection. (python-control's stability_margins is not used: on
    these loops, with an integrator and states the measurements do not reach, its polynomial
    method falls back to frequency data and returned margins the closed-loop eigenvalues
    contradict.)

    gain_margin_up / _down: the smallest factor > 1 and the largest < 1 of the controller's
    gain that make the loop unstable (inf / 0 if none); phase_margin_deg: the smallest |phase
    distance| to -180 deg at a gain crossover; delay_margin_s: the smallest delay whose lag
    omega tau brings a gain crossover to -180 deg; sensitivity_peak: max |1 / (1 + L)|.
    """
    p = p or realize(d, name)
    L = loop_transfer(d, name, p)
    h = p.h
    f = lambda w: complex(L(np.exp(1j * w * h)))  # noqa: E731
    w = np.logspace(-5, math.log10(math.pi / h), points)
    Lw = np.asarray(L(np.exp(1j * w * h))).ravel()

    def refine(g, a: float, b: float) -> float:
        ga = g(a)
        for _ in range(60):
            m = 0.5 * (a + b)
            if (g(m) > 0) == (ga > 0):
                a = m
            else:
                b = m
        return 0.5 * (a + b)

    gms = []
    for i in np.flatnonzero(np.sign(Lw.imag[:-1]) != np.sign(Lw.imag[1:])):
        wc = refine(lambda x: f(x).imag, w[i], w[i + 1])
        if f(wc).real < 0:
            gms.append(-1.0 / f(wc).real)
    if abs(Lw[-1].imag) < 1e-9 * abs(Lw[-1]) and Lw[-1].real < 0:  # crossing at the Nyquist frequency
        gms.append(-1.0 / Lw[-1].real)
    pms, wgs = [], []
    mag = np.abs(Lw) - 1.0
    for i in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:])):
        wc = refine(lambda x: abs(f(x)) - 1.0, w[i], w[i + 1])
        pms.append((math.degrees(np.angle(f(wc))) + 180.0 + 180.0) % 360.0 - 180.0)
        wgs.append(wc)
    up = [g for g in gms if g > 1.0]
    down = [g for g in gms if g < 1.0]
    k = int(np.argmax(1.0 / np.abs(1.0 + Lw)))
    fine = np.linspace(w[max(k - 1, 0)], w[min(k + 1, len(w) - 1)], 2001)
    ms = float((1.0 / np.abs(1.0 + np.asarray(L(np.exp(1j * fine * h))).ravel())).max())
    return {
        "gain_margin_up": min(up) if up else math.inf,
        "gain_margin_down": max(down) if down else 0.0,
        "phase_margin_deg": min(abs(x) for x in pms) if pms else math.inf,
        "delay_margin_s": min(math.radians(x % 360.0) / wc for x, wc in zip(pms, wgs)) if pms else math.inf,
        "sensitivity_peak": float(ms),
        "gain_crossovers_rad_s": [float(x) for x in wgs],
    }


def _plant(d: Design, rel: dict[str, float]):
    return PlantEffects(mismatch=tuple(rel.items())).plant(d.config.plant)


def stable_interval(
    radius: LoopRadius, d: Design, param: str, lo: float = -0.6, hi: float = 2.0, n: int = 66
) -> tuple[float, float]:
    """Relative changes of ``param`` around 0 over which the loop stays stable (edges by bisection;
    the search range's end when no edge lies inside it)."""
    grid = np.linspace(lo, hi, n)
    st = np.array([radius(_plant(d, {param: float(x)})) < 1.0 for x in grid])
    i0 = int(np.argmin(np.abs(grid)))
    if not st[i0]:
        return (math.nan, math.nan)

    def edge(a: float, b: float) -> float:  # stable at a, unstable at b
        for _ in range(50):
            m = 0.5 * (a + b)
            if radius(_plant(d, {param: m})) < 1.0:
                a = m
            else:
                b = m
        return a

    left = i0
    while left > 0 and st[left - 1]:
        left -= 1
    right = i0
    while right < n - 1 and st[right + 1]:
        right += 1
    lo_e = grid[0] if left == 0 else edge(grid[left], grid[left - 1])
    hi_e = grid[-1] if right == n - 1 else edge(grid[right], grid[right + 1])
    return float(lo_e), float(hi_e)


def region(d: Design, name: str, word, n: int = 41, span: float = 0.5) -> dict:
    """Spectral radius on an n x n grid of relative changes of k and m2 in [-span, span]."""
    p = realize(d, name) if word == "float" else plan_controller(d, name, word).quantized_program()
    radius = LoopRadius(p, d.plant)
    axis = np.linspace(-span, span, n)
    rho = np.array([[radius(_plant(d, {"k": float(k), "m2": float(m)})) for k in axis] for m in axis])
    return {
        "axis": axis.tolist(),
        "rho": rho.tolist(),  # rows: m2, columns: k
        "stable_fraction": float((rho < 1.0).mean()),
        "k_interval": stable_interval(radius, d, "k"),
        "m2_interval": stable_interval(radius, d, "m2"),
    }


def robustness(d: Design, names, words=("float", 32, 16), n: int = 41) -> dict:
    out = {}
    for name in names:
        out[name] = {"margins": margins(d, name), "region": {str(w): region(d, name, w, n) for w in words}}
    return out


def format_robustness(r: dict) -> str:
    lines = [
        f"{'controller':<10} {'GM down':>8} {'GM up':>8} {'PM deg':>8} {'DM ms':>8} {'Ms':>7}   stable k range (m2 nominal), m2 range (k nominal): float | 32 | 16"
    ]
    for name, x in r.items():
        m = x["margins"]
        regs = " | ".join(
            f"k {100 * g['k_interval'][0]:+.1f}..{100 * g['k_interval'][1]:+.1f}%, m2 {100 * g['m2_interval'][0]:+.1f}..{100 * g['m2_interval'][1]:+.1f}%"
            for g in x["region"].values()
        )
        lines.append(
            f"{name:<10} {m['gain_margin_down']:>8.3g} {m['gain_margin_up']:>8.3g} {m['phase_margin_deg']:>8.3g} {1e3 * m['delay_margin_s']:>8.3g} {m['sensitivity_peak']:>7.3g}   {regs}"
        )
    lines.append("(search range -60..+200 %; a range end at it means no edge inside)")
    return "\n".join(lines) + "\n"


def plot_regions(r: dict, path) -> None:
    """rho = 1 contours in the (k, m2) plane, one panel per controller, one line per word."""
    import matplotlib.pyplot as plt

    from ctrlgen.sil.plots import _save

    fig, axes = plt.subplots(1, len(r), figsize=(4 * len(r), 3.6), squeeze=False)
    for ax, (name, x) in zip(axes[0], r.items()):
        for (word, g), ls in zip(x["region"].items(), ("-", "--", ":")):
            a = 100 * np.array(g["axis"])
            rho = np.array(g["rho"])
            if rho.min() < 1.0 < rho.max():
                cs = ax.contour(a, a, rho, levels=[1.0], linestyles=ls)
                cs.set_label(str(word))
        ax.plot([0], [0], "k+")
        ax.set_title(f"{name}: rho = 1", fontsize=9)
        ax.set_xlabel("k change %")
        ax.set_ylabel("m2 change %")
    fig.tight_layout()
    _save(fig, path)
