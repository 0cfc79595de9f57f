"""The rest point of a controller program, and the proof that a loop is offset-free.

At rest the two-mass plant has both positions equal, y1 = y2 = r', zero velocities, and
u = -d (the load is balanced by the input: the plant has a rigid-body mode, no spring to
ground). A controller program is *at rest* with inputs r, y1 = y2 (= y) = r' when every state
equals its next value. The closed loop is offset-free when, for every r and every constant
load d, the controller has a rest point with r' = r and output u = -d: the closed loop's rest
point is unique (it is stable), so it is that one, and y2 = r exactly.

The equations are linear in the variables; with the plan's coefficients (dyadic rationals, the
real values of the integers) they are solved here exactly, in rational arithmetic. So
"DC gain 1 from r to y2 and 0 from a constant load" is a property of the integers, not of a
floating-point computation. The rounding of each assignment is a bounded error on top (its
steady-state effect is bounded by the plan's error bounds, and is zero at a rest point for an
assignment with rounding-error feedback: its residue is then constant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ctrlgen.realization.program import Program

DIRECTIONS = ("r", "u")
"""Rest directions: unit reference (u = 0), unit output (r = 0, i.e. a load d = -1)."""


def _equations(p: Program, coefs: dict[tuple[str, int], object] | None, one):
    """Rows (dict var -> coefficient) of the rest equations, and the two parameter rows."""
    rows: list[dict[str, object]] = []
    for a in p.assigns:
        row: dict[str, object] = {a.target: one}
        for j, t in enumerate(a.terms):
            c = coefs[(a.target, j)] if coefs is not None else t.coef
            row[t.var] = row.get(t.var, 0 * one) - c
        if a.residue:
            row[a.residue] = row.get(a.residue, 0 * one) - one
            rows.append({p.next_of(a.residue): one})  # nothing is rounded in the linear loop
        rows.append(row)
    for s in p.states:
        rows.append({s: one, p.next_of(s): -one})
    for m in p.measures:
        rows.append({m: one, "r": -one})
    start, end = p.hold
    if start != end:
        rows.append({start: one, end: -one})
    u_var = dict(p.outputs)["u"]
    return rows, [{"r": one}, {u_var: one}]


def rest_vectors(p: Program, tol: float = 1e-9) -> tuple[tuple[tuple[str, int], ...], ...]:
    """Per direction (unit r, unit u) the variables whose rest value in the ideal program is
    an integer (within ``tol``), with that integer."""
    names = list(p.variables)
    idx = {v: k for k, v in enumerate(names)}
    rows, params = _equations(p, None, 1.0)
    M = np.zeros((len(rows) + 2, len(names)))
    for i, row in enumerate(rows + params):
        for v, c in row.items():
            M[i, idx[v]] += float(c)
    out = []
    for k in range(2):
        b = np.zeros(len(rows) + 2)
        b[len(rows) + k] = 1.0
        x, *_ = np.linalg.lstsq(M, b, rcond=None)
        if np.max(np.abs(M @ x - b)) > 1e-7:
            out.append(())
            continue
        out.append(tuple((v, int(round(x[idx[v]]))) for v in names if abs(x[idx[v]] - round(x[idx[v]])) < tol))
    return tuple(out)


def _integer_row(row: dict[str, Fraction], b: Fraction) -> tuple[dict[str, int], int]:
    """The equation row . z = b scaled to integer coefficients (same solutions)."""
    den = 1
    for c in (*row.values(), b):
        den = den * c.denominator // math.gcd(den, c.denominator)
    return {v: int(c * den) for v, c in row.items() if c != 0}, int(b * den)


def _reduced(row: dict[str, int], b: int) -> tuple[dict[str, int], int]:
    """The integer row divided by the gcd of its entries."""
    g = 0
    for c in row.values():
        g = math.gcd(g, c)
    g = math.gcd(g, b)
    if g > 1:
        return {v: c // g for v, c in row.items()}, b // g
    return row, b


def _eliminate(row: dict[str, int], b: int, v: str, prow: dict[str, int], pb: int) -> tuple[dict[str, int], int]:
    """row with its v eliminated by the pivot row prow (integer, fraction-free)."""
    f, p = row[v], prow[v]
    out = {w: c * p for w, c in row.items()}
    for w, c in prow.items():
        out[w] = out.get(w, 0) - f * c
    return _reduced({w: c for w, c in out.items() if c != 0}, b * p - pb * f)


def _solvable(rows: list[dict[str, Fraction]], rhs: list[Fraction]) -> bool:
    """Whether the sparse rational system rows . z = rhs has a solution: Gauss-Jordan
    elimination on the rows scaled to integers (exact, and without a gcd per operation)."""
    pivots: dict[str, tuple[dict[str, int], int]] = {}
    for r0, b0 in zip(rows, rhs):
        row, b = _integer_row(r0, Fraction(b0))
        # reduce by the pivots found so far (each pivot variable appears in its row only)
        for v in [w for w in row if w in pivots]:
            if v in row:
                row, b = _eliminate(row, b, v, *pivots[v])
        if not row:
            if b != 0:
                return False
            continue
        row, b = _reduced(row, b)
        v = next(iter(row))
        # keep the pivots fully reduced (eliminate v from the earlier pivot rows)
        for w, (r2, b2) in list(pivots.items()):
            if v in r2:
                pivots[w] = _eliminate(r2, b2, v, row, b)
        pivots[v] = (row, b)
    return True


NOISE = 1e-9
"""Below this a floating-point DC gain's difference from its exact value is rounding noise: the
loop's matrices hold 1e-16 relative errors, its solve amplifies them by its condition number,
and another machine's kernels round them differently (the tests perturb them by 1e-11)."""


@dataclass(frozen=True)
class OffsetProof:
    """The rest-point check of a plan's integers: ``reference`` (DC gain exactly 1 from r to the
    tracked output) and ``load`` (exactly 0 from a constant load)."""

    reference: bool
    load: bool
    dc_gain_r: float
    dc_gain_d: float

    @property
    def offset_free(self) -> bool:
        return self.reference and self.load

    def text(self) -> str:
        if self.offset_free:
            return "offset-free (proven in rational arithmetic on the integers: DC gain r -> y2 exactly 1, load -> y2 exactly 0)"
        parts = []
        if not self.reference:
            parts.append(f"DC gain r -> y2 is not 1 ({self.dc_gain_r:.6g})")
        if not self.load:
            parts.append(f"DC gain load -> y2 is not 0 ({self.dc_gain_d:.3g})")
        return "not offset-free: " + ", ".join(parts)

    def dc_text(self) -> str:
        """The floating-point DC gains of the quantized loop, a value within :data:`NOISE` of
        the proven one written as that bound: below it the digits are the machine's rounding."""
        r = f"|r -> y2 - 1| < {NOISE:g}" if abs(self.dc_gain_r - 1.0) < NOISE else f"r -> y2 {self.dc_gain_r:.12g}"
        d = f"|load -> y2| < {NOISE:g}" if abs(self.dc_gain_d) < NOISE else f"load -> y2 {self.dc_gain_d:.3g}"
        return f"quantized loop DC gains in floating point: {r}, {d}"


def prove_offset_free(p: Program, coefs: dict[tuple[str, int], Fraction], dc_gain_r: float, dc_gain_d: float) -> OffsetProof:
    """Exact rest-point check of program ``p`` with rational coefficients ``coefs``."""
    rows, params = _equations(p, coefs, Fraction(1))
    # both directions in one elimination: the right-hand sides are two extra columns
    rows = rows + [params[0] | {"#r": Fraction(-1)}, params[1] | {"#u": Fraction(-1)}]
    ok = [_solvable_for(rows, col) for col in ("#r", "#u")]
    return OffsetProof(reference=ok[0], load=ok[1], dc_gain_r=dc_gain_r, dc_gain_d=dc_gain_d)


def _solvable_for(rows: list[dict[str, Fraction]], col: str) -> bool:
    """Whether the homogeneous system in the variables and the parameter columns has a
    solution with parameter ``col`` = 1 and the other parameters 0."""
    fixed = [{c: Fraction(1)} for c in ("#r", "#u")]
    rhs = [Fraction(0)] * len(rows) + [Fraction(int(c == col)) for c in ("#r", "#u")]
    return _solvable(rows + fixed, rhs)
