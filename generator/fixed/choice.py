"""The choice among a controller's planned realizations: each candidate's row for the side-by-side
table, and the rule that picks the one to ship (the cheapest that meets the accuracy asked, else
the most accurate)."""

from __future__ import annotations

from typing import Any

from ctrlgen.fixed.cost import mac_bound
from ctrlgen.fixed.planned import Plan, Selection


def bound_tracked(plan: Plan) -> float:
    """The bound on the tracked output against the ideal design: rounding + coefficients."""
    return plan.error_bound[plan.tracked] + plan.coefficient_error_bound[plan.tracked]


def candidate_row(plan: Plan) -> dict[str, Any]:
    """One realization's figures for the side-by-side table of ``ctrlgen plan`` (``y2``: the
    tracked output, y2 of the two-mass plant)."""
    eb, cb, y = plan.error_bound, plan.coefficient_error_bound, plan.tracked
    return {
        "realization": plan.realization,
        "offset_free": None if plan.offset is None else bool(plan.offset.offset_free),
        "bound_u": eb["u"] + cb["u"],
        "bound_tracked": bound_tracked(plan),
        "rounding_bound_tracked": eb[y],
        "coefficient_bound_tracked": cb[y],
        "coefficient_bound_u": cb["u"],
        "multiplies": plan.multiplies,
        "cost": mac_bound(plan),
        "state_words": plan.state_words,
        "feedback": [a.target for a in plan.assigns if a.residue],
    }


def _most_accurate(row: dict[str, Any]) -> tuple:
    """Offset-free first, then the smaller bound on y2 (against the ideal design), then on u,
    then fewer multiplies."""
    return (not row["offset_free"], row["bound_tracked"], row["bound_u"], row["multiplies"])


def _cheapest(row: dict[str, Any]) -> tuple:
    """The smaller cost (instructions at the multiply-accumulate bound), then fewer state
    words, then the smaller bound on y2."""
    return (row["cost"], row["state_words"], row["bound_tracked"])


def select(
    rows: list[dict[str, Any]], max_error_y: float, forced: bool = False, tracked: str = "y2"
) -> tuple[dict[str, Any], Selection]:
    """The candidate row to ship and the rule that picked it. With ``max_error_y`` > 0, the
    cheapest (:func:`_cheapest`) candidate that is not proven to have an offset and whose
    bound on the tracked output is at most ``max_error_y``: accuracy the application does
    not ask for is not paid for in instructions. Otherwise the most accurate
    (:func:`_most_accurate`)."""
    if forced or len(rows) == 1:
        return rows[0], Selection("forced" if forced else "only", max_error_y, tracked, rows[0]["bound_tracked"])
    meeting = [r for r in rows if r["offset_free"] is not False and r["bound_tracked"] <= max_error_y]
    if max_error_y > 0 and meeting:
        best = min(meeting, key=_cheapest)
        return best, Selection("cheapest", max_error_y, tracked, best["bound_tracked"])
    best = min(rows, key=_most_accurate)
    return best, Selection("most accurate", max_error_y, tracked, best["bound_tracked"], fallback=max_error_y > 0)
