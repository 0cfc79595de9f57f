"""Cost of one step of a planned program: the instructions of the multiply-accumulate bound on
the Cortex-M4, the figure the plan weighs its realizations by and the target report measures
against.

The bound (for the Cortex-M4, whose SMLAL/SMLABB accumulate a product in one instruction)
counts what the shipped program multiplies on its common path (no limit active): 2
instructions (load, multiply-accumulate) per product of every assignment that is not an exact
copy, except the limit corrections c u - c v (the C adds them only while the limit is active,
they are 0 otherwise), and per rounding-error feedback two more products (the residue added to
the sum, and the residue acc - t 2^s kept for the next step); plus the rounding of each such
assignment: with a 64-bit accumulator (32-bit words) 7 (start the sum at half an LSB: 2; shift
the 64-bit sum to the word: 2; saturate with one high-word test: 3), with a 32-bit accumulator
(16-bit words) 2 (half an LSB; SSAT with its shift: the bound's form, the generated C's default
int16 test of floor(x / 2^15) takes a few more, shared with the residue's). Stores of outputs and states, clamps and
copies are free. A word length between 16 and 32 (an analysis plan) is costed as the int32 C
that would carry it: an accumulator wider than 32 bits is a 64-bit one.
"""

from __future__ import annotations

from ctrlgen.fixed.planned import Plan
from ctrlgen.fixed.scaling import PlannedAssign, PlannedTerm

ROUNDING_INSTRUCTIONS = {64: 7, 32: 2}  # by accumulator width (module doc)


def limited_copies(plan: Plan) -> dict[str, str]:
    """Limited variable -> the variable it limits, for the limits applied as exact copies
    (u = clamp(v)): there u == v unless the limit is active."""
    return {a.target: a.copy_of for a in plan.assigns if a.clamp is not None and a.copy_of is not None}


def limit_terms(
    pa: PlannedAssign, limits: dict[str, str]
) -> tuple[tuple[PlannedTerm, ...], tuple[str, str, tuple[PlannedTerm, PlannedTerm]] | None]:
    """The terms of ``pa`` split into those always computed and a limit correction
    c u - c v (u = clamp(v)), which is exactly 0 unless the limit is active, so the C adds it
    only then: (always, (u, v, (term c u, term -c v)) or None). The sum is exact in the
    accumulator whatever the order (its bound is the sum of the terms' magnitudes)."""
    by_var = {t.var: t for t in pa.terms}
    for u, v in limits.items():
        tu, tv = by_var.get(u), by_var.get(v)
        if tu is not None and tv is not None and tu.coef == -tv.coef and len(by_var) == len(pa.terms):
            return tuple(t for t in pa.terms if t is not tu and t is not tv), (u, v, (tu, tv))
    return tuple(pa.terms), None


def products(plan: Plan) -> int:
    """Number of products C * V in one step: the terms of every assignment that is not an exact copy."""
    return sum(len(a.terms) for a in plan.assigns if a.copy_of is None)


def limit_products(plan: Plan) -> int:
    """The products of the limit corrections c u - c v, which the C computes only while the limit is active."""
    limits = limited_copies(plan)
    total = 0
    for a in plan.assigns:
        if a.copy_of is None:
            correction = limit_terms(a, limits)[1]
            total += len(correction[2]) if correction else 0
    return total


def residue_products(plan: Plan) -> int:
    """Two per rounding-error feedback: the residue added to the sum, and the new residue acc - t 2^s."""
    return 2 * sum(1 for a in plan.assigns if a.residue)


def executed_products(plan: Plan) -> int:
    """The products of the common path (module doc)."""
    return products(plan) - limit_products(plan) + residue_products(plan)


def rounded_assignments(plan: Plan) -> int:
    return sum(1 for a in plan.assigns if a.copy_of is None)


def mac_bound(plan: Plan) -> int:
    """Instructions of a step at the multiply-accumulate bound on the Cortex-M4 (module doc)."""
    acc = 64 if plan.arith.acc > 32 else 32
    return 2 * executed_products(plan) + ROUNDING_INSTRUCTIONS[acc] * rounded_assignments(plan)
