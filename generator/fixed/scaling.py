"""Scaling rules of the fixed-point plan: formats from ranges, the variables that share a
format, the accumulator binary point and integer coefficients of one assignment, and the
checks on what quantization may drop. :func:`ctrlgen.fixed.plan.make_plan` applies them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from ctrlgen.errors import PlanError
from ctrlgen.fixed.arith import Arith, Format, quantize_coefficient, round_half_up
from ctrlgen.realization.program import Assign, Program


class FeedbackError(PlanError):
    """Rounding-error feedback was asked for an assignment whose rounding cannot carry it."""

    def __init__(self, target: str, message: str):
        super().__init__(message)
        self.target = target


@dataclass(frozen=True)
class PlannedTerm:
    """One product C * V: coefficient integer ``coef`` with ``frac`` fraction bits."""

    var: str
    coef: int
    frac: int
    ideal: float
    source: str
    scale: float = 1.0
    """Scale of the variable over that of the target (both 1 unless one is a raw converter word)."""

    @property
    def real(self) -> float:
        return math.ldexp(self.coef, -self.frac) * self.scale

    @property
    def rel_error(self) -> float:
        return abs(self.real - self.ideal) / abs(self.ideal)


@dataclass(frozen=True)
class PlannedAssign:
    """target := sat(round(sum C_j V_j / 2^shift)) with the accumulator at ``acc_frac``."""

    target: str
    acc_frac: int
    shift: int
    terms: tuple[PlannedTerm, ...]
    dropped: tuple[PlannedTerm, ...]
    clamp: tuple[int, int] | None
    acc_bound: int
    exact: bool
    comment: str
    residue: str | None = None
    """Rounding-error feedback (see :class:`ctrlgen.realization.program.Assign`): the residue state,
    a word on the accumulator's binary point, added to the sum before the rounding."""
    pivots: tuple[str, ...] = ()
    """Terms whose integer was set so that the rest relation holds exactly (difference form)."""
    offset: int = 0
    """Added to the sum before the rounding (on the accumulator's binary point): the zero
    counts of raw words, round(zero_target 2^shift - sum C_j zero_j), so the sum is of real values."""
    offset_error: float = 0.0
    """|offset - its exact value| / 2^shift: a constant error, in LSBs of the target."""

    @property
    def round_const(self) -> int:
        return 1 << (self.shift - 1) if self.shift > 0 else 0

    @property
    def copy_of(self) -> str | None:
        """The source variable if this assignment is an exact copy (one term C = 2^shift):
        the C then assigns the word directly (same result, no multiply)."""
        if len(self.terms) == 1 and self.shift >= 0 and self.terms[0].coef == 1 << self.shift and self.offset == 0:
            return self.terms[0].var
        return None


def int_bits_for(bound: float, margin: int, arith: Arith) -> int:
    """Smallest integer bits m whose word maximum (2^m - LSB) covers bound * 2^margin."""
    target = bound * 2.0**margin
    if target <= 0.0:
        return -(arith.word - 2)
    m = math.ceil(math.log2(target))
    while format_for(arith, m).max_real < target:
        m += 1
    return m


def format_for(arith: Arith, int_bits: int) -> Format:
    return Format(word=arith.word, frac=arith.word - 1 - int_bits)


def share_groups(p: Program, clamped: set[str]) -> dict[str, str]:
    """Variables that must share a format: a state and its next value, a copy and its source
    (so copies are exact). Returns var -> representative."""
    parent = {v: v for v in p.variables}

    def find(v: str) -> str:
        while parent[v] != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    def union(a: str, b: str) -> None:
        parent[find(a)] = find(b)

    for s in p.states:
        union(s, p.next_of(s))
    for a, b in p.same_format:
        union(a, b)
    for a in p.assigns:
        if a.target in p.raw_words:  # a DAC code has its own (raw) format
            continue
        if a.clamp is None and len(a.terms) == 1 and a.terms[0].coef == 1.0:
            src = a.terms[0].var
            # a copy of a clamped variable is bounded by the limits, like its source
            if src in clamped or find(src) != find(a.target):
                union(a.target, src)
    return {v: find(v) for v in p.variables}


def floor_ranges(p: Program, int_bits: dict[str, int], groups: dict[str, str], limited: set[str], arith: Arith) -> None:
    """Raise the MSB of a target that lies more than coef - 2 bits below its largest term
    (|c_j| 2^m_j). A range that small comes from an exact cancellation (e.g. a disturbance
    estimate when no disturbance is declared), which fixed point does not reproduce; with the
    floor the target's own coefficients (its integrator's 1, say) stay representable."""
    for _ in range(len(p.assigns) + 1):
        changed = False
        for a in p.assigns:
            if a.target in limited:
                continue
            live = [math.log2(abs(t.coef)) + int_bits[t.var] for t in a.terms if t.coef != 0.0]
            if not live:
                continue
            top = max(live)
            low = math.ceil(top) - (arith.coef - 2)
            if int_bits[a.target] < low:
                for v in p.variables:
                    if groups[v] == groups[a.target]:
                        int_bits[v] = max(int_bits[v], low)
                changed = True
        if not changed:
            return


def _rest_exact(terms: list[PlannedTerm], target: str, rest: tuple[tuple[tuple[str, int], ...], ...]) -> tuple[str, ...]:
    """Set one integer per rest direction so that the rest values satisfy the assignment
    exactly: sum_j c_j rho_j = rho_target with the quantized c_j. The pivot is a term with
    rho = +-1 that no other direction uses, on the finest coefficient grid (smallest variable
    fraction, so the others' grids divide it), the largest of those. Returns the pivots."""
    dirs = [dict(r) for r in rest]
    pivots = []
    for k, rho in enumerate(dirs):
        if target not in rho or any(t.var not in rho for t in terms):
            continue
        live = [i for i, t in enumerate(terms) if rho[t.var] != 0]
        if not live:
            continue
        others = [d for m, d in enumerate(dirs) if m != k]
        fmin = max(terms[i].frac for i in live)
        cands = [
            i
            for i in live
            if abs(rho[terms[i].var]) == 1 and terms[i].frac == fmin and all(d.get(terms[i].var, 1) == 0 for d in others)
        ]
        if not cands:
            continue
        p = max(cands, key=lambda i: abs(terms[i].ideal))
        rest_sum = Fraction(rho[target]) - sum(
            (
                Fraction(terms[i].coef, 1 << terms[i].frac)
                if terms[i].frac >= 0
                else Fraction(terms[i].coef * (1 << -terms[i].frac))
            )
            * rho[terms[i].var]
            for i in live
            if i != p
        )
        need = (
            rest_sum
            * rho[terms[p].var]
            * (Fraction(1 << terms[p].frac) if terms[p].frac >= 0 else Fraction(1, 1 << -terms[p].frac))
        )
        if need.denominator != 1:
            continue
        t = terms[p]
        terms[p] = PlannedTerm(t.var, int(need), t.frac, t.ideal, t.source)
        pivots.append(t.var)
    return tuple(pivots)


def plan_assign(
    a: Assign, formats: dict[str, Format], arith: Arith, rest: tuple[tuple[tuple[str, int], ...], ...] = ()
) -> PlannedAssign:
    """Pick the largest accumulator binary point F that keeps every coefficient inside the
    coefficient word and every accumulator value (any word inputs) inside the accumulator.
    With ``rest`` (the difference realization) the integers satisfy the rest relations exactly."""
    ft = formats[a.target].frac
    amp = 1 << (arith.word - 1)
    # a raw converter word reads as (V - zero) / scale: its scale moves into the coefficients
    st = formats[a.target].scale
    ratio = [formats[t.var].scale / st for t in a.terms]
    coef = [t.coef / r if r != 1.0 else t.coef for t, r in zip(a.terms, ratio)]
    # a zero coefficient (a Term given with 0.0) places nothing: it is kept as a dropped term
    mags = [(abs(c), formats[t.var].frac) for t, c in zip(a.terms, coef) if t.coef != 0.0]
    span = [formats[t.var].span or amp for t in a.terms]  # an ADC word is clamped to its converter's words
    if mags:
        F = min(f + math.floor(math.log2(arith.coef_max / c)) for c, f in mags)
        total = sum(abs(c) * 2.0 ** -formats[t.var].frac * m for t, c, m in zip(a.terms, coef, span) if t.coef != 0.0)
        F = min(F, math.floor(math.log2(arith.acc_max / total)))
    else:  # nothing to sum: the target is 0, on its own binary point
        F = ft
    if a.residue:  # the residue (|e| <= 2^(shift-1)) is a word: shift < word (ctrlgen_res_i<w>)
        F = min(F, ft + arith.word - 1)
    while True:
        terms_l = [
            PlannedTerm(t.var, quantize_coefficient(c, F - formats[t.var].frac), F - formats[t.var].frac, t.coef, t.source, r)
            for t, c, r in zip(a.terms, coef, ratio)
        ]
        pivots = _rest_exact(terms_l, a.target, rest) if rest else ()
        terms = tuple(terms_l)
        shift = F - ft
        offset, off_err = _offset(terms, formats, formats[a.target].zero, shift, a.target)
        # a residue is a word added to the sum (|residue| <= 2^(shift-1) unless saturated)
        bound = (
            sum(abs(t.coef) * m for t, m in zip(terms, span))
            + (amp if a.residue else 0)
            + (1 << (shift - 1) if shift > 0 else 0)
            + abs(offset)
        )
        if shift < 0:
            bound <<= -shift
        if all(abs(t.coef) <= arith.coef_max for t in terms) and bound <= arith.acc_max:
            break
        F -= 1
    bound = max(bound, 1)  # (an upper bound still; an assignment of nothing would report log2(0))
    kept = tuple(t for t in terms if t.coef != 0)
    dropped = tuple(t for t in terms if t.coef == 0)
    exact = shift <= 0 or all(t.coef % (1 << shift) == 0 for t in kept)
    clamp = None
    if a.clamp is not None:
        lo, hi = a.clamp
        clamp = (math.ceil(lo * 2.0**ft), math.floor(hi * 2.0**ft))
        if clamp[0] < -amp or clamp[1] > amp - 1:
            raise PlanError(f"{a.target}: limits {a.clamp} do not fit {formats[a.target].q}")
    if a.residue and (shift <= 0 or shift > arith.word - 1 or clamp is not None):
        raise FeedbackError(
            a.target, f"{a.target}: rounding-error feedback needs a rounding shift of 1 to {arith.word - 1} bits (here {shift})"
        )
    exact = exact and off_err == 0.0
    return PlannedAssign(a.target, F, shift, kept, dropped, clamp, bound, exact, a.comment, a.residue, pivots, offset, off_err)


def _offset(terms, formats: dict[str, Format], zero_target: float, shift: int, target: str) -> tuple[int, float]:
    """The constant of a sum that reads or writes raw words (see :attr:`PlannedAssign.offset`)
    and its rounding error in LSBs of the target."""
    if not zero_target and not any(formats[t.var].zero for t in terms):
        return 0, 0.0
    if shift < 0:
        raise PlanError(f"{target}: a sum with converter zero counts needs a right shift")
    exact = Fraction(zero_target) * (1 << shift) - sum(t.coef * Fraction(formats[t.var].zero) for t in terms)
    off = round_half_up(exact)
    return off, float(abs(off - exact) / (1 << shift))


def limited_regime(p: Program, guaranteed: dict[str, float], limited: set[str], limit_mag: float) -> dict[str, float]:
    """Ranges that must hold while the output limits are engaged, for the variables that the
    program bounds by a sum (``Program.sum_bounds``: the PFOH's u_fb, |u_fb| <= |u| + |u_ff| +
    |xihat| whatever the limits do) and for what one step computes from them (|sum c_j v_j| <=
    sum |c_j| |v_j|). Without them u_fb, the anti-windup state, would saturate when u is held
    at a limit, and the estimator would lose track of the applied u."""
    out: dict[str, float] = {}
    for var, parts in p.sum_bounds:
        bound = sum(limit_mag if x in limited else guaranteed[x] for x in parts)
        state = p.state_of(var)
        for v in (var, state) if state else (var,):
            out[v] = max(guaranteed[v], bound)
    for a in p.assigns:
        if a.target in limited or not any(t.var in out for t in a.terms):
            continue
        reach = sum(abs(t.coef) * (out.get(t.var) or (limit_mag if t.var in limited else guaranteed[t.var])) for t in a.terms)
        if reach > guaranteed[a.target] and a.target not in out:
            out[a.target] = reach
    return out


def check_dropped(
    label: str,
    assigns: tuple[PlannedAssign, ...],
    formats: dict[str, Format],
    guaranteed: dict[str, float],
    optional: frozenset[str] = frozenset(),
) -> list[str]:
    """A coefficient may round to 0 only if its term could never move the target by more than
    half an LSB; otherwise the arithmetic cannot represent the controller (PlanError).

    A pair c u - c v with u := clamp(v), like the PFOH's correction for a limited u, is zero
    while the limit is inactive (up to the rounding of u); losing it only loses the correction.
    Such losses are returned as notes.
    """
    copies = {pa.target: pa.terms[0].var for pa in assigns if pa.clamp is not None and len(pa.terms) == 1}
    notes = []
    for a in assigns:
        half = 0.5 * formats[a.target].lsb
        paired: set[int] = set()
        for i, t in enumerate(a.dropped):
            for k, t2 in enumerate(a.dropped):
                if k != i and t2.ideal == -t.ideal and copies.get(t.var) == t2.var:
                    reach = abs(t.ideal) * 0.5 * formats[t.var].lsb
                    if reach <= half:
                        paired |= {i, k}
                        notes.append(
                            f"{a.target}: the correction {t.source} (u_limited - u) rounds to 0: with the limit engaged it is lost"
                        )
        for i, t in enumerate(a.dropped):
            # a pivot of 0: the rest relation says so exactly; a low word (``optional``) that
            # rounds to 0 leaves its state's rounding as it was without it
            if i in paired or t.var in a.pivots or t.var in optional:
                continue
            reach = abs(t.ideal) * max(guaranteed[t.var], formats[t.var].lsb)
            if reach > half:
                raise PlanError(
                    f"plan {label}: {a.target}: the term {t.source} * {t.var} (up to {reach:.3g}) rounds to 0, "
                    f"more than half an LSB of {a.target} ({formats[a.target].q}); the terms of this assignment span "
                    f"more than the {formats[a.target].word}-bit coefficients can hold"
                )
    return notes


def quantized_program(p: Program, assigns: tuple[PlannedAssign, ...]) -> Program:
    coefs = {}
    for a, pa in zip(p.assigns, assigns):
        real = {(t.var, t.source): t.real for t in pa.terms} | {(t.var, t.source): 0.0 for t in pa.dropped}
        for j, t in enumerate(a.terms):
            coefs[(a.target, j)] = real[(t.var, t.source)]
    return p.with_coefficients(coefs)


def coarse_parts(a: Assign, pa: PlannedAssign, rest: tuple[tuple[tuple[str, int], ...], ...], drop: int) -> dict[int, float]:
    """The coarse parts of the coefficients of ``a`` (planned as ``pa``) for
    :meth:`Program.with_fine_parts`: term index -> each coefficient rounded to ``drop`` bits
    coarser than its integer in ``pa`` (so that it stays exact if the accumulator loses a bit,
    and the fine sum, which carries the rest, needs no binary point finer than the target's
    accumulator), with the rest relations made exact again, as in the difference realization
    (then the fine sum is 0 at rest, exactly). Terms whose coefficient is already exact are left out."""
    planned = {(t.var, t.source): t for t in pa.terms + pa.dropped}
    coarse = []
    for t in a.terms:
        q = planned[(t.var, t.source)]
        coarse.append(PlannedTerm(q.var, quantize_coefficient(t.coef, q.frac - drop), q.frac - drop, t.coef, q.source, q.scale))
    _rest_exact(coarse, a.target, rest)
    return {j: c.real for j, (c, t) in enumerate(zip(coarse, a.terms)) if c.real != t.coef}
