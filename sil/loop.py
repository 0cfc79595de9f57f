"""Closed loop of a sampled controller and the exact continuous plant.

Each sampling interval is split at the intersample output grid (``substeps`` points per
period), at the DAC updates of a staircase hold and at the disturbance steps; on every piece
the plant input is affine, so :class:`ctrlgen.sil.lti.Propagator` integrates it exactly. Overshoot and
ringing are therefore measured on the continuous output, not only at the samples.

Holds
-----
``zoh``        u(t) = out_k on [kh, kh + h)                          (PI, PID, ZOH state feedback)
``foh``        u(t) ramps from out_{k-1} to out_k over [kh, kh + h]  (PFOH: out_k = u_{k+1})
``staircase``  u(t) = out_{k-1} + (j + 1/2) du on the j-th of M DAC slots, du = (out_k - out_{k-1})/M
               (PFOH through a DAC: the midpoint staircase of the generated ramp())
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from ctrlgen.design.plant import Plant
from ctrlgen.sil.lti import Propagator
from ctrlgen.sil.scenario import Scenario

HOLDS = ("zoh", "foh", "staircase")


class Controller(Protocol):
    def step(self, r: float, y: np.ndarray | float) -> float: ...


@dataclass
class Trace:
    """Signals of one run. Sample arrays have K entries; fine arrays cover the intersample grid.

    ``u`` is the controller output at sample k (for PFOH: u_{k+1}); ``u_fine`` the plant's
    control input (without the load disturbance) on the fine grid.
    """

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    y_meas: np.ndarray
    u: np.ndarray
    t_fine: np.ndarray
    y_fine: np.ndarray
    u_fine: np.ndarray
    tracked: int = 1
    """Column of y that follows r (y2 of the two-mass plant)."""


def run_loop(
    plant: Plant,
    controller: Controller,
    scenario: Scenario,
    h: float,
    *,
    measure_both: bool,
    hold: str = "zoh",
    substeps: int = 8,
    dac_updates: int = 8,
    resync: np.ndarray | None = None,
) -> Trace:
    """Simulate ``controller`` against the exact plant for ``scenario``.

    Parameters
    ----------
    measure_both : bool
        True: the controller gets every plant output [y1 .. yp] (state feedback); False: the
        tracked output only (PI, PID: y2 of the two-mass plant).
    hold : {"zoh", "foh", "staircase"}
    substeps : int
        Intersample output points per period.
    dac_updates : int
        DAC slots per period for the staircase hold.
    resync : ndarray, optional
        K x n plant states to start each period from (a recorded run, such as the C harness's:
        its intersample response without the drift of a second integration, which an unstable
        plant would amplify).
    """
    if hold not in HOLDS:
        raise ValueError(f"hold must be one of {HOLDS}")
    # a load on its own input (Bd) is a second input column; on B it adds to u
    prop = Propagator(plant.A, plant.B if plant.Bd is None else np.hstack([plant.B, plant.Bd]))
    K = int(round(scenario.t_end / h)) + 1
    t = np.arange(K) * h
    r = scenario.r(t)
    noise = output_noise(scenario, t, np.arange(K), plant.p)
    events = scenario.events()
    grid = [j * h / substeps for j in range(1, substeps)]
    if hold == "staircase":
        grid = sorted(set(grid) | {j * h / dac_updates for j in range(1, dac_updates)})
    x = np.zeros(plant.n)
    y = np.zeros((K, plant.p))
    y_meas = np.zeros((K, plant.p))
    u_out = np.zeros(K)
    t_f, y_f, u_f = [], [], []
    u_prev = 0.0
    for k in range(K):
        tk = t[k]
        if resync is not None:
            x = np.array(resync[k], dtype=float)
        y[k] = plant.C @ x
        y_meas[k] = y[k] + noise[k]
        meas = y_meas[k] if measure_both else y_meas[k, plant.tracked]
        out = float(controller.step(float(r[k]), meas))
        u_out[k] = out
        if k == K - 1:
            t_f.append(tk)
            y_f.append(y[k])
            u_f.append(out if hold == "zoh" else u_prev)
            break
        du = (out - u_prev) / dac_updates if hold == "staircase" else 0.0
        inner = [e - tk for e in events if tk + 1e-12 < e < tk + h - 1e-12]
        cuts = sorted(set(grid) | set(inner)) + [h]
        a = 0.0
        for b in cuts:
            ua, ub = _hold_values(hold, a, b, h, u_prev, out, du, dac_updates)
            if a in grid or a == 0.0:
                t_f.append(tk + a)
                y_f.append(plant.C @ x)
                u_f.append(ua)
            d = float(scenario.d(tk + a))
            if plant.Bd is None:
                x = prop.step(x, b - a, np.array([ua + d]), np.array([ub + d]))
            else:
                x = prop.step(x, b - a, np.array([ua, d]), np.array([ub, d]))
            a = b
        u_prev = out
    return Trace(
        t=t,
        r=r,
        y=y,
        y_meas=y_meas,
        u=u_out,
        t_fine=np.array(t_f),
        y_fine=np.array(y_f),
        u_fine=np.array(u_f),
        tracked=plant.tracked,
    )


def output_noise(scenario: Scenario, t: np.ndarray, k: np.ndarray, p: int) -> np.ndarray:
    """Measurement noise on each of the p plant outputs (len(t) x p). A scenario gives it for
    the two-mass plant's [y1, y2]; another plant gets the y2 column on every output."""
    n = scenario.noise(t, k)
    return n if n.shape[1] == p else np.repeat(n[:, -1:], p, axis=1)


def _hold_values(hold: str, a: float, b: float, h: float, u0: float, u1: float, du: float, m: int) -> tuple[float, float]:
    """Plant input at the start and end of the piece [a, b] of an interval."""
    if hold == "zoh":
        return u1, u1
    if hold == "foh":
        return u0 + (u1 - u0) * a / h, u0 + (u1 - u0) * b / h
    j = min(int(((a + b) / 2.0) / (h / m)), m - 1)
    v = u0 + (j + 0.5) * du
    return v, v
