"""Bumpless start and transfer: the controller state that continues from the current
measurement y and actuator output u0 without a kick (``<prefix>_init_at``), in float and in
the plan's integers.

The state is a linear function of (r, y..., u0). With the output limits inactive a program is
x+ = A x + B w, u = C x + D w (w = the inputs). Among the states with u = u0 exactly, init_at
takes the one closest to rest: it minimises |(A - I) x + B w| subject to C x + D w = u0 (the
KKT system, least-norm where rest leaves a direction free). So the first output equals u0, and
at a true rest (y constant, u0 balancing the load, r = y) every state is at rest too: PI and
PID put y and r into their old values and the remainder of u0 into the integral; the state
feedback puts the estimate where the innovations vanish, u0 into the disturbance estimate and
the reference model at rest at r. Rounding-error residues start at 0.

In integers each state is one sum of products of the input words and u0 (u's format), rounded
once and saturated to the word, like every assignment of the plan: the coefficients are placed
so that sum |c_j| 2^(w-1) + 2^(shift-1) fits the accumulator, so no input words whatever can
overflow it, and the saturation keeps the state a valid word when the inputs lie outside the
declared signals (then the start is bumpless only as far as the word allows).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ctrlgen.errors import PlanError
from ctrlgen.exact import lstsq_sym, mm
from ctrlgen.fixed.arith import saturate
from ctrlgen.fixed.plan import Plan
from ctrlgen.realization.program import FloatProgram, Program, run_float

U0 = "u0"


def linear_model(p: Program) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """(A, B, C, D, states) of ``p`` with its limits removed (residue states excluded: nothing
    is rounded in float, they stay 0). Columns of B and D in the order of ``p.inputs``."""
    free = replace(p, assigns=tuple(replace(a, clamp=None) for a in p.assigns))
    states = [s for s in p.states if s not in p.residues]
    u_var = dict(p.outputs)["u"]
    zero_s = {s: 0.0 for s in p.states}
    zero_w = {v: 0.0 for v in p.inputs}

    def probe(state: dict, inputs: dict) -> np.ndarray:
        vals, nxt = run_float(free, state, inputs)
        return np.array([nxt[s] for s in states] + [vals[u_var]])

    cols_x = [probe(zero_s | {s: 1.0}, zero_w) for s in states]
    cols_w = [probe(zero_s, zero_w | {v: 1.0}) for v in p.inputs]
    X, W = np.array(cols_x).T, np.array(cols_w).T
    n = len(states)
    return X[:n], W[:n], X[n:], W[n:], states


def init_gains(p: Program) -> tuple[list[str], np.ndarray]:
    """(states, G): the bumpless state is G @ [w..., u0] (one row per state)."""
    A, B, C, D, states = linear_model(p)
    n, m = len(states), len(p.inputs)
    M = A - np.eye(n)
    K = np.block([[2 * mm(M.T, M), C.T], [C, np.zeros((1, 1))]])
    # right-hand sides for unit w_j and unit u0
    rhs = np.zeros((n + 1, m + 1))
    rhs[:n, :m] = -2 * mm(M.T, B)
    rhs[n, :m] = -D[0]
    rhs[n, m] = 1.0
    sol = lstsq_sym(K, rhs)
    G = sol[:n]
    if not np.allclose(C @ G, np.concatenate([-D[0], [0.0]]) + np.eye(1, m + 1, m), atol=1e-9):
        raise PlanError(f"{p.controller}: u cannot be set from the state (no bumpless start)")
    return states, G


def float_init_at(ctrl: FloatProgram, r: float, y, u0: float) -> None:
    """Set a float program's state for a bumpless start (the float reference of init_at)."""
    states, G = init_gains(ctrl.p)
    w = np.concatenate([[float(r)], np.atleast_1d(np.asarray(y, dtype=float)), [float(u0)]])
    ctrl.state = {s: 0.0 for s in ctrl.p.states} | dict(zip(states, (G @ w).tolist()))


@dataclass(frozen=True)
class InitTerm:
    coef: int
    var: str  # an input or "u0"
    real: float  # the real gain the integer stands for
    ideal: float  # the gain from the program


@dataclass(frozen=True)
class InitAssign:
    """state = sat(floor((sum coef var + 2^(shift-1)) / 2^shift)), exact in the accumulator."""

    target: str
    terms: tuple[InitTerm, ...]
    shift: int
    acc_bound: int  # sum |coef| 2^(w-1) + rounding constant: proven to fit the accumulator
    offset: int = 0  # [io]: -sum coef zero of the converter words read (their zero counts)

    @property
    def round_const(self) -> int:
        return 1 << (self.shift - 1) if self.shift > 0 else 0


def init_plan(plan: Plan) -> tuple[InitAssign, ...]:
    """The integer init_at of ``plan``, from its quantized program (so it depends on the plan's
    integers only); residue states are not listed (they start at 0)."""
    states, G = init_gains(plan.quantized_program())
    a = plan.arith
    # the arguments as the in and out structs hold them (an ADC count before its entry shift)
    args = [_struct_format(plan.formats[v]) for v in plan.program.inputs] + [plan.formats[plan.u_var]]
    names = list(plan.program.inputs) + [U0]
    out = []
    for s, row in zip(states, G):
        out.append(_place(s, plan.formats[s].lsb, row, args, names, a))
    return tuple(out)


def _struct_format(f):
    return replace(f, frac=0, zero=f.zero * 2.0**-f.frac, span=0) if f.raw else f


def _place(target: str, lsb: float, row: np.ndarray, args: list, names: list[str], a) -> InitAssign:
    """The largest shift (finest coefficients) whose integers fit the coefficient word and
    whose accumulator fits for any input words."""
    wmax = 1 << (a.word - 1)
    for shift in range(a.acc - 2, -1, -1):
        coefs = [int(np.round(g * (f.lsb / lsb) * 2.0**shift)) for g, f in zip(row, args)]
        rc = 1 << (shift - 1) if shift > 0 else 0
        offset = -int(np.round(sum(c * f.zero for c, f in zip(coefs, args))))
        bound = sum(abs(c) for c in coefs) * wmax + rc + abs(offset)
        if max(abs(c) for c in coefs) <= a.coef_max and bound <= a.acc_max:
            terms = tuple(
                InitTerm(c, n, c * (lsb / f.lsb) * 2.0**-shift, float(g)) for c, n, f, g in zip(coefs, names, args, row) if c != 0
            )
            return InitAssign(target, terms, shift, bound, offset)
    raise PlanError(f"{target}: its bumpless-start gains do not fit {a.coeftype} coefficients")


def init_at_ints(plan: Plan, assigns: tuple[InitAssign, ...], inputs: list[int], u0: int) -> dict[str, int]:
    """Every state's integer after init_at(inputs..., u0): the bit-true model of the C."""
    w = dict(zip(list(plan.program.inputs) + [U0], [*inputs, u0]))
    values = {s: 0 for s in plan.program.states}
    for ia in assigns:
        acc = sum(t.coef * w[t.var] for t in ia.terms) + ia.offset
        if ia.shift > 0:
            acc = (acc + ia.round_const) >> ia.shift
        values[ia.target] = saturate(acc, plan.word)[0]
    return values


def set_bittrue_state(bt, values: dict[str, int]) -> None:
    """Put init_at's state into a :class:`ctrlgen.fixed.bittrue.BitTrue`."""
    for s, k in zip(bt.plan.program.states, bt.states):
        bt.v[k] = values[s]
