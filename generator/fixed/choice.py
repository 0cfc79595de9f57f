"""The choice among a controller's planned realizations: each candidate's row for the side-by-side
table, and the rule that picks the one to ship (the cheapest that meets the accuracy asked, else
the most accurate)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ctrlgen.fixed.cost import mac_bound

if TYPE_CHECKING:  # (the plan records its selection)
    from ctrlgen.fixed.plan import Plan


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
        "bound_y2": bound_tracked(plan),
        "rounding_bound_y2": eb[y],
        "coefficient_bound_y2": cb[y],
        "coefficient_bound_u": cb["u"],
        "multiplies": plan.multiplies,
        "cost": mac_bound(plan),
        "state_words": plan.state_words,
        "feedback": [a.target for a in plan.assigns if a.residue],
    }


def _most_accurate(row: dict[str, Any]) -> tuple:
    """Offset-free first, then the smaller bound on y2 (against the ideal design), then on u,
    then fewer multiplies."""
    return (not row["offset_free"], row["bound_y2"], row["bound_u"], row["multiplies"])


def _cheapest(row: dict[str, Any]) -> tuple:
    """The smaller cost (instructions at the multiply-accumulate bound), then fewer state
    words, then the smaller bound on y2."""
    return (row["cost"], row["state_words"], row["bound_y2"])


@dataclass(frozen=True)
class Selection:
    """The rule that picked a realization: ``rule`` is "forced", "only", "cheapest" (the
    cheapest offset-free candidate whose bound on the tracked output meets ``max_error_y``)
    or "most accurate" (``max_error_y`` 0, or no such candidate: ``fallback``)."""

    rule: str
    max_error_y: float
    tracked: str = "y2"
    bound: float = 0.0
    """The chosen candidate's bound on the tracked output against the ideal design."""
    fallback: bool = False

    def text(self) -> str:
        req = f"fixed.max_error_y = {self.max_error_y:.3g}"
        y = self.tracked
        if self.rule == "forced":
            return "forced"
        if self.rule == "only":
            return "the only realization of this controller"
        if self.rule == "cheapest":
            return f"the cheapest offset-free candidate whose bound on {y} ({self.bound:.3g}) meets {req}"
        if self.fallback:
            return (
                f"realization choice: no offset-free candidate's bound on {y} meets {req}; "
                f"the most accurate is used (bound on {y} {self.bound:.3g})"
            )
        return f"the most accurate candidate ({req})"

    def to_json(self) -> dict[str, Any]:
        return {
            "rule": self.rule,
            "max_error_y": self.max_error_y,
            "bound": self.bound,
            "fallback": self.fallback,
            "text": self.text(),
        }


def select(
    rows: list[dict[str, Any]], max_error_y: float, forced: bool = False, tracked: str = "y2"
) -> tuple[dict[str, Any], Selection]:
    """The candidate row to ship and the rule that picked it. With ``max_error_y`` > 0, the
    cheapest (:func:`_cheapest`) candidate that is not proven to have an offset and whose
    bound on the tracked output is at most ``max_error_y``: accuracy the application does
    not ask for is not paid for in instructions. Otherwise the most accurate
    (:func:`_most_accurate`)."""
    if forced or len(rows) == 1:
        return rows[0], Selection("forced" if forced else "only", max_error_y, tracked, rows[0]["bound_y2"])
    meeting = [r for r in rows if r["offset_free"] is not False and r["bound_y2"] <= max_error_y]
    if max_error_y > 0 and meeting:
        best = min(meeting, key=_cheapest)
        return best, Selection("cheapest", max_error_y, tracked, best["bound_y2"])
    best = min(rows, key=_most_accurate)
    return best, Selection("most accurate", max_error_y, tracked, best["bound_y2"], fallback=max_error_y > 0)
