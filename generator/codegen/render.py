"""Rendering: plan -> C source text through the Jinja2 templates in ``templates/``.

The context built here holds only names, the plan's integers and preformatted text (floats by
``repr``, so they round-trip); the templates loop over it and compute nothing. The same
context renders the header, the source and the cffi cdef, so they cannot disagree.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np
from ctrlgen.codegen.templates import environment as _environment
from ctrlgen.config import Config
from ctrlgen.design.designs import Design
from ctrlgen.design.poles import format_poles, sort_poles
from ctrlgen.fixed.bumpless import U0, init_plan
from ctrlgen.fixed.plan import Plan
from ctrlgen.kinds import kind_of

HELPER_HEADER = "ctrlgen_fixed.h"

# Units of the signals of the in/out structs: positions in m, and the thesis's plant input
# u = F / sqrt(k) (F in N, k in N/m; see the errata on B), so sqrt(N m).
SIGNAL_UNITS = {"r": "m", "y": "m", "y1": "m", "y2": "m", "u": "sqrt(N m)", "u_start": "sqrt(N m)", "du": "sqrt(N m)"}
HELD_U = ("u", "u_start")  # outputs that are values of u, limited to [u_min, u_max]


def ctrlgen_version() -> str:
    try:
        return version("ctrlgen")
    except PackageNotFoundError:  # running from a source tree
        return "0.1.0"


def prefix_for(controller: str, word: int, cfg: Config | None = None) -> str:
    """Symbol prefix of a controller: the config's ``[prefix]`` base (default the controller's
    name) and the word length, with ``_`` between when the base ends in a digit: pi32, pid16,
    zoh_lqg32, pfoh_lqg16; roll_pi32; loop2_16."""
    base = cfg.prefix.base(controller) if cfg is not None else controller
    return f"{base}{'_' if base[-1].isdigit() else ''}{word}"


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


def _plant_lines(d: Design) -> list[str]:
    p = d.plant
    if p.model == "statespace":
        load = "B (the control input)" if p.Bd is None else "Bd"
        return [
            f"plant: state space, {p.n} state(s), {p.p} output(s), y{p.tracked + 1} follows r; load disturbance on {load}",
            f"       open-loop poles: {format_poles(sort_poles(np.linalg.eigvals(p.A)))}",
        ]
    return [
        f"plant: ECP 210, k = {_g(d.config.plant.k)} N/m, m1 = {_g(d.config.plant.m1)} kg, m2 = {_g(d.config.plant.m2)} kg, "
        f"c1 = {_g(d.config.plant.c1)}, c2 = {_g(d.config.plant.c2)} N s/m",
        f"       Kp = {_g(p.Kp)}, a = {_g(p.a)}, omega_p = {_g(p.omega_p)} rad/s, zeta_p = {_g(p.zeta_p)}",
    ]


def _design_lines(d: Design, controller: str) -> list[str]:
    return _plant_lines(d) + kind_of(d, controller).lines(d, d.entry(controller), _g, format_poles)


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
    prefix = prefix_for(plan.controller, plan.word, d.config)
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

    limits = limited_copies(plan)
    assigns = []
    for pa in plan.assigns:
        tf = plan.formats[pa.target]
        always, limit = limit_terms(pa, limits)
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
    u_clamp = plan.assign(plan.u_var).clamp or (a.word_min, a.word_max)
    return {
        "version": ctrlgen_version(),
        "prefix": prefix,
        "PREFIX": prefix.upper(),
        "helper": HELPER_HEADER,
        "controller": plan.controller,
        "title": kind_of(d, plan.controller).title,
        "ramp": kind_of(d, plan.controller).ramp,
        "n_plant": d.plant.n,
        "p_plant": d.plant.p,
        "tracked": d.plant.tracked,
        "errors_y": [{"name": f"y{i + 1}", "bound": _g(plan.error_bound[f"y{i + 1}"], 4)} for i in range(d.plant.p)],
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
        "error_y1": _g(plan.error_bound.get("y1", math.nan), 4),
        "error_y2": _g(plan.error_bound.get("y2", math.nan), 4),
        "coef_u": _g(plan.coefficient_error_bound["u"], 4),
        "coef_y2": _g(plan.coefficient_error_bound[plan.tracked], 4),
        "tracked_y": plan.tracked,
        "acc_headroom": _g(plan.acc_headroom_bits(), 3),
        "quantized_poles": format_poles(plan.quantized_poles, d.config.sampling.h),
        "dac_updates": d.config.pfoh.dac_updates,
        "u_clamp": list(u_clamp),
        "interface": _interface(plan, u_clamp),
        "init_at": _init_at(plan),
        "u_q": u_f.q,
        "notes": list(plan.notes),
        "realization": plan.realization,
        "realization_lines": _realization_lines(plan),
    }


def _cint(v: int, w: int) -> str:
    """An integer of a w-bit word as a C constant: INT<w>_C takes only non-negative values in
    range (C99 7.18.4), so a negative one is negated, and the word's minimum is formed."""
    if v == -(1 << (w - 1)):
        return f"(-INT{w}_C({(1 << (w - 1)) - 1}) - 1)"
    return f"(-INT{w}_C({-v}))" if v < 0 else f"INT{w}_C({v})"


def _interface(plan: Plan, u_clamp: tuple[int, int]) -> dict[str, Any]:
    """The interface macros of the header: per input and output its fraction bits, integer
    range, scale and unit, and the format digest (32 bits of sha256 over the word and every
    signal's name, fraction bits and unit: what application constants depend on)."""
    prog, w = plan.program, plan.word
    wmax = (1 << (w - 1)) - 1
    signals = []
    for sig, var in [(v, v) for v in prog.inputs] + list(prog.outputs):
        f = plan.formats[var]
        if sig in HELD_U:
            lo, hi = u_clamp
        else:
            hi = min(wmax, math.ceil(plan.guaranteed[var] * 2**f.frac))
            lo = -hi
        signals.append(
            {
                "SIG": sig.upper(),
                "sig": sig,
                "frac": f.frac,
                "min": _cint(lo, w),
                "max": _cint(hi, w),
                "min_real": _g(f.to_real(lo)),
                "max_real": _g(f.to_real(hi)),
                "scale": repr(math.ldexp(1.0, f.frac)),
                "unit": SIGNAL_UNITS[sig],
            }
        )
    body = {"word": w, "signals": [[x["sig"], x["frac"], x["unit"]] for x in signals]}
    digest = hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:8]
    return {"signals": signals, "digest": f"0x{digest}UL", "wmax": wmax}


def _init_at(plan: Plan) -> dict[str, Any]:
    """The sums of products of <prefix>_init_at (ctrlgen.fixed.bumpless)."""
    w = plan.word
    rows = []
    for ia in init_plan(plan):
        terms = [
            {"coef": _cint(t.coef, w), "var": t.var, "comment": f"{_r(t.real)} (ideal {_ideal(t.ideal)})"}
            for t in ia.terms
        ]
        rows.append(
            {
                "target": ia.target,
                "q": plan.formats[ia.target].q,
                "terms": terms,
                "shift": ia.shift,
                "round": ia.round_const,
                "acc_bits": _g(math.log2(ia.acc_bound), 4),
            }
        )
    listed = {r["target"] for r in rows}
    used = {t["var"] for r in rows for t in r["terms"]}
    unused = [v for v in [*plan.program.inputs, U0] if v not in used]
    return {"rows": rows, "zero": [s for s in plan.program.states if s not in listed], "u0": U0, "unused": unused}


def limited_copies(plan: Plan) -> dict[str, str]:
    """Limited variable -> the variable it limits, for the limits applied as exact copies
    (u = clamp(v)): there u == v unless the limit is active."""
    return {a.target: a.copy_of for a in plan.assigns if a.clamp is not None and a.copy_of is not None}


def limit_terms(pa, limits: dict[str, str]):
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
    return [f"{x[0].upper()}{x[1:]}." for x in plan.facts()]


def render(d: Design, plan: Plan) -> Rendered:
    """Header, source and cdef of one controller."""
    env = _environment()
    ctx = context(d, plan)
    p = ctx["prefix"]
    t = kind_of(d, plan.controller).template
    files = {
        f"{p}.h": env.get_template(f"{t}.h.j2").render(ctx),
        f"{p}.c": env.get_template(f"{t}.c.j2").render(ctx),
    }
    return Rendered(prefix=p, files=files, cdef=env.get_template("cdef.h.j2").render(ctx), context=ctx)


def render_template(name: str, **ctx: Any) -> str:
    """Any template of templates/ (e.g. the test programs of ctrlgen.sil.target)."""
    return _environment().get_template(name).render(**ctx)


def render_helper() -> str:
    return _environment().get_template(f"{HELPER_HEADER}.j2").render(version=ctrlgen_version())


BUILD_FILES = ("CMakeLists.txt", "ctrlgen.mk")


def render_build_files(folder: str, prefixes: list[str]) -> dict[str, str]:
    """The CMake target and the Makefile fragment of one word folder (name -> text)."""
    env = _environment()
    ctx = {
        "version": ctrlgen_version(),
        "folder": folder,
        "target": f"ctrlgen_{folder}",
        "VAR": f"CTRLGEN_{folder.upper()}",
        "sources": [f"{p}.c" for p in prefixes],
        "stems": prefixes,
        "helper": HELPER_HEADER,
    }
    return {name: env.get_template(f"build/{name}.j2").render(ctx) for name in BUILD_FILES}


def render_harness(rendered: Rendered) -> tuple[str, str]:
    """The SIL harness (test code, never part of generated/) for a rendered controller, from
    the same context: (source, cdef)."""
    env, ctx = _environment(), rendered.context
    return env.get_template("sil_harness.c.j2").render(ctx), env.get_template("sil_harness.cdef.j2").render(ctx)
