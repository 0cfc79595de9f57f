"""Poles as the thesis prints them, and the peak of a frequency response."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

IMAG_TOL = 1e-9  # |imaginary part| below which a pole is printed as real


def sort_poles(s: np.ndarray) -> np.ndarray:
    """Sort by modulus, then real part, positive imaginary part first (stable output)."""
    s = np.asarray(s, dtype=complex)
    key = [(round(abs(x), 9), round(x.real, 9), -round(x.imag, 9)) for x in s]
    return s[sorted(range(len(s)), key=key.__getitem__)]


def discrete_to_continuous(z: np.ndarray, h: float) -> np.ndarray:
    """Continuous-time equivalents s = log(z) / h of discrete poles, sorted; a pole at z = 0
    (a one-step delay, as a backward difference has) has none and is reported as -inf."""
    z = np.asarray(z, dtype=complex)
    s = np.full(z.shape, complex(-np.inf, 0.0))
    nz = np.abs(z) > 0.0
    s[nz] = np.log(z[nz]) / h
    return sort_poles(s)


def eig_poles(M: np.ndarray, h: float) -> np.ndarray:
    """log(eig(M)) / h, sorted by modulus."""
    return discrete_to_continuous(np.linalg.eigvals(M), h)


def poly_poles(den: np.ndarray) -> np.ndarray:
    """Roots of a continuous characteristic polynomial, sorted."""
    return sort_poles(np.roots(den))


def as_pairs(s: np.ndarray) -> list[list[float]]:
    """Poles as [re, im] pairs for JSON."""
    return [[float(x.real), float(x.imag)] for x in s]


def peak_gain(num: np.ndarray, den: np.ndarray, w_lo: float = 1e-3, w_hi: float = 1e4) -> tuple[float, float]:
    """Maximum of |num(jw)/den(jw)| over w > 0 and the frequency where it occurs.

    A log-spaced grid locates the peak, a bounded scalar search refines it.
    """
    w = np.logspace(np.log10(w_lo), np.log10(w_hi), 20001)

    def mag(x: float | np.ndarray) -> float | np.ndarray:
        jw = 1j * np.asarray(x)
        return np.abs(np.polyval(num, jw) / np.polyval(den, jw))

    g = mag(w)
    i = int(np.argmax(g))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
    res = minimize_scalar(lambda x: -mag(x), bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
    if -res.fun >= g[i]:
        return float(-res.fun), float(res.x)
    return float(g[i]), float(w[i])


def format_poles(poles, h: float | None = None) -> str:
    """Poles as text, one of each conjugate pair, 4 decimals. With the period ``h`` (poles given
    as log(z)/h), those with |z| < 1e-6 are counted rather than printed: log of a near-zero
    eigenvalue is rounding noise (it differs between BLAS builds)."""
    fast = [p for p in poles if h is not None and p.real * h < math.log(1e-6)]
    shown = [p for p in poles if p not in fast and p.imag >= -IMAG_TOL]
    text = [f"{p.real:.4f}{p.imag:+.4f}i" if abs(p.imag) > IMAG_TOL else f"{p.real:.4f}" for p in shown]
    if fast:
        text.append(f"{len(fast)} at |z| < 1e-6")
    return ", ".join(text)
