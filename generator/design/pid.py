"""PID design of thesis 3.2: a controller zero cancels the plant pole at s = -a.

C(s) = Kc (1 + 1/(s Ti) + s Td / (1 + s Td/N)). Cancelling -a fixes Ti for given Td and N:

    Ti = (a Td - N) / (a (a Td (N + 1) - N)),   and as N -> inf,  Ti = 1 / (a (1 - a Td)).

Kc is then free; the maximum stable Kc for given Td, N is found by root finding on the largest
real part of the closed-loop roots (Table 3.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ctrlgen.config_sections import PIDConfig
from ctrlgen.design.discrete_pid import pid_coefficients, sampled_poles
from ctrlgen.design.plant import Plant
from ctrlgen.design.poles import peak_gain, poly_poles
from ctrlgen.errors import DesignError


@dataclass(frozen=True)
class PIDDesign:
    """Continuous PID design and its discretization parameters.

    Attributes
    ----------
    Kc, Td, Ti, N : float
        Gain, derivative time (Td_a / a), integral time from the cancellation condition,
        derivative filter (inf: none).
    beta, gamma : float
        Setpoint weights of the proportional and derivative parts.
    closed_loop_poles : ndarray
        Roots of the closed-loop characteristic polynomial (the cancelled -a included).
    Kc_max : float
        Largest Kc that keeps the loop stable for this Td and N.
    Smax, w_Smax : float
        Peak of |S(jw)| and its frequency.
    h, Tt : float
        Controller sampling period and anti-windup tracking time.
    sampled_poles : ndarray
        Poles (log(z)/h) of the discrete PID with the ZOH-sampled plant.
    """

    Kc: float
    Td: float
    Ti: float
    N: float
    beta: float
    gamma: float
    closed_loop_poles: np.ndarray
    Kc_max: float
    Smax: float
    w_Smax: float
    h: float
    Tt: float
    sampled_poles: np.ndarray


def cancelling_ti(a: float, Td: float, N: float) -> float:
    """Integral time that puts a controller zero at s = -a (thesis 3.2)."""
    if math.isinf(N):
        return 1.0 / (a * (1.0 - a * Td))
    return (a * Td - N) / (a * (a * Td * (N + 1.0) - N))


def pid_polynomials(plant: Plant, Kc: float, Td: float, Ti: float, N: float) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the loop C(s) G_p(s).

    C(s) = Kc (Ti (Tf + Td) s^2 + (Ti + Tf) s + 1) / (Ti s (1 + Tf s)), Tf = Td / N.
    """
    Tf = 0.0 if math.isinf(N) else Td / N
    num = Kc * plant.Kp * np.array([Ti * (Tf + Td), Ti + Tf, 1.0])
    den = np.polymul(np.polymul([Ti, 0.0], [Tf, 1.0]), plant.denominator())
    return num, _trim(den)


def _trim(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    nz = np.flatnonzero(p)
    return p[nz[0] :] if nz.size else p


def characteristic(plant: Plant, Kc: float, Td: float, Ti: float, N: float) -> np.ndarray:
    num, den = pid_polynomials(plant, Kc, Td, Ti, N)
    return np.polyadd(den, num)


def max_stable_gain(plant: Plant, Td: float, N: float, Kc_hi: float = 1e3) -> float:
    """Largest Kc with all closed-loop roots in the open left half plane.

    Scans Kc on a log grid for the first loss of stability, then refines with Brent's method
    on the largest real part of the roots. Returns inf if the loop stays stable up to Kc_hi.
    """
    Ti = cancelling_ti(plant.a, Td, N)

    def worst(Kc: float) -> float:
        return float(np.roots(characteristic(plant, Kc, Td, Ti, N)).real.max())

    grid = np.logspace(-3, np.log10(Kc_hi), 400)
    values = [worst(k) for k in grid]
    if values[0] >= 0.0:
        raise DesignError("pid: the loop is not stable even for a small Kc (check pid.Td_a, pid.N)")
    for k0, k1, v0, v1 in zip(grid, grid[1:], values, values[1:]):
        if v0 < 0.0 <= v1:
            return float(brentq(worst, k0, k1, xtol=1e-12, rtol=1e-14))
    return math.inf


def design_pid(plant: Plant, cfg: PIDConfig, h: float) -> PIDDesign:
    """Thesis 3.2 design with Td = Td_a / a and Ti from the cancellation condition.

    References
    ----------
    Thesis 3.2, "Controller design", Table 3.3, Figure 3.13.
    """
    Td = cfg.Td_a / plant.a
    Ti = cancelling_ti(plant.a, Td, cfg.N)
    if not (math.isfinite(Ti) and Ti > 0.0):
        raise DesignError(
            f"pid: pid.Td_a = {cfg.Td_a!r} with pid.N = {cfg.N!r} gives a non-positive Ti (need a Td < 1 for N = inf)"
        )
    num, den = pid_polynomials(plant, cfg.Kc, Td, Ti, cfg.N)
    char = np.polyadd(den, num)
    poles = poly_poles(char)
    Kc_max = max_stable_gain(plant, Td, cfg.N)
    if poles.real.max() >= 0.0:
        raise DesignError(f"pid: closed loop unstable: pid.Kc = {cfg.Kc!r} exceeds Kc_max = {Kc_max:.4g}")
    Smax, w = peak_gain(den, char)
    h_c = cfg.h if cfg.h is not None else h
    Tt = cfg.Tt if cfg.Tt is not None else math.sqrt(Ti * Td)
    sampled, radius = sampled_poles(plant, pid_coefficients(cfg.Kc, Ti, Td, cfg.N, cfg.beta, cfg.gamma, h_c, Tt), h_c)
    if radius >= 1.0:
        raise DesignError(
            f"pid: the loop sampled at h = {h_c:g} s is unstable (largest |z| = {radius:.6f}) although the continuous one "
            f"is stable: lower pid.Kc or the period (pid.h)"
        )
    return PIDDesign(
        Kc=cfg.Kc,
        Td=Td,
        Ti=Ti,
        N=cfg.N,
        beta=cfg.beta,
        gamma=cfg.gamma,
        closed_loop_poles=poles,
        Kc_max=Kc_max,
        Smax=Smax,
        w_Smax=w,
        h=h_c,
        Tt=Tt,
        sampled_poles=sampled,
    )
