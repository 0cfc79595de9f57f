"""Rendering: plan -> C source text through the Jinja2 templates in ``templates/``.

The context built here holds only names, the plan's integers and preformatted text (floats by
``repr``, so they round-trip); the templates loop over it and compute nothing. The same
context renders the header, the source and the cffi cdef, so they cannot disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import jinja2

from .design import Design
from .plan import Plan

TEMPLATES = Path(__file__).resolve().parent.parent / "templates"
HELPER_HEADER = "ctrlgen_fixed.h"

KIND_TITLES = {
    "pi": "PI controller (thesis 3.1) with setpoint weighting and tracking anti-windup",
    "pid": "PID controller (thesis 3.2) with setpoint weights, filtered derivative and tracking anti-windup",
    "zoh_lqg": "ZOH state feedback (thesis 4.3): LQ gain, Kalman predictor with disturbance estimate, feedforward",
    "pfoh_lqg": "PFOH state feedback (thesis 4.4): estimator from Phi_E and Gamma_E, first-order-hold output",
}


def ctrlgen_version() -> str:
    try:
        return version("ctrlgen")
    except PackageNotFoundError:  # running from a source tree
        return "0.1.0"


def prefix_for(controller: str, word: int) -> str:
    """Symbol prefix of a controller: pi32, pid16, zoh_lqg32, pfoh_lqg16."""
    return f"{controller}{word}"


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def _r(x: float) -> str:
    """A float as text: repr (round-trip exact), 'inf' for infinity."""
    return "inf" if math.isinf(x) else repr(float(x))


def _ideal(x: float) -> str:
    """A design value as text: 10 significant digits, so that the last-ulp differences between
    numpy/scipy builds do not change the generated C (the integers are what is exact)."""
    return _g(x, 10)


def _g(x: float, digits: int = 6) -> str:
    return "inf" if math.isinf(x) else f"{x:.{digits}g}"


def _residue(pa, word: int, operand, prog) -> dict | None:
    """The residue store of an assignment with rounding-error feedback. ctrlgen_res_i<w> covers
    an unlimited target and a shift of 1..word-1 (what the plan gives it)."""
    if not pa.residue:
        return None
    if pa.clamp is not None or not 1 <= pa.shift <= word - 1:
        raise ValueError(f"{pa.target}: rounding-error feedback needs an unlimited target and a shift of 1..{word - 1}")
    return {"operand": operand(pa.residue), "next": prog.next_of(pa.residue)}


def _poles(poles, h: float | None = None) -> str:
    """Poles (log(z)/h) as text. With ``h``, poles with |z| < 1e-6 are counted rather than
    printed: log of a near-zero eigenvalue is rounding noise (it differs between BLAS builds)."""
    fast = [p for p in poles if h is not None and p.real * h < math.log(1e-6)]
    shown = [p for p in poles if p not in fast and p.imag >= -1e-9]
    text = [f"{p.real:.4f}{p.imag:+.4f}i" if abs(p.imag) > 1e-9 else f"{p.real:.4f}" for p in shown]
    if fast:
        text.append(f"{len(fast)} at |z| < 1e-6")
    return ", ".join(text)


def _design_lines(d: Design, controller: str) -> list[str]:
    p = d.plant
    lines = [
        f"plant: ECP 210, k = {_g(d.config.plant.k)} N/m, m1 = {_g(d.config.plant.m1)} kg, m2 = {_g(d.config.plant.m2)} kg, "
        f"c1 = {_g(d.config.plant.c1)}, c2 = {_g(d.config.plant.c2)} N s/m",
        f"       Kp = {_g(p.Kp)}, a = {_g(p.a)}, omega_p = {_g(p.omega_p)} rad/s, zeta_p = {_g(p.zeta_p)}",
    ]
    if controller == "pi":
        pi = d.pi
        lines += [
            f"design: zeta = {_g(pi.zeta)}, alpha = {_g(pi.alpha)}, Kc = {_g(pi.Kc)}, Ti = {_g(pi.Ti)} s, beta = {_g(pi.beta)}",
            f"        Tt = {_g(pi.Tt)} s (anti-windup), h = {_g(pi.h)} s, Smax = {_g(pi.Smax, 4)}",
            f"continuous closed-loop poles: {_poles(pi.closed_loop_poles)}",
        ]
    elif controller == "pid":
        q = d.pid
        lines += [
            f"design: Kc = {_g(q.Kc)}, Td = {_g(q.Td)} s, Ti = {_g(q.Ti)} s (cancels s = -a), N = {_g(q.N)}, "
            f"beta = {_g(q.beta)}, gamma = {_g(q.gamma)}",
            f"        Tt = {_g(q.Tt)} s (anti-windup), h = {_g(q.h)} s, Kc_max = {_g(q.Kc_max, 4)}, Smax = {_g(q.Smax, 4)}",
            f"continuous closed-loop poles: {_poles(q.closed_loop_poles)}",
        ]
    elif controller == "zoh_lqg":
        z, c = d.zoh_lqg, d.config.lqg
        lines += [
            f"design: Q2c = {_g(c.Q2c)}, Q1c diag = [{', '.join(_g(c.Q1c[i][i]) for i in range(4))}], "
            f"sigma_v = {_g(c.sigma_v)}, sigma_e = {_g(c.sigma_e)}, alpha = {_g(c.alpha)}, beta = {_g(c.beta)}, h = {_g(z.h)} s",
            f"        L = [{', '.join(_g(x) for x in z.L[0])}]",
            f"controller poles: {_poles(z.controller_poles)}",
            f"observer poles:   {_poles(z.observer_poles)}",
        ]
    else:
        q, c = d.pfoh_lqg, d.config.lqg
        lines += [
            f"design: as the ZOH design (Q2c = {_g(c.Q2c)}, sigma_v = {_g(c.sigma_v)}, sigma_e = {_g(c.sigma_e)}, "
            f"alpha = {_g(c.alpha)}, beta = {_g(c.beta)}), h = {_g(q.h)} s, estimator model: {q.estimator_model}",
            f"        L = [{', '.join(_g(x) for x in q.L[0])}], l_u = {_g(q.l_u)}, s = {_g(q.s)}",
            f"controller poles: {_poles(q.controller_poles)}",
            f"observer poles:   {_poles(q.observer_poles)}",
            f"estimator error:  {_poles(q.estimator_error_poles)}",
        ]
    return lines


@dataclass(frozen=True)
class Rendered:
    """The files of one controller (name -> text), its cdef, and the context they came from."""

    prefix: str
    files: dict[str, str]
    cdef: str
    context: dict[str, Any] = field(default_factory=dict, compare=False)


def context(d: Design, plan: Plan) -> dict[str, Any]:
    """Everything the templates print for ``plan``."""
    prog = plan.program
    a = plan.arith
    prefix = prefix_for(plan.controller, plan.word)
    w, acc = a.word, a.acc
    kinds = {v: "input" for v in prog.inputs} | {v: "state" for v in prog.states}

    def operand(v: str) -> str:
        k = kinds.get(v, "temp")
        return f"in->{v}" if k == "input" else f"st->{v}" if k == "state" else v

    def fmt(v: str) -> dict[str, Any]:
        f = plan.formats[v]
        return {
            "name": v,
            "q": f.q,
            "frac": f.frac,
            "lsb": _r(f.lsb),
            "max_real": _g(f.max_real),
            "guaranteed": _g(plan.guaranteed[v]),
            "desc": prog.describe.get(v.removesuffix("_next"), ""),
        }

    def term(t) -> dict[str, Any]:
        return {
            "coef": t.coef,
            "operand": operand(t.var),
            "comment": f"{t.source} = {_r(t.real)} (2^-{t.frac}; ideal {_ideal(t.ideal)})"
            if t.frac >= 0
            else f"{t.source} = {_r(t.real)} (2^{-t.frac}; ideal {_ideal(t.ideal)})",
        }

    limits = _limited_copies(plan)
    assigns = []
    for pa in plan.assigns:
        tf = plan.formats[pa.target]
        always, limit = _limit_terms(pa, limits)
        assigns.append(
            {
                "target": pa.target,
                "q": tf.q,
                "comment": pa.comment,
                "terms": [term(t) for t in always],
                "limit": {
                    "applied": operand(limit[0]),
                    "unlimited": operand(limit[1]),
                    "terms": [term(t) for t in limit[2]],
                }
                if limit
                else None,
                "dropped": [f"{t.source} = {_ideal(t.ideal)} * {t.var} (rounds to 0)" for t in pa.dropped],
                "shift": pa.shift,
                "round": pa.round_const,
                "acc_frac": pa.acc_frac,
                "clamp": list(pa.clamp) if pa.clamp else None,
                "clamp_comment": f"[{_r(plan.bounds['u_min'])}, {_r(plan.bounds['u_max'])}] in {tf.q}" if pa.clamp else "",
                "acc_bits": _g(math.log2(pa.acc_bound), 4),
                "copy_from": operand(pa.copy_of) if pa.copy_of and not pa.residue else None,
                "residue": _residue(pa, a.word, operand, prog),
            }
        )
    outputs = [fmt(var) | {"field": f, "var": var, "operand": operand(var)} for f, var in prog.outputs]
    u_f = plan.formats[plan.u_var]
    return {
        "version": ctrlgen_version(),
        "prefix": prefix,
        "PREFIX": prefix.upper(),
        "helper": HELPER_HEADER,
        "controller": plan.controller,
        "title": KIND_TITLES[plan.controller],
        "word": w,
        "acc": acc,
        "ctype": a.ctype,
        "acctype": a.acctype,
        "coeftype": a.coeftype,
        "CINT": f"INT{w}_C",
        "ACCINT": f"INT{acc}_C",
        "asr": f"ctrlgen_asr_i{acc}",
        "sat": f"ctrlgen_sat_i{w}",
        "res": f"ctrlgen_res_i{w}",
        "clampf": f"ctrlgen_clamp_i{w}",
        "mul": "CTRLGEN_MUL_I32" if acc == 64 else "",
        "h": _r(prog.h),
        "design": _design_lines(d, plan.controller),
        "inputs": [fmt(v) for v in prog.inputs],
        "states": [fmt(v) for v in prog.states],
        "outputs": outputs,
        "assigns": assigns,
        "commits": [{"state": s, "next": prog.next_of(s)} for s in prog.states],
        "bounds": {k: _g(v) for k, v in plan.bounds.items()},
        "linear_guarantee": plan.linear_guarantee,
        "error_u": _g(plan.error_bound["u"], 4),
        "error_u_lsb": _g(plan.error_bound["u"] / u_f.lsb, 4),
        "error_y1": _g(plan.error_bound["y1"], 4),
        "error_y2": _g(plan.error_bound["y2"], 4),
        "coef_u": _g(plan.coefficient_error_bound["u"], 4),
        "coef_y2": _g(plan.coefficient_error_bound["y2"], 4),
        "acc_headroom": _g(min(math.log2(a.acc_max / x.acc_bound) for x in plan.assigns), 3),
        "quantized_poles": _poles(plan.quantized_poles, d.config.sampling.h),
        "dac_updates": d.config.pfoh.dac_updates,
        "u_clamp": list(plan.assign(plan.u_var).clamp or (a.word_min, a.word_max)),
        "u_q": u_f.q,
        "notes": list(plan.notes),
        "realization": plan.realization,
        "realization_lines": _realization_lines(plan),
    }


def _limited_copies(plan: Plan) -> dict[str, str]:
    """Limited variable -> the variable it limits, for the limits applied as exact copies
    (u = clamp(v)): there u == v unless the limit is active."""
    return {a.target: a.copy_of for a in plan.assigns if a.clamp is not None and a.copy_of is not None}


def _limit_terms(pa, limits: dict[str, str]):
    """The terms of ``pa`` split into those always computed and a limit correction
    c u - c v (u = clamp(v)), which is exactly 0 unless the limit is active, so the C adds it
    only then: (always, (u, v, (term c u, term -c v)) or None). The sum is exact in the
    accumulator whatever the order (its bound is the sum of the terms' magnitudes)."""
    by_var = {t.var: t for t in pa.terms}
    for u, v in limits.items():
        tu, tv = by_var.get(u), by_var.get(v)
        if tu is not None and tv is not None and tu.coef == -tv.coef and len(by_var) == len(pa.terms):
            return tuple(t for t in pa.terms if t is not tu and t is not tv), (u, v, (tu, tv))
    return pa.terms, None


def _realization_lines(plan: Plan) -> list[str]:
    lines = []
    if plan.offset is not None:
        lines.append(f"Rest point: {plan.offset.text()}.")
    fb = [a.target for a in plan.assigns if a.residue]
    if fb:
        lines.append(f"Rounding-error feedback (the residue of each rounding is added back next step) on: {', '.join(fb)}.")
    for v, (rng, bits) in plan.authority.items():
        if not v.endswith("_next"):
            lines.append(
                f"{v} covers any load the output limits can balance (|{v}| <= {_g(rng, 4)}; "
                f"{bits} bit(s) of precision beyond the declared signals' range)."
            )
    return lines


def render(d: Design, plan: Plan) -> Rendered:
    """Header, source and cdef of one controller."""
    env = _environment()
    ctx = context(d, plan)
    p = ctx["prefix"]
    files = {
        f"{p}.h": env.get_template(f"{plan.controller}.h.j2").render(ctx),
        f"{p}.c": env.get_template(f"{plan.controller}.c.j2").render(ctx),
    }
    return Rendered(prefix=p, files=files, cdef=env.get_template("cdef.h.j2").render(ctx), context=ctx)


def render_template(name: str, **ctx: Any) -> str:
    """Any template of templates/ (e.g. the test programs of sil.target)."""
    return _environment().get_template(name).render(**ctx)


def render_helper() -> str:
    return _environment().get_template(f"{HELPER_HEADER}.j2").render(version=ctrlgen_version())


def render_harness(rendered: Rendered) -> tuple[str, str]:
    """The SIL harness (test code, never part of generated/) for a rendered controller, from
    the same context: (source, cdef)."""
    env, ctx = _environment(), rendered.context
    return env.get_template("sil_harness.c.j2").render(ctx), env.get_template("sil_harness.cdef.j2").render(ctx)
