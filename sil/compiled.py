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

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ctrlgen.design.plant import Plant
from ctrlgen.design.sampling import pfoh
from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.fixed.plan import Plan
from ctrlgen.sil.build import Built
from ctrlgen.sil.child import Out, call_isolated
from ctrlgen.sil.loop import Trace, output_noise
from ctrlgen.sil.metrics import scenario_metrics
from ctrlgen.sil.scenario import Scenario
from ctrlgen.sil.simulate import simulate_spec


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


def hold_terms(plant: Plant, h: float, hold: str, dac_updates: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(g_start, g_end, g_slot) of the plant update over one period.

    zoh:       x_{k+1} = Phi x + Gamma u
    foh:       x_{k+1} = Phi x + (Gamma - Gamma1/h) u_start + Gamma1/h u_end
    staircase: x_{k+1} = Phi x + sum_j Phi((M-1-j) h/M) Gamma(h/M) ramp(j)   (M DAC slots)
    """
    A, B = plant.A, plant.B
    s = pfoh(A, B, h)
    G, G1 = s.Gamma[:, 0], s.Gamma1[:, 0]
    zero = np.zeros(plant.n)
    if hold == "zoh":
        return G, zero, np.zeros((0, plant.n))
    if hold == "foh":
        return G - G1 / h, G1 / h, np.zeros((0, plant.n))
    if hold == "staircase":
        tau = h / dac_updates
        g = pfoh(A, B, tau).Gamma[:, 0]
        slots = np.array([pfoh(A, B, (dac_updates - 1 - j) * tau).Phi @ g for j in range(dac_updates)])
        return zero, zero, slots
    raise ValueError(f"unknown hold {hold!r}")


def disturbance_effect(plant: Plant, h: float, scenario: Scenario, K: int) -> np.ndarray:
    """w_k = integral over period k of e^{A(h-s)} B d(kh + s) ds, exact for steps anywhere."""
    A, B = plant.A, plant.B_load
    s = pfoh(A, B, h)
    t = np.arange(K) * h
    w = np.outer(scenario.d(t), s.Gamma[:, 0])
    for e in scenario.events():
        k = int(np.floor(e / h + 1e-12))
        if k >= K or abs(e - t[k]) < 1e-12:
            continue  # on a sample instant: already covered
        cuts = [0.0] + sorted(x - t[k] for x in scenario.events() if t[k] < x < t[k] + h) + [h]
        acc = np.zeros(plant.n)
        for a, b in zip(cuts, cuts[1:]):
            piece = pfoh(A, B, b - a)
            acc = piece.Phi @ acc + piece.Gamma[:, 0] * float(scenario.d(t[k] + a))
        w[k] = acc
    return w


def _plant_arrays(plant: Plant, h: float, hold: str, dac: int, scenario: Scenario, K: int) -> list:
    """The harness's arguments that describe the plant and the scenario, as contiguous float
    arrays: Phi, C, the hold's input terms, the reference, the disturbance's effect, the noise."""
    t = np.arange(K) * h
    g_s, g_e, g_slot = hold_terms(plant, h, hold, dac)
    s = pfoh(plant.A, plant.B, h)
    slot_arr = np.ascontiguousarray(g_slot if len(g_slot) else np.zeros((1, plant.n))).ravel()
    return [
        np.ascontiguousarray(s.Phi, dtype=float).ravel(),
        np.ascontiguousarray(plant.C, dtype=float).ravel(),
        np.ascontiguousarray(g_s, dtype=float),
        np.ascontiguousarray(g_e, dtype=float),
        len(g_slot),
        slot_arr,
        np.ascontiguousarray(scenario.r(t), dtype=float),
        np.ascontiguousarray(disturbance_effect(plant, h, scenario, K), dtype=float).ravel(),
        np.ascontiguousarray(output_noise(scenario, t, np.arange(K), plant.p), dtype=float).ravel(),
    ]


def run_c(
    built: Built, scenario: Scenario, hold: str | None = None, dac_updates: int | None = None, plant: Plant | None = None
) -> CRun:
    """The C controller in closed loop with the plant (the plan's, or ``plant``: a variant of
    it), inside the harness."""
    plan = built.plan
    spec = plan.spec
    plant = plant or spec.plant
    hold = hold or spec.hold
    h = spec.h
    K = int(round(scenario.t_end / h)) + 1
    p = plan.program
    itype = np.int32 if plan.word == 32 else np.int16
    n_x = plant.n
    # the harness runs in a child process (ctrlgen.sil.child); xs row k is written when step k starts,
    # so the rows written tell the step reached after a failure
    outputs = [
        Out(itype, K * len(p.inputs)),
        Out(itype, K * len(p.outputs)),
        Out(itype, K * len(p.states)),
        Out(np.float64, K * n_x, np.nan),
    ]
    n, seconds, (ins, outs, states, xs) = call_isolated(
        built,
        f"{built.prefix}_sil_run",
        [K, *_plant_arrays(plant, h, hold, dac_updates or spec.dac_updates, scenario, K), *outputs],
        steps=K,
        h=h,
        reached=lambda o: int(np.count_nonzero(~np.isnan(o[3][0::n_x]))),
    )
    if n != K:
        raise ValueError(f"{built.prefix}: the harness refused hold {hold!r}")
    outs = outs.reshape(K, -1)
    u_col = [f for f, _ in p.outputs].index("u")
    xs = xs.reshape(K, n_x)
    return CRun(
        ins=ins.reshape(K, -1),
        outs=outs,
        states=states.reshape(K, -1),
        xs=xs,
        u=_u_real(plan, outs[:, u_col], plan.formats[plan.u_var].frac),
        y=xs @ plant.C.T,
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


@dataclass(frozen=True)
class SILResult:
    """The SIL checks of one controller on one scenario. The errors are the largest |C - float|
    at the samples: against the float program with the plan's (quantized) coefficients on u
    and every plant output (``err_y``, bounded by ``bound_y``), and against the ideal float
    program on u and the tracked output."""

    controller: str
    word: int
    scenario: str
    steps: int
    max_abs_diff_bittrue: int
    err_u: float
    bound_u: float
    err_y: tuple[float, ...]
    bound_y: tuple[float, ...]
    err_u_ideal: float
    bound_u_ideal: float
    tracked: str
    err_tracked_ideal: float
    bound_tracked_ideal: float
    declared_signals: bool
    inputs_clipped: int
    saturations: int
    saturated_variables: tuple[str, ...]
    limit_clamps: int
    c_seconds: float
    metrics: dict[str, float]
    traces: dict[str, Trace] = field(default_factory=dict, compare=False, repr=False)
    """"fixed": the C run's intersample response, "float": the ideal float program's."""

    @property
    def within_bounds(self) -> bool:
        return (
            self.max_abs_diff_bittrue == 0
            and self.err_u <= self.bound_u
            and all(e <= b for e, b in zip(self.err_y, self.bound_y))
            and self.err_u_ideal <= self.bound_u_ideal
            and self.err_tracked_ideal <= self.bound_tracked_ideal
        )

    def to_json(self) -> dict[str, Any]:
        """The result as ``ctrlgen sil --json`` prints it (without the traces)."""
        out: dict[str, Any] = {
            "controller": self.controller,
            "word": self.word,
            "scenario": self.scenario,
            "steps": self.steps,
            "max_abs_diff_bittrue": self.max_abs_diff_bittrue,
            "max_abs_err_u": self.err_u,
            "error_bound_u": self.bound_u,
        }
        for i, (e, b) in enumerate(zip(self.err_y, self.bound_y)):
            out[f"max_abs_err_y{i + 1}"] = e
            out[f"error_bound_y{i + 1}"] = b
        return out | {
            "max_abs_err_u_ideal": self.err_u_ideal,
            "bound_u_ideal": self.bound_u_ideal,
            f"max_abs_err_{self.tracked}_ideal": self.err_tracked_ideal,
            f"bound_{self.tracked}_ideal": self.bound_tracked_ideal,
            "declared_signals": self.declared_signals,
            "inputs_clipped": self.inputs_clipped,
            "saturations": self.saturations,
            "saturated_variables": list(self.saturated_variables),
            "limit_clamps": self.limit_clamps,
            "c_seconds": self.c_seconds,
            "metrics": self.metrics,
            "within_bounds": self.within_bounds,
        }


def sil_check(built: Built, scenario: Scenario, substeps: int = 8) -> SILResult:
    """All SIL checks of one controller on one scenario, from its build (and so its plan) alone."""
    return sil_check_run(built, scenario, substeps)[0]


def sil_check_run(built: Built, scenario: Scenario, substeps: int = 8) -> tuple[SILResult, CRun, BitTrue]:
    """:func:`sil_check`, with the C run and the bit-true model that replayed it."""
    from ctrlgen.realization.program import FloatProgram

    plan = built.plan
    spec = plan.spec
    run = run_c(built, scenario)
    bits, bt = bittrue_replay(plan, run)

    # (a run's sample arrays do not depend on substeps; the ideal one is plotted too)
    quant = simulate_spec(spec, FloatProgram(plan.quantized_program()), scenario, 1)
    ideal = simulate_spec(spec, FloatProgram(plan.program), scenario, substeps)
    fine = simulate_spec(spec, _Replay(run.u), scenario, substeps, resync=run.xs)

    def err(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.abs(a - b).max())

    eb, cb = plan.error_bound, plan.coefficient_error_bound
    a = plan.arith
    t = np.arange(len(run.u)) * spec.h
    b = plan.bounds
    tiny = 1.0 + 1e-12
    declared = (
        float(np.abs(scenario.r(t)).max()) <= b.r_max * tiny
        and float(np.abs(scenario.d(t)).max()) <= b.d_max * tiny
        and float(np.abs(scenario.noise(t, np.arange(len(t)))).max()) <= b.n_max * tiny
    )
    ys = [f"y{i + 1}" for i in range(spec.plant.p)]
    yt, it = plan.tracked, spec.plant.tracked
    result = SILResult(
        controller=plan.controller,
        word=plan.word,
        scenario=scenario.name,
        steps=len(run.u),
        max_abs_diff_bittrue=bits,
        err_u=err(run.u, quant.u),
        bound_u=eb["u"],
        err_y=tuple(err(run.y[:, i], quant.y[:, i]) for i in range(len(ys))),
        bound_y=tuple(eb[y] for y in ys),
        err_u_ideal=err(run.u, ideal.u),
        bound_u_ideal=eb["u"] + cb["u"],
        tracked=yt,
        err_tracked_ideal=err(run.y[:, it], ideal.y[:, it]),
        bound_tracked_ideal=eb[yt] + cb[yt],
        declared_signals=declared,
        inputs_clipped=int(np.count_nonzero((run.ins == a.word_min) | (run.ins == a.word_max))),
        saturations=sum(bt.saturations.values()),
        saturated_variables=tuple(sorted(v for v, n in bt.saturations.items() if n)),
        limit_clamps=sum(bt.clamps.values()),
        c_seconds=run.seconds,
        metrics=scenario_metrics(fine, scenario) if scenario.name == "thesis" and spec.plant.thesis else {},
        traces={"fixed": fine, "float": ideal},
    )
    return result, run, bt
