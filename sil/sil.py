"""Software in the loop: the compiled C controller against the exact sampled plant.

1. The C harness (compiled with the controller) runs the closed loop: the plant in double
   precision at the sample instants, x_{k+1} = Phi x_k + g_start u_start + g_end u_end + w_k
   (or, through a DAC, the sum over the slots of the controller's staircase), with w_k the
   exact sampled effect of the load disturbance (a step inside a period included). It records the integer inputs, outputs and states at every sample.
2. The bit-true model replays the recorded integer inputs: every output and every state must
   be equal, integer for integer.
3. The float program with the plan's coefficients, and the ideal float program, run in their
   own closed loops; |C - float| on u, y1, y2 must stay within the plan's bounds.
4. The intersample (continuous) response of the C run gives the scenario metrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ctrlgen.design.designs import Design
from ctrlgen.design.sampling import pfoh
from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.fixed.plan import Plan
from ctrlgen.sil.build import Built
from ctrlgen.sil.child import Out, call_isolated
from ctrlgen.sil.loop import output_noise
from ctrlgen.sil.metrics import scenario_metrics
from ctrlgen.sil.scenario import Scenario
from ctrlgen.sil.simulate import loop_spec, simulate_program, simulate_with


@dataclass
class CRun:
    """Arrays recorded by the harness (K samples)."""

    ins: np.ndarray
    outs: np.ndarray
    states: np.ndarray
    xs: np.ndarray
    u: np.ndarray
    y: np.ndarray
    seconds: float


def hold_terms(d: Design, plan: Plan, hold: str, dac_updates: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(g_start, g_end, g_slot) of the plant update over one period.

    zoh:       x_{k+1} = Phi x + Gamma u
    foh:       x_{k+1} = Phi x + (Gamma - Gamma1/h) u_start + Gamma1/h u_end
    staircase: x_{k+1} = Phi x + sum_j Phi((M-1-j) h/M) Gamma(h/M) ramp(j)   (M DAC slots)
    """
    h = plan.program.h
    A, B = d.plant.A, d.plant.B
    s = pfoh(A, B, h)
    G, G1 = s.Gamma[:, 0], s.Gamma1[:, 0]
    zero = np.zeros(d.plant.n)
    if hold == "zoh":
        return G, zero, np.zeros((0, d.plant.n))
    if hold == "foh":
        return G - G1 / h, G1 / h, np.zeros((0, d.plant.n))
    if hold == "staircase":
        tau = h / dac_updates
        g = pfoh(A, B, tau).Gamma[:, 0]
        slots = np.array([pfoh(A, B, (dac_updates - 1 - j) * tau).Phi @ g for j in range(dac_updates)])
        return zero, zero, slots
    raise ValueError(f"unknown hold {hold!r}")


def disturbance_effect(d: Design, h: float, scenario: Scenario, K: int) -> np.ndarray:
    """w_k = integral over period k of e^{A(h-s)} B d(kh + s) ds, exact for steps anywhere."""
    A, B = d.plant.A, d.plant.B_load
    s = pfoh(A, B, h)
    t = np.arange(K) * h
    w = np.outer(scenario.d(t), s.Gamma[:, 0])
    for e in scenario.events():
        k = int(np.floor(e / h + 1e-12))
        if k >= K or abs(e - t[k]) < 1e-12:
            continue  # on a sample instant: already covered
        cuts = [0.0] + sorted(x - t[k] for x in scenario.events() if t[k] < x < t[k] + h) + [h]
        acc = np.zeros(d.plant.n)
        for a, b in zip(cuts, cuts[1:]):
            piece = pfoh(A, B, b - a)
            acc = piece.Phi @ acc + piece.Gamma[:, 0] * float(scenario.d(t[k] + a))
        w[k] = acc
    return w


def run_c(built: Built, d: Design, scenario: Scenario, hold: str | None = None, dac_updates: int | None = None) -> CRun:
    """The C controller in closed loop with the plant, inside the harness."""
    plan = built.plan
    spec = loop_spec(d, plan.controller)
    hold = hold or spec.hold
    dac = dac_updates or d.config.pfoh.dac_updates
    h = spec.h
    K = int(round(scenario.t_end / h)) + 1
    t = np.arange(K) * h
    g_s, g_e, g_slot = hold_terms(d, plan, hold, dac)
    s = pfoh(d.plant.A, d.plant.B, h)
    Phi = np.ascontiguousarray(s.Phi, dtype=float).ravel()
    Cy = np.ascontiguousarray(d.plant.C, dtype=float).ravel()
    r = np.ascontiguousarray(scenario.r(t), dtype=float)
    w = np.ascontiguousarray(disturbance_effect(d, h, scenario, K), dtype=float).ravel()
    noise = np.ascontiguousarray(output_noise(scenario, t, np.arange(K), d.plant.p), dtype=float).ravel()
    p = plan.program
    itype = np.int32 if plan.word == 32 else np.int16
    run = f"{built.prefix}_sil_run"
    n_x = d.plant.n
    slot_arr = np.ascontiguousarray(g_slot if len(g_slot) else np.zeros((1, n_x))).ravel()
    # the harness runs in a child process (ctrlgen.sil.child); xs row k is written when step k starts,
    # so the rows written tell the step reached after a failure
    outputs = [Out(itype, K * len(p.inputs)), Out(itype, K * len(p.outputs)), Out(itype, K * len(p.states)), Out(np.float64, K * n_x, np.nan)]
    n, seconds, (ins, outs, states, xs) = call_isolated(
        built,
        run,
        [K, Phi, Cy, np.ascontiguousarray(g_s, dtype=float), np.ascontiguousarray(g_e, dtype=float), len(g_slot), slot_arr, r, w, noise, *outputs],
        steps=K,
        h=h,
        reached=lambda o: int(np.count_nonzero(~np.isnan(o[3][0::n_x]))),
    )
    if n != K:
        raise ValueError(f"{built.prefix}: the harness refused hold {hold!r}")
    outs = outs.reshape(K, -1)
    u_frac = plan.formats[plan.u_var].frac
    u_col = [f for f, _ in p.outputs].index("u")
    xs = xs.reshape(K, n_x)
    return CRun(
        ins=ins.reshape(K, -1),
        outs=outs,
        states=states.reshape(K, -1),
        xs=xs,
        u=_u_real(plan, outs[:, u_col], u_frac),
        y=xs @ d.plant.C.T,
        seconds=seconds,
    )


def _u_real(plan: Plan, codes: np.ndarray, u_frac: int) -> np.ndarray:
    """The real u of the output integers (of the DAC codes with [io], as the harness's plant)."""
    f = plan.formats[plan.u_var]
    if f.raw:
        return (codes.astype(float) - f.zero) / f.scale
    return codes.astype(float) * 2.0**-u_frac


def bittrue_replay(plan: Plan, run: CRun) -> tuple[int, BitTrue]:
    """Replay the recorded integer inputs through the bit-true model. Returns the largest
    |C - bit-true| over all outputs and states at all samples (0 when equal) and the model
    (with its saturation counts)."""
    bt = BitTrue(plan)
    out_idx = [bt.names.index(v) for _, v in plan.program.outputs]
    worst = 0
    for k in range(len(run.ins)):
        vals = bt.step_int([int(x) for x in run.ins[k]])
        worst = max(worst, max(abs(int(a) - vals[i]) for a, i in zip(run.outs[k], out_idx)))
        worst = max(worst, max(abs(int(a) - b) for a, b in zip(run.states[k], bt.state_ints())))
    return worst, bt


class _Replay:
    """Controller that returns recorded outputs (to get the C run's intersample response)."""

    def __init__(self, u: np.ndarray):
        self.u, self.k = u, 0

    def step(self, r, y) -> float:
        self.k += 1
        return float(self.u[self.k - 1])


def sil_check(d: Design, built: Built, scenario: Scenario, substeps: int = 8) -> dict:
    """All SIL checks of one controller on one scenario; the result is JSON-ready."""
    plan = built.plan
    spec = loop_spec(d, plan.controller)
    run = run_c(built, d, scenario)
    bits, bt = bittrue_replay(plan, run)

    # (a run's sample arrays do not depend on substeps; the ideal one is plotted too)
    quant = simulate_program(d, plan.controller, plan.quantized_program(), scenario)
    ideal = simulate_program(d, plan.controller, plan.program, scenario, substeps)
    fine = simulate_with(d, plan.controller, _Replay(run.u), scenario, substeps, resync=run.xs)

    def err(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.abs(a - b).max())

    eb, cb = plan.error_bound, plan.coefficient_error_bound
    a = plan.arith
    t = np.arange(len(run.u)) * spec.h
    b = plan.bounds
    tiny = 1.0 + 1e-12
    declared = (
        float(np.abs(scenario.r(t)).max()) <= b["r_max"] * tiny
        and float(np.abs(scenario.d(t)).max()) <= b["d_max"] * tiny
        and float(np.abs(scenario.noise(t, np.arange(len(t)))).max()) <= b["n_max"] * tiny
    )
    ys = [f"y{i + 1}" for i in range(d.plant.p)]
    yt, it = plan.tracked, d.plant.tracked
    result = {
        "controller": plan.controller,
        "word": plan.word,
        "scenario": scenario.name,
        "steps": len(run.u),
        "max_abs_diff_bittrue": bits,
        "max_abs_err_u": err(run.u, quant.u),
        "error_bound_u": eb["u"],
    }
    for i, y in enumerate(ys):
        result[f"max_abs_err_{y}"] = err(run.y[:, i], quant.y[:, i])
        result[f"error_bound_{y}"] = eb[y]
    result |= {
        "max_abs_err_u_ideal": err(run.u, ideal.u),
        "bound_u_ideal": eb["u"] + cb["u"],
        f"max_abs_err_{yt}_ideal": err(run.y[:, it], ideal.y[:, it]),
        f"bound_{yt}_ideal": eb[yt] + cb[yt],
        "declared_signals": declared,
        "inputs_clipped": int(np.count_nonzero((run.ins == a.word_min) | (run.ins == a.word_max))),
        "saturations": sum(bt.saturations.values()),
        "saturated_variables": sorted(v for v, n in bt.saturations.items() if n),
        "limit_clamps": sum(bt.clamps.values()),
        "c_seconds": run.seconds,
        "metrics": scenario_metrics(fine, scenario) if scenario.name == "thesis" and d.plant.model == "two_mass" else {},
    }
    result["within_bounds"] = (
        bits == 0
        and result["max_abs_err_u"] <= eb["u"]
        and all(result[f"max_abs_err_{y}"] <= eb[y] for y in ys)
        and result["max_abs_err_u_ideal"] <= result["bound_u_ideal"]
        and result[f"max_abs_err_{yt}_ideal"] <= result[f"bound_{yt}_ideal"]
    )
    result["_traces"] = {"fixed": fine, "float": ideal}
    return result
