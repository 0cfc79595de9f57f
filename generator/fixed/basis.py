"""The state basis a state-space controller is planned in.

A controller's realization fixes the arithmetic: x_next := A x + B w with every coefficient
rounded. A diagonal scaling of the states changes nothing that matters (each variable has its own
binary point), but a basis in which the coefficients of A are a polynomial's (a companion form)
puts the poles inside sums that cancel: their roundings move the poles by far more than
themselves, and a quantized loop can be unstable where the same controller in another basis is
not. The real Schur basis (x = Q x', Q orthogonal) makes A quasi upper triangular, each pole on
its diagonal. The plan takes it where the given basis fails or misses the accuracy asked and it
is the more accurate, with a note; the given basis's error where both fail.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ctrlgen.errors import PlanError
from ctrlgen.fixed.choice import bound_tracked
from ctrlgen.fixed.planned import Plan
from ctrlgen.realization.spec import Realized
from ctrlgen.realization.statespace import schur_basis, statespace_program

SCHUR_NOTE = "state basis: the real Schur form of A (x = Q x', Q orthogonal; in the given basis {})"


def _in_schur_basis(realized: Realized, realization: str | None) -> Realized | None:
    """A state-space controller realized in the real Schur basis of its A
    (:func:`ctrlgen.realization.statespace.schur_basis`); None for other controllers, for a
    forced realization other than direct or delta, with [io], or already in that basis."""
    spec = realized.spec
    if spec.kind != "statespace" or realization not in (None, "direct", "delta"):
        return None
    given = realized.programs["direct"]
    if given.raw:
        return None  # [io]'s converters at its boundary
    c = schur_basis(spec.reference.c)
    if np.array_equal(c.A, spec.reference.c.A):
        return None  # already in that basis
    progs = {n: statespace_program(given.controller, c, spec.limits, delta=n == "delta") for n in realized.programs}
    return replace(realized, programs=progs)


def in_best_basis(
    plan_in: Callable[[Realized], Plan], realized: Realized, realization: str | None, max_error_y: float | None
) -> Plan:
    """``plan_in(realized)``, or the plan in the Schur basis (:func:`_in_schur_basis`) where
    the given one fails or its bound on the tracked output misses ``max_error_y`` (default: the
    spec's) and the Schur basis's is smaller."""
    other = _in_schur_basis(realized, realization)
    try:
        plan = plan_in(realized)
    except PlanError as exc:
        if other is None:
            raise
        try:
            alt = plan_in(other)
        except PlanError:
            raise exc from None
        return replace(alt, notes=alt.notes + (SCHUR_NOTE.format(f"the plan failed: {exc}"),))
    asked = realized.spec.max_error_y if max_error_y is None else max_error_y
    if other is None or bound_tracked(plan) <= asked:
        return plan
    try:
        alt = plan_in(other)
    except PlanError:
        return plan
    if bound_tracked(alt) >= bound_tracked(plan):
        return plan
    why = f"the bound on {plan.tracked} is {bound_tracked(plan):.3g}, here {bound_tracked(alt):.3g}"
    return replace(alt, notes=alt.notes + (SCHUR_NOTE.format(why),))
