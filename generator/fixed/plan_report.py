"""Text report of a fixed-point plan (``ctrlgen plan``)."""

from __future__ import annotations

import math

from ctrlgen.fixed.plan import Plan
from ctrlgen.numbers import number_text


def format_plan(plan: Plan, simulated: dict[str, float] | None = None) -> str:
    sim = simulated or {}
    a = plan.arith
    p = plan.program
    u_lsb = plan.formats[plan.u_var].lsb
    out = [
        f"== {plan.controller}: {a.word}-bit words, int{a.acc} accumulator, int{a.coef} coefficients, "
        f"margin {plan.margin_bits} bit(s), h = {p.h:g} s",
        f"declared signals: |r| <= {plan.bounds.r_max:g}, |d| <= {plan.bounds.d_max:g}, |n| <= {plan.bounds.n_max:g}, "
        f"u in [{plan.bounds.u_min:g}, {plan.bounds.u_max:g}]; limits never engage: {'yes' if plan.linear_guarantee else 'NO'}",
        "",
        f"  {'variable':<12} {'format':<8} {'LSB':>9} {'guaranteed':>11} {'simulated':>11} {'headroom':>9}",
    ]
    for v, f in plan.formats.items():
        g, head = plan.guaranteed[v], plan.headroom_bits(v)
        out.append(f"  {v:<12} {f.q:<8} {f.lsb:>9.3g} {g:>11.5g} {number_text(sim.get(v), 5):>11} {head:>7.2f} b")
    out += ["", f"  {'target':<12} {'acc':>4} {'shift':>5}  {'term':<24} {'integer':>12} {'real value':>15} {'rel. error':>10}"]
    for pa in plan.assigns:
        first = True
        for t in pa.terms:
            lead = f"  {pa.target:<12} Q.{pa.acc_frac:<2} {pa.shift:>5}" if first else " " * 26
            out.append(f"{lead}  {t.var + ' * ' + t.source:<36.36} {t.coef:>12d} {t.real:>15.9g} {t.rel_error:>10.2g}")
            first = False
        for t in pa.dropped:
            out.append(" " * 26 + f"  {t.var + ' * ' + t.source:<36.36} {'dropped':>12} {t.ideal:>15.9g} {1.0:>10.2g}")
    worst = min(plan.assigns, key=plan.acc_headroom_bits)
    out += [
        "",
        f"accumulator headroom: at least {plan.acc_headroom_bits(worst):.2f} bits ({worst.target}), for any values of the words",
        f"error bound |fixed - float, same coefficients|: u {plan.error_bound['u']:.4g} ({plan.error_bound['u'] / u_lsb:.1f} LSB of u), "
        + ", ".join(f"{y} {v:.4g}" for y, v in plan.error_bound.items() if y != "u"),
        _sources_line(plan),
        f"coefficient quantization |float quantized - float ideal|: u {plan.coefficient_error_bound['u']:.4g}, "
        + ", ".join(f"{y} {v:.4g}" for y, v in plan.coefficient_error_bound.items() if y != "u"),
        "closed-loop poles (ideal -> quantized):",
    ]
    # (a residue state adds a pole at z = 0, log(0) = -inf: not a pole of the controller's dynamics)
    finite = [x for x in plan.quantized_poles if math.isfinite(x.real)]
    for pi, pq in zip(plan.ideal_poles, finite):
        if pi.imag >= -1e-12:
            out.append(f"    {pi.real:>10.5f}{pi.imag:+.5f}i -> {pq.real:>10.5f}{pq.imag:+.5f}i")
    out += _realization_lines(plan)
    for n in plan.notes:
        out.append(f"note: {n}")
    return "\n".join(out) + "\n"


def _source_name(source: str) -> str:
    return f"input {source[2:]}" if source.startswith("q_") else source[2:]


def _share(x: float) -> str:
    return f"{x:.0%}" if x >= 0.005 else "<1%"


def sources_text(plan: Plan, shown: int = 5) -> str:
    """The rounding bound on the tracked output by source, largest first (each assignment's
    rounding by its target, each input's quantization as "input <name>"): where more bits pay."""
    total = plan.error_bound[plan.tracked]
    parts = [f"{_source_name(s)} {_share(v / total)}" for s, v in plan.bound_sources[:shown]]
    rest = sum(v for _, v in plan.bound_sources[shown:])
    return ", ".join(parts + ([f"{len(plan.bound_sources) - shown} others {_share(rest / total)}"] if rest > 0 else []))


def _sources_line(plan: Plan) -> str:
    return f"  of which, on {plan.tracked} (rounding of each assignment, quantization of each input): {sources_text(plan)}"


def _realization_lines(plan: Plan) -> list[str]:
    """The candidates side by side, the chosen one, the offset proof and the authority sizing."""
    picked = f" ({plan.selection.text()})" if plan.selection and not plan.selection.fallback else ""
    y = plan.spec.plant.tracked_name[:10]
    out = ["", f"realization: {plan.realization}{picked}"]
    out += list(plan.facts())
    out += [
        "candidates (bounds against the ideal design; cost: M4 instructions per step at the multiply-accumulate bound):",
        f"  {'realization':<20} {'offset-free':>11} {'bound u':>10} {'bound ' + y:>10} {'coef ' + y:>10} {'multiplies':>10} {'cost':>6} {'state words':>11}",
    ]
    for c in plan.candidates:
        mark = "*" if c["realization"] == plan.realization else " "
        if "error" in c:
            out.append(f" {mark}{c['realization']:<20} {c['error']}")
            continue
        out.append(
            f" {mark}{c['realization']:<20} {'-' if c['offset_free'] is None else 'yes' if c['offset_free'] else 'NO':>11} {c['bound_u']:>10.3g} {c['bound_tracked']:>10.3g} "
            f"{c['coefficient_bound_tracked']:>10.3g} {c['multiplies']:>10d} {c['cost']:>6d} {c['state_words']:>11d}"
        )
    if plan.word not in (16, 32):
        out.append(f"({plan.word}-bit words: an analysis result; the generated C is int16 or int32)")
    return out


def format_evidence(plan: Plan, evidence: list[dict]) -> str:
    """Observed |bit-true - float| beside the proven bounds, per scenario."""
    eb = plan.error_bound
    tot = {z: eb[z] + plan.coefficient_error_bound[z] for z in eb}
    out = [
        "evidence, bit-true in closed loop with the exact plant (observed at every sample; bound/observed):",
        f"  {'scenario':<13} {'steps':>6} {'|du| vs same coef':>22} {'|dy2| vs same coef':>22} {'|du| vs ideal':>20} {'saturations':>11} {'peak u':>8}",
    ]
    for e in evidence:
        q, i = e["fixed_vs_quantized"], e["fixed_vs_ideal"]

        def cell(obs: float, bound: float) -> str:
            ratio = bound / obs if obs > 0 else float("inf")
            return f"{obs:.3g} ({ratio:.1f}x)"

        out.append(
            f"  {e['scenario']:<13} {e['steps']:>6} {cell(q['u'], eb['u']):>22} {cell(q[plan.tracked], eb[plan.tracked]):>22} "
            f"{cell(i['u'], tot['u']):>20} {sum(e['saturations'].values()):>11} {e['peak_u']:>8.4g}"
        )
    return "\n".join(out) + "\n"
