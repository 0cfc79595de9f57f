"""Floating-point reference controllers: one sampling step of each, as the C implements it.

PI and PID are continuous designs discretized in the standard form of Astrom & Hagglund,
"PID Controllers: Theory, Design, and Tuning" (1995), 3.6, and Astrom & Wittenmark,
"Computer-Controlled Systems" (1997), 8.5: forward-Euler integral, backward-difference
filtered derivative, setpoint weights, output limits with tracking anti-windup:

    P = Kc (beta r - y)
    D = ad D + bd ((gamma r - y) - (gamma r_old - y_old)),  ad = Td/(Td + N h), bd = Kc N ad
    v = P + I + D,   u = sat(v)
    I = I + bi (r - y) + ao (u - v),  bi = Kc h / Ti, ao = h / Tt

(N = inf gives ad = 0, bd = Kc Td / h: the plain backward difference.)

The state-feedback controllers follow thesis 4.3 and 4.4; the applied (limited) u is what the
estimators are told, so saturation does not corrupt the estimates.
"""

from __future__ import annotations

import math

import numpy as np

from ctrlgen.design.discrete_pid import PIDCoefficients, pid_coefficients
from ctrlgen.design.pfoh_lqg import PFOHLQGDesign
from ctrlgen.design.pi import PIDesign
from ctrlgen.design.pid import PIDDesign
from ctrlgen.design.zoh_lqg import ZOHLQGDesign


def clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


def pi_coefficients(d: PIDesign) -> PIDCoefficients:
    return pid_coefficients(d.Kc, d.Ti, 0.0, math.inf, d.beta, 0.0, d.h, d.Tt)


def pid_coefficients_of(d: PIDDesign) -> PIDCoefficients:
    return pid_coefficients(d.Kc, d.Ti, d.Td, d.N, d.beta, d.gamma, d.h, d.Tt)


class PIDReference:
    """PI or PID step with tracking anti-windup. Inputs r, y (= y2); output u."""

    def __init__(self, c: PIDCoefficients, u_min: float, u_max: float):
        self.c, self.u_min, self.u_max = c, u_min, u_max
        self.reset()

    def reset(self) -> None:
        self.I = 0.0
        self.D = 0.0
        self.y_old = 0.0
        self.r_old = 0.0

    def step(self, r: float, y: float) -> float:
        c = self.c
        self.D = c.ad * self.D + c.bd * ((c.gamma * r - y) - (c.gamma * self.r_old - self.y_old))
        v = c.K * (c.beta * r - y) + self.I + self.D
        u = clamp(v, self.u_min, self.u_max)
        self.I = self.I + c.bi * (r - y) + c.ao * (u - v)
        self.y_old, self.r_old = y, r
        return u


class ZOHLQGReference:
    """Thesis 4.3: u_k = u_ff + L (x^m - xhat) - xihat with the Kalman predictor.

    Inputs r and y = [y1, y2]; output u_k, held constant over the period.
    """

    def __init__(self, d: ZOHLQGDesign, u_min: float, u_max: float):
        self.d, self.u_min, self.u_max = d, u_min, u_max
        self.reset()

    def reset(self) -> None:
        self.zhat = np.zeros(5)
        self.xm = np.zeros(4)

    def step(self, r: float, y: np.ndarray) -> float:
        d = self.d
        u_ff = float(d.ref.C_m[0] @ self.xm) + d.ref.D_m * r
        v = u_ff + float(d.L[0] @ (self.xm - self.zhat[:4])) - self.zhat[4]
        u = clamp(v, self.u_min, self.u_max)
        innov = np.asarray(y, dtype=float) - d.C_z @ self.zhat
        self.zhat = d.Phi_z @ self.zhat + d.Gamma_z[:, 0] * u + d.K @ innov
        self.xm = d.ref.Phi_m @ self.xm + d.ref.Gamma_m[:, 0] * r
        return u


class PFOHLQGReference:
    """Thesis 4.4: the estimator update from Phi_E, Gamma_E, then
    u_fb,k+1 = s u_fb,k + s h L (x^m_k - xhat_{k+1}) and u_{k+1} = u_ff,k + u_fb,k+1 - xihat_{k+1}.

    Inputs r and y = [y1, y2] at time k; output u_{k+1}, the end point of the ramp that
    the hold applies over [kh, kh + h] (it starts at the previous output u_k).
    If u_{k+1} hits a limit, xhat_{k+1} is corrected by Gamma1/h (u_sat - v) (the prediction
    equation with the applied u_{k+1}) and u_fb by (u_sat - v), so the law stays consistent.
    """

    def __init__(self, d: PFOHLQGDesign, u_min: float, u_max: float):
        self.d, self.u_min, self.u_max = d, u_min, u_max
        self.reset()

    def reset(self) -> None:
        self.zhat = np.zeros(5)
        self.u = 0.0
        self.u_fb = 0.0
        self.xm = np.zeros(4)

    def step(self, r: float, y: np.ndarray) -> float:
        d = self.d
        u_ff = float(d.ref.C_m[0] @ self.xm) + d.ref.D_m * r
        inputs = np.concatenate([np.asarray(y, dtype=float), [self.u, self.u_fb, u_ff], self.xm])
        z = d.Phi_E @ self.zhat + d.Gamma_E @ inputs
        u_fb = d.s * self.u_fb + d.s * d.h * float(d.L[0] @ (self.xm - z[:4]))
        v = u_ff + u_fb - z[4]
        u = clamp(v, self.u_min, self.u_max)
        z[:4] += d.Gamma1[:, 0] / d.h * (u - v)
        self.zhat, self.u, self.u_fb = z, u, u_fb + (u - v)
        self.xm = d.ref.Phi_m @ self.xm + d.ref.Gamma_m[:, 0] * r
        return u
