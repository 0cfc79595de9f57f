"""A fixed-point plan as plain values (``ctrlgen plan --json``, the plan.json beside the C)."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from ctrlgen.fixed.plan import Plan


def _variable_json(plan: Plan, v: str, kind: str, simulated: float | None) -> dict[str, Any]:
    """A variable's format and its ranges: proven, ideal loop, simulated, limited regime."""
    f = plan.formats[v]
    return {
        "name": v,
        "kind": kind,
        "word": f.word,
        "frac_bits": f.frac,
        "q": f.q,
        "lsb": f.lsb,
        "max_real": f.max_real,
        "guaranteed_max": plan.guaranteed[v],
        "ideal_max": plan.ideal_range[v],
        "simulated_max": simulated,
        "limited_regime_max": plan.limited_regime.get(v),
        "headroom_bits": plan.headroom_bits(v) if plan.guaranteed[v] > 0 else None,
    } | ({"counts_per_unit": f.scale, "zero": f.zero} if f.raw else {})


def _assign_json(plan: Plan, a) -> dict[str, Any]:
    """An assignment: its accumulator, shift and limit, and every coefficient (kept or dropped)."""
    terms = [
        {
            "var": t.var,
            "coef": t.coef,
            "coef_frac_bits": t.frac,
            "real": t.real,
            "ideal": t.ideal,
            "rel_error": t.rel_error,
            "source": t.source,
        }
        for t in a.terms
    ]
    return {
        "target": a.target,
        "acc_frac_bits": a.acc_frac,
        "shift": a.shift,
        "exact": a.exact,
        "clamp": list(a.clamp) if a.clamp else None,
        "acc_bound": a.acc_bound,
        "acc_headroom_bits": plan.acc_headroom_bits(a),
        "comment": a.comment,
        "terms": terms,
        "dropped": [{"var": t.var, "ideal": t.ideal, "source": t.source} for t in a.dropped],
    } | ({"offset": a.offset} if a.offset else {})


def _bounds_json(plan: Plan) -> dict[str, Any]:
    """The proven error bounds: rounding (u in LSBs too) and coefficients, per output."""
    return {
        "error_bound_u": plan.error_bound["u"],
        **{f"error_bound_{y}": e for y, e in plan.error_bound.items() if y != "u"},
        "error_bound_u_lsb": plan.error_bound["u"] / plan.formats[plan.u_var].lsb,
        "coefficient_error_bound_u": plan.coefficient_error_bound["u"],
        **{f"coefficient_error_bound_{y}": e for y, e in plan.coefficient_error_bound.items() if y != "u"},
        "tracked": plan.tracked,
        f"error_bound_{plan.tracked}_by_source": dict(plan.bound_sources),
    }


def plan_to_json(plan: Plan, simulated: dict[str, float] | None = None) -> dict[str, Any]:
    """The plan as plain values; ``simulated`` adds simulated peaks per variable."""
    from ctrlgen.design.poles import as_pairs

    sim = simulated or {}
    kinds = {v: "input" for v in plan.program.inputs} | {v: "state" for v in plan.program.states}
    return (
        {
            "controller": plan.controller,
            "word": plan.word,
            "acc_bits": plan.arith.acc,
            "coef_bits": plan.arith.coef,
            "margin_bits": plan.margin_bits,
            "h": plan.program.h,
            "linear_guarantee": plan.linear_guarantee,
            "bounds": asdict(plan.bounds),
            "variables": [_variable_json(plan, v, kinds.get(v, "temp"), sim.get(v)) for v in plan.formats],
            "assigns": [_assign_json(plan, a) for a in plan.assigns],
        }
        | _bounds_json(plan)
        | {
            "ideal_poles": as_pairs(plan.ideal_poles),
            "quantized_poles": as_pairs(plan.quantized_poles),
            "notes": list(plan.notes),
            "realization": plan.realization,
            "offset_free": plan.offset.offset_free if plan.offset else None,
            "offset_proof": plan.offset.text() if plan.offset else None,
            "dc_gain_r_tracked": plan.offset.dc_gain_r if plan.offset else None,
            "dc_gain_d_tracked": plan.offset.dc_gain_d if plan.offset else None,
            "feedback": [a.target for a in plan.assigns if a.residue],
            "double_words": list(plan.double_words),
            "fine_parts": [list(x) for x in plan.program.fine],
            "authority": {v: {"range": r, "bits_cost": b} for v, (r, b) in plan.authority.items()},
            "candidates": list(plan.candidates),
            "selection": plan.selection.to_json() if plan.selection else None,
        }
    )
