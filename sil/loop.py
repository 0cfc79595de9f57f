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

from collections.abc import Callable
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


class FreePlant:
    """The plant's state between samples, integrated exactly piece by piece: the load on the
    control input B, or on its own input Bd (a second input column)."""

    def __init__(self, plant: Plant):
        self.plant = plant
        self.x = np.zeros(plant.n)
        self.prop = Propagator(plant.A, plant.B if plant.Bd is None else np.hstack([plant.B, plant.Bd]))

    def advance(self, t0: float, tau: float, ua: float, ub: float, d: float) -> None:
        """Integrate over [t0, t0 + tau] with u linear from ua to ub and the load d."""
        u0 = np.array([ua + d]) if self.plant.Bd is None else np.array([ua, d])
        if ub == ua:  # (held: the same input at both ends)
            self.x = self.prop.step(self.x, tau, u0, u0)
        elif self.plant.Bd is None:
            self.x = self.prop.step(self.x, tau, u0, np.array([ub + d]))
        else:
            self.x = self.prop.step(self.x, tau, u0, np.array([ub, d]))


class PlantPath(Protocol):
    x: np.ndarray

    def advance(self, t0: float, tau: float, ua: float, ub: float, d: float) -> None: ...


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
    path: PlantPath | None = None,
    sensors: Callable[[float, np.ndarray, float], np.ndarray] | None = None,
    delay: float = 0.0,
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
    path : optional
        The plant between samples (default :class:`FreePlant`; the bumpers of
        :mod:`ctrlgen.sil.effects` stop a mass).
    sensors : optional
        (t, y + noise, h) -> what the controller reads (default: y + noise).
    delay : float
        Computation delay (s, below h): the output computed at kh acts from kh + delay.
    """
    if hold not in HOLDS:
        raise ValueError(f"hold must be one of {HOLDS}")
    grid = [j * h / substeps for j in range(1, substeps)]
    if hold == "staircase":
        grid = sorted(set(grid) | {j * h / dac_updates for j in range(1, dac_updates)})
    opts = {"measure_both": measure_both, "hold": hold, "dac_updates": dac_updates, "resync": resync, "sensors": sensors}
    return _closed_loop(plant, controller, scenario, h, path or FreePlant(plant), grid, delay=delay, **opts)


def _closed_loop(plant, controller, scenario, h, path, grid, *, measure_both, hold, dac_updates, resync, sensors, delay) -> Trace:
    """The loop of :func:`run_loop`, one period per pass, its state in locals: the loop is the
    hot path of every simulation, so it calls nothing per step beyond the controller, the
    hold's pieces and the plant."""
    K = int(round(scenario.t_end / h)) + 1
    t = np.arange(K) * h
    r = scenario.r(t)
    noise = output_noise(scenario, t, np.arange(K), plant.p)
    periods = _Periods(hold, h, delay, grid, dac_updates, scenario.events())
    y = np.zeros((K, plant.p))
    y_meas = np.zeros((K, plant.p))
    u_out = np.zeros(K)
    t_f, y_f, u_f = [], [], []
    outs = (0.0, 0.0)  # the outputs of the two samples before
    for k in range(K):
        tk = t[k]
        if resync is not None:
            path.x = np.array(resync[k], dtype=float)
        y[k] = plant.C @ path.x
        y_meas[k] = y[k] + noise[k] if sensors is None else sensors(tk, y[k] + noise[k], h)
        meas = y_meas[k] if measure_both else y_meas[k, plant.tracked]
        out = float(controller.step(float(r[k]), meas))
        u_out[k] = out
        seq = (*outs, out)
        if k == K - 1:
            t_f.append(tk)
            y_f.append(y[k])
            u_f.append(input_pieces(hold, h, delay, seq, [], dac_updates)[0][2])
            break
        lay = periods.layout(tk)
        for piece, (ua, ub), d in zip(lay.pieces, lay.inputs(seq), scenario.d(tk + lay.starts)):
            if piece.sample:
                t_f.append(tk + piece.a)
                y_f.append(plant.C @ path.x)
                u_f.append(ua)
            path.advance(tk + piece.a, piece.tau, ua, ub, float(d))
        outs = seq[1:]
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


def input_pieces(hold: str, h: float, tau: float, outs: tuple[float, float, float], cuts: list[float], m: int):
    """Pieces (a, b, u_a, u_b) of [0, h] on which the applied input is affine.

    ``outs`` = (out_{k-2}, out_{k-1}, out_k); the output computed at kh acts from kh + tau, so on
    [0, tau) the previous interval's hold continues.
    """
    lay = _Layout(hold, h, tau, cuts, m, [])
    return [(p.a, p.b, ua, ub) for p, (ua, ub) in zip(lay.pieces, lay.inputs(outs))]


class _Periods:
    """The pieces of each period: the intersample grid, the DAC slots and the events in it."""

    def __init__(self, hold: str, h: float, delay: float, grid: list[float], dac_updates: int, events: list[float]):
        self.hold, self.h, self.delay, self.m, self.events = hold, h, delay, dac_updates, events
        self.grid = grid  # the intersample points (and a staircase's slots)
        self._made: dict[tuple[float, ...], _Layout] = {}  # by the period's inner events

    def layout(self, tk: float) -> _Layout:
        h = self.h
        inner = tuple(e - tk for e in self.events if tk + 1e-12 < e < tk + h - 1e-12)
        lay = self._made.get(inner)
        if lay is None:
            lay = self._made[inner] = _Layout(self.hold, h, self.delay, self.grid + list(inner), self.m, self.grid)
        return lay


@dataclass(frozen=True)
class _Piece:
    """One piece [a, b] of a period: ``prev`` if the previous interval's hold still acts on it;
    ``s`` the times into that hold where the input is taken (a and b for a ramp, the middle for
    a constant), ``j`` the staircase slot."""

    a: float
    b: float
    tau: float
    prev: bool
    s: tuple[float, float]
    j: int
    sample: bool


class _Layout:
    """The pieces of a period with its cuts, made once: each period with the same cuts only
    evaluates its hold's values (the module's holds: u_k, the ramp, the midpoint staircase)."""

    def __init__(self, hold: str, h: float, tau: float, cuts: list[float], m: int, grid: list[float]):
        self.hold, self.h, self.m = hold, h, m
        bounds = {0.0, h} | {c for c in cuts if 0.0 < c < h}
        if tau > 0.0:
            bounds.add(tau)
        if hold == "staircase":
            bounds |= {tau + j * h / m for j in range(1, m) if tau + j * h / m < h}
            bounds |= {tau + j * h / m - h for j in range(1, m) if tau + j * h / m > h}
        pts = sorted(bounds)
        self.pieces = [self._piece(a, b, tau, a == 0.0 or a in grid) for a, b in zip(pts, pts[1:])]
        self.starts = np.array([p.a for p in self.pieces])

    def _piece(self, a: float, b: float, tau: float, sample: bool) -> _Piece:
        h, m = self.h, self.m
        mid = 0.5 * (a + b)
        prev = mid < tau

        def at(x: float) -> float:  # the time into the hold that acts
            return x + h - tau if prev else x - tau

        s = (at(a), at(b)) if self.hold == "foh" else (at(mid), at(mid))
        j = min(int(s[0] / (h / m)), m - 1) if self.hold == "staircase" else 0
        return _Piece(a, b, b - a, prev, s, j, sample)

    def inputs(self, outs: tuple[float, float, float]) -> list[tuple[float, float]]:
        """(u_a, u_b) of each piece for the outputs ``outs`` (out_{k-2}, out_{k-1}, out_k)."""
        hold, h, m = self.hold, self.h, self.m
        out = []
        for p in self.pieces:
            u0, u1 = (outs[0], outs[1]) if p.prev else (outs[1], outs[2])
            if hold == "zoh":
                out.append((u1, u1))
            elif hold == "foh":
                out.append((u0 + (u1 - u0) * p.s[0] / h, u0 + (u1 - u0) * p.s[1] / h))
            else:
                v = u0 + (p.j + 0.5) * ((u1 - u0) / m)
                out.append((v, v))
        return out
