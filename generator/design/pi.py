"""PI design of thesis 3.1: three slow closed-loop poles at distance alpha from the origin.

With the oscillatory poles neglected (Y = b / (s (s + a)) U, b = Kp / omega_p^2) the closed loop
s^3 + a s^2 + b Kc s + b Kc / Ti is matched to (s + alpha)(s^2 + 2 zeta alpha s + alpha^2):

    alpha = a / (2 zeta + 1),  Kc = a^2 / (b (2 zeta + 1)),  Ti = (2 zeta + 1)^2 / a.

The closed-loop poles and the sensitivity peak are then computed with the full plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ctrlgen.config_sections import PIConfig
from ctrlgen.design.discrete_pid import pid_coefficients, sampled_poles
from ctrlgen.design.plant import Plant
from ctrlgen.design.poles import peak_gain, poly_poles
from ctrlgen.errors import DesignError


@dataclass(frozen=True)
class PIDesign:
    """Continuous PI design and its discretization parameters.

    Attributes
    ----------
    zeta, alpha, Kc, Ti, z_c : float
        Design damping, pole distance, gain, integral time, controller zero (-1/Ti).
    beta : float
        Setpoint weight of the proportional part.
    closed_loop_poles : ndarray
        Roots of Kc Kp (s + 1/Ti) + s^2 (s + a)(s^2 + 2 zeta_p omega_p s + omega_p^2).
    Smax, w_Smax : float
        Peak of |S(jw)| and its frequency (rad/s).
    h, Tt : float
        Controller sampling period and anti-windup tracking time.
    sampled_poles : ndarray
        Poles (log(z)/h) of the discrete PI with the ZOH-sampled plant.
    """

    zeta: float
    alpha: float
    Kc: float
    Ti: float
    z_c: float
    beta: float
    closed_loop_poles: np.ndarray
    Smax: float
    w_Smax: float
    h: float
    Tt: float
    sampled_poles: np.ndarray


def design_pi(plant: Plant, cfg: PIConfig, h: float) -> PIDesign:
    """Thesis 3.1 design for damping ``cfg.zeta``.

    References
    ----------
    Thesis 3.1, "Controller design" and "Robustness"; Table 3.1 and Table 3.2.
    """
    alpha = plant.a / (2.0 * cfg.zeta + 1.0)
    Kc = plant.a**2 / (plant.b * (2.0 * cfg.zeta + 1.0))
    Ti = (2.0 * cfg.zeta + 1.0) ** 2 / plant.a
    num, den = _loop(plant, Kc, Ti)
    char = np.polyadd(den, num)
    poles = poly_poles(char)
    if poles.real.max() >= 0.0:
        raise DesignError(f"pi: closed loop unstable for pi.zeta = {cfg.zeta!r}")
    Smax, w = peak_gain(den, char)
    h_c = cfg.h if cfg.h is not None else h
    Tt = cfg.Tt if cfg.Tt is not None else Ti
    sampled, radius = sampled_poles(plant, pid_coefficients(Kc, Ti, 0.0, math.inf, cfg.beta, 0.0, h_c, Tt), h_c)
    if radius >= 1.0:
        raise DesignError(
            f"pi: the loop sampled at h = {h_c:g} s is unstable (largest |z| = {radius:.6f}): shorten the period (pi.h)"
        )
    return PIDesign(
        zeta=cfg.zeta,
        alpha=alpha,
        Kc=Kc,
        Ti=Ti,
        z_c=-1.0 / Ti,
        beta=cfg.beta,
        closed_loop_poles=poles,
        Smax=Smax,
        w_Smax=w,
        h=h_c,
        Tt=Tt,
        sampled_poles=sampled,
    )


def _loop(plant: Plant, Kc: float, Ti: float) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the loop transfer function C(s) G_p(s)."""
    return Kc * plant.Kp * np.array([1.0, 1.0 / Ti]), np.polymul([1.0, 0.0], plant.denominator())
