"""The continuous-time PI/PID loop, as the thesis simulated it (chapter 3).

Controller (no output limits, as in the thesis):

    u = Kc (beta r - y_m) + (Kc/Ti) q + D,   dq/dt = r - y_m,   y_m = y2 + n
    D = Kc N (gamma r - y_m) - Kc N p,  dp/dt = (N/Td) (gamma r - y_m - p)     (finite N)
    D = -Kc Td dy_m/dt = -Kc Td (C2 A x + dn/dt)                               (N = inf)

(with N = inf, dy2/dt = C2 A x exactly because the plant has relative degree 4; gamma must be
0 then, since the derivative of a reference step is a Dirac pulse).

The closed loop is one LTI system with inputs [r, d, n, dn/dt], integrated exactly on a fine
grid with the inputs linear between grid points and the steps on grid points.
"""

from __future__ import annotations

import math

import numpy as np

from ctrlgen.design.plant import Plant
from ctrlgen.errors import DesignError
from ctrlgen.sil.loop import Trace
from ctrlgen.sil.lti import Propagator
from ctrlgen.sil.scenario import Scenario


def closed_loop(plant: Plant, Kc: float, Ti: float, Td: float, N: float, beta: float, gamma: float):
    """(A, B, Cy, Cu) of the loop with state [x; q; (p)] and input [r, d, n, dn/dt]."""
    A, B, C2 = plant.A, plant.B, plant.C2
    has_filter = Td > 0.0 and math.isfinite(N)
    nx = 5 + (1 if has_filter else 0)
    # u = Ku_x x + Ku_c xc + Ku_w w  with xc = [q, (p)], w = [r, d, n, ndot]
    Ku_x = -Kc * C2
    Ku_c = np.zeros((1, nx - 4))
    Ku_c[0, 0] = Kc / Ti
    Ku_w = np.array([[Kc * beta, 0.0, -Kc, 0.0]])
    if has_filter:
        Ku_x = Ku_x - Kc * N * C2
        Ku_c[0, 1] = -Kc * N
        Ku_w = Ku_w + np.array([[Kc * N * gamma, 0.0, -Kc * N, 0.0]])
    elif Td > 0.0:
        if gamma != 0.0:
            raise DesignError("continuous PID with pid.N = inf needs pid.gamma = 0")
        Ku_x = Ku_x - Kc * Td * (C2 @ A)
        Ku_w = Ku_w + np.array([[0.0, 0.0, 0.0, -Kc * Td]])
    Acl = np.zeros((nx, nx))
    Bcl = np.zeros((nx, 4))
    Acl[:4, :4] = A + B @ Ku_x
    Acl[:4, 4:] = B @ Ku_c
    Bcl[:4, :] = B @ Ku_w + B @ np.array([[0.0, 1.0, 0.0, 0.0]])
    Acl[4, :4] = -C2
    Bcl[4, :] = [1.0, 0.0, -1.0, 0.0]
    if has_filter:
        g = N / Td
        Acl[5, :4] = -g * C2
        Acl[5, 5] = -g
        Bcl[5, :] = [g * gamma, 0.0, -g, 0.0]
    Cy = np.zeros((2, nx))
    Cy[:, :4] = plant.C
    Cu = np.hstack([Ku_x, Ku_c])
    return Acl, Bcl, Cy, Cu, Ku_w


def run_continuous(
    plant: Plant, scenario: Scenario, Kc: float, Ti: float, Td: float, N: float, beta: float, gamma: float, dt: float = 1e-3
) -> Trace:
    """Simulate the continuous PI (Td = 0) or PID loop for ``scenario``."""
    Acl, Bcl, Cy, Cu, Du = closed_loop(plant, Kc, Ti, Td, N, beta, gamma)
    prop = Propagator(Acl, Bcl)
    grid = np.arange(0.0, scenario.t_end, dt)
    cuts = scenario.events() + [scenario.noise_start, scenario.t_end]
    t = np.unique(np.concatenate([grid, cuts]))
    t = t[np.concatenate([[True], np.diff(t) > 1e-9])]

    def inputs(tt: np.ndarray) -> np.ndarray:
        return np.column_stack([scenario.r(tt), scenario.d(tt), scenario.noise(tt)[:, 1], scenario.noise_rate(tt)])

    w = inputs(t)
    # Piece [t_i, t_i+1]: the steps keep their value at t_i; the noise (and its rate) go
    # linearly to their left limits at t_i+1.
    left = inputs(np.nextafter(t[1:], -np.inf))
    w_end = np.column_stack([w[:-1, 0], w[:-1, 1], left[:, 2], left[:, 3]])
    x = np.zeros(Acl.shape[0])
    X = np.zeros((len(t), len(x)))
    for i in range(len(t) - 1):
        X[i] = x
        x = prop.step(x, t[i + 1] - t[i], w[i], w_end[i])
    X[-1] = x
    y = X @ Cy.T
    u = X @ Cu.T + w @ Du.T
    u = u[:, 0]
    return Trace(t=t, r=w[:, 0], y=y, y_meas=y + np.column_stack([w[:, 2], w[:, 2]]), u=u, t_fine=t, y_fine=y, u_fine=u)
