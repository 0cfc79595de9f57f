"""Rendering: plan -> C source text through the Jinja2 templates in ``templates/``.

The context built here holds only names, the plan's integers and preformatted text (floats by
``repr``, so they round-trip); the templates loop over it and compute nothing. The same
context renders the header, the source and the cffi cdef, so they cannot disagree.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from decimal import ROUND_CEILING, Decimal
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from ctrlgen.codegen.acsl import ACSL_HEADER, acsl_context, contracts, copy_lemmas
from ctrlgen.codegen.templates import environment as _templates
from ctrlgen.codegen.templates import static_text
from ctrlgen.config import Config
from ctrlgen.config_sections import c_prefix
from ctrlgen.design.poles import format_poles
from ctrlgen.fixed.bumpless import U0, init_plan
from ctrlgen.fixed.cost import limit_terms, limited_copies
from ctrlgen.fixed.plan import Plan
from ctrlgen.numbers import number_text

HELPER_HEADER = "ctrlgen_fixed.h"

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
    return c_prefix(cfg.prefix.base(controller) if cfg is not None else controller, word)


def _r(x: float) -> str:
    """A float as text: repr (round-trip exact), 'inf' for infinity."""
    return "inf" if math.isinf(x) else repr(float(x))


def _ideal(x: float, whole: float | None = None) -> str:
    """A design value as text: 10 significant digits (the design is a function of the config
    alone, :mod:`ctrlgen.exact`, and holds more). A fine part of a two-part coefficient is the
    difference of its ``whole`` coefficient and a coarse integer: it keeps the whole's 10
    digits, not 10 of its own."""
    digits = 10
    if whole is not None and x != 0.0 and whole != 0.0:
        digits = max(3, 10 - (math.floor(math.log10(abs(whole))) - math.floor(math.log10(abs(x)))))
    return number_text(x, min(digits, 10))


def _up(x: float, digits: int) -> str:
    """A bound as text: ``digits`` significant digits, rounded up (the text is still a bound)."""
    if not math.isfinite(x) or x == 0.0:
        return number_text(x, digits)
    step = Decimal(1).scaleb(math.floor(math.log10(abs(x))) - digits + 1)
    return number_text(float(Decimal(repr(float(x))).quantize(step, rounding=ROUND_CEILING)), digits)


def _residue(pa, word: int, operand, prog) -> dict | None:
    """The residue store of an assignment with rounding-error feedback. ctrlgen_res_i<w> covers
    an unlimited target and a shift of 1..word-1 (what the plan gives it)."""
    if not pa.residue:
        return None
    if pa.clamp is not None or pa.offset or not 1 <= pa.shift <= word - 1:
        raise ValueError(
            f"{pa.target}: rounding-error feedback needs an unlimited target without offset and a shift of 1..{word - 1}"
        )
    return {"operand": operand(pa.residue), "next": prog.next_of(pa.residue)}


@dataclass(frozen=True)
class Rendered:
    """The files of one controller (name -> text), its cdef, and the context they came from."""

    prefix: str
    files: dict[str, str]
    cdef: str
    context: dict[str, Any] = field(default_factory=dict, compare=False)


def _operand(plan: Plan) -> Callable[[str], str]:
    """The C expression a step reads a variable by: ``in->v``, ``st->v``, or a local (a temp,
    or an ADC count, clamped and shifted on entry)."""
    prog = plan.program
    kinds = {v: "input" for v in prog.inputs} | {v: "state" for v in prog.states}

    def operand(v: str) -> str:
        k = kinds.get(v, "temp")
        if k == "input" and v in prog.raw_words:
            return v
        return f"in->{v}" if k == "input" else f"st->{v}" if k == "state" else v

    return operand


def _fmt(plan: Plan, v: str) -> dict[str, Any]:
    """A variable's format and range, as the header's comments print them."""
    prog, f = plan.program, plan.formats[v]
    return {
        "name": v,
        "q": f.q,
        "frac": f.frac,
        "raw": _raw_text(f, v in prog.inputs),
        "lsb": _r(f.lsb),
        "max_real": number_text(f.max_real),
        "guaranteed": number_text(plan.guaranteed[v]),
        "desc": prog.describe.get(v) or prog.describe.get(v.removesuffix("_next"), ""),
    }


def _term(plan: Plan, operand: Callable[[str], str]) -> Callable[[Any], dict[str, Any]]:
    """A product of a sum: its integer, operand and comment. The fine part of a two-part
    coefficient prints its ideal with the digits of the whole (coarse + fine) coefficient."""
    coarse = {
        t.source.removesuffix(" (coarse part)"): t.ideal
        for pa in plan.assigns
        for t in pa.terms
        if t.source.endswith(" (coarse part)")
    }

    def term(t) -> dict[str, Any]:
        # [io]: the integer also carries the ratio of the converters' scales (counts per unit)
        ratio = f" x {number_text(t.scale, 10)}" if t.scale != 1.0 else ""
        base = t.source.removesuffix(" (fine part)")
        ideal = _ideal(t.ideal, coarse[base] + t.ideal if base != t.source and base in coarse else None)
        power = f"2^-{t.frac}" if t.frac >= 0 else f"2^{-t.frac}"
        return {
            "coef": t.coef,
            "operand": operand(t.var),
            "comment": f"{t.source} = {_r(t.real)} ({power}{ratio}; ideal {ideal})",
        }

    return term


def _assign(plan: Plan, pa, limits, term, operand: Callable[[str], str]) -> dict[str, Any]:
    """One assignment of the step as the templates print it (before the 64-bit forms)."""
    tf = plan.formats[pa.target]
    always, limit = limit_terms(pa, limits)
    limit_ctx = None
    if limit:
        limit_ctx = {"applied": operand(limit[0]), "unlimited": operand(limit[1]), "terms": [term(t) for t in limit[2]]}
    clamp_comment = ""
    if pa.clamp:
        clamp_comment = (
            f"the DAC's codes [{pa.clamp[0]}, {pa.clamp[1]}]"
            if pa.target in plan.program.raw_words
            else f"[{_r(plan.bounds.u_min)}, {_r(plan.bounds.u_max)}] in {tf.q}"
        )
    return {
        "target": pa.target,
        "q": tf.q,
        "comment": pa.comment,
        "terms": [term(t) for t in always],
        "limit": limit_ctx,
        "dropped": [f"{t.source} = {_ideal(t.ideal)} * {t.var} (rounds to 0)" for t in pa.dropped],
        "shift": pa.shift,
        "round": pa.round_const + pa.offset,
        "offset": pa.offset,
        "acc_frac": pa.acc_frac,
        "clamp": list(pa.clamp) if pa.clamp else None,
        "clamp_comment": clamp_comment,
        "acc_bits": number_text(math.log2(pa.acc_bound), 4),
        "copy_from": operand(pa.copy_of) if pa.copy_of and not pa.residue else None,
        "residue": _residue(pa, plan.arith.word, operand, plan.program),
    }


def _step(plan: Plan, operand: Callable[[str], str]) -> tuple[list, list, list]:
    """The step's assignments, the state commits left for its end, and its outputs: in the
    order and forms the C computes them in (early commits, 64-bit sums)."""
    prog = plan.program
    term, limits = _term(plan, operand), limited_copies(plan)
    assigns = [_assign(plan, pa, limits, term, operand) for pa in plan.assigns]
    outputs = [_fmt(plan, var) | {"field": f, "var": var, "operand": operand(var)} for f, var in prog.outputs]
    commits = [{"state": s, "next": prog.next_of(s)} for s in prog.states]
    late = _commit_early(assigns, commits, outputs)
    for x in assigns:
        x |= {"start": None, "copy_unlimited": None, "deferred": False}
        if x["limit"]:
            x["limit"]["clamp"] = None
    if plan.arith.acc == 64:
        _wide_forms(assigns, plan.assigns)
    return assigns, late, outputs


def _arithmetic(plan: Plan) -> dict[str, Any]:
    """The word, the C types, and the helper functions of ctrlgen_fixed.h the step calls."""
    a = plan.arith
    w, acc = a.word, a.acc
    return {
        "word": w,
        "acc": acc,
        "ctype": a.ctype,
        "acctype": a.acctype,
        "coeftype": a.coeftype,
        "asr": f"ctrlgen_asr_i{acc}",
        "sat": f"ctrlgen_sat_i{w}",
        "res": f"ctrlgen_res_i{w}",
        "clampf": f"ctrlgen_clamp_i{w}",
        "mul": "CTRLGEN_MUL_I32" if acc == 64 else "",
        "shift_sat": "ctrlgen_shift_sat_i32" if acc == 64 else "",
    }


def _error_texts(plan: Plan) -> dict[str, Any]:
    """The proven bounds as the header prints them, rounded up (the text is still a bound)."""
    return {
        "error_u": _up(plan.error_bound["u"], 4),
        "error_u_lsb": _up(plan.error_bound["u"] / plan.formats[plan.u_var].lsb, 4),
        "error_y1": _up(plan.error_bound.get("y1", math.nan), 4),
        "error_y2": _up(plan.error_bound.get("y2", math.nan), 4),
        # the coefficient bounds are l1 norms of the difference of two loops' responses, which
        # cancel to 1e-7 of each: three digits are what that computation guarantees
        "coef_u": _up(plan.coefficient_error_bound["u"], 3),
        "coef_y2": _up(plan.coefficient_error_bound[plan.tracked], 3),
    }


def context(plan: Plan) -> dict[str, Any]:
    """Everything the templates print for ``plan``."""
    prog, spec = plan.program, plan.spec
    prefix = prefix_for(spec.prefix_base, plan.word)
    operand = _operand(plan)
    assigns, late, outputs = _step(plan, operand)
    u_clamp = plan.assign(plan.u_var).clamp or (plan.arith.word_min, plan.arith.word_max)
    return (
        {
            "version": ctrlgen_version(),
            "prefix": prefix,
            "PREFIX": prefix.upper(),
            "helper": HELPER_HEADER,
            "controller": plan.controller,
            "title": spec.title,
            "ramp": spec.ramp,
            # where the units come from: the thesis's u is not a physical unit of its own
            "unit_note": "u is the thesis's plant input F / sqrt(k)" if spec.plant.thesis else "as [plant] declares them",
            "n_plant": spec.plant.n,
            "p_plant": spec.plant.p,
            "tracked": spec.plant.tracked,
            "errors_y": [{"name": f"y{i + 1}", "bound": _up(plan.error_bound[f"y{i + 1}"], 4)} for i in range(spec.plant.p)],
        }
        | _arithmetic(plan)
        | {
            "h": _r(prog.h),
            "design": list(spec.header),
            "inputs": [_fmt(plan, v) for v in prog.inputs],
            "states": [_fmt(plan, v) for v in prog.states],
            "outputs": outputs,
            "assigns": assigns,
            "commits": late,
            "bounds": {k: number_text(v) for k, v in asdict(plan.bounds).items()},
            "linear_guarantee": plan.linear_guarantee,
        }
        | _error_texts(plan)
        | {
            "tracked_y": plan.tracked,
            "acc_headroom": number_text(plan.acc_headroom_bits(), 3),
            "quantized_poles": format_poles(plan.quantized_poles, prog.h),
            "dac_updates": spec.dac_updates,
            "u_clamp": list(u_clamp),
            "interface": _interface(plan, u_clamp),
            "io": _io_context(plan),
            "init_at": _init_at(plan),
            "u_q": plan.formats[plan.u_var].q,
            "notes": list(plan.notes),
            "realization": plan.realization,
            "realization_lines": _realization_lines(plan),
            "acsl": contracts(plan) | {"lemmas": copy_lemmas(plan, prefix)},
        }
    )


def _reads(a: dict[str, Any]) -> set[str]:
    """The operands (C expressions) an assignment of the context reads."""
    terms = a["terms"] + (a["limit"]["terms"] if a["limit"] else [])
    out = {t["operand"] for t in terms}
    if a["limit"]:
        out |= {a["limit"]["applied"], a["limit"]["unlimited"]}
    if a["residue"]:
        out.add(a["residue"]["operand"])
    if a["copy_from"]:
        out.add(a["copy_from"])
    if a.get("start"):
        out.add(a["start"]["operand"])
    return out


def _commit_early(
    assigns: list[dict[str, Any]], commits: list[dict[str, str]], outputs: list[dict[str, Any]]
) -> list[dict[str, str]]:
    """Store each state into ``st`` right after the assignment that computes its next value
    where no later assignment and no output reads the old value (each assignment's ``commit``):
    the next value then need not be kept in a register or spilled until the end of the step.
    Returns the commits left for the end of the step."""
    defined = {}
    for i, a in enumerate(assigns):
        a["commit"] = []
        defined[a["target"]] = i
        if a["residue"]:
            defined[a["residue"]["next"]] = i
    read_last: dict[str, int] = {}
    for i, a in enumerate(assigns):
        for x in _reads(a):
            read_last[x] = i
    read_by_outputs = {o["operand"] for o in outputs}
    late = []
    for c in commits:
        old, i = f"st->{c['state']}", defined.get(c["next"])
        if i is not None and old not in read_by_outputs and read_last.get(old, -1) <= i:
            assigns[i]["commit"].append(c)
        else:
            late.append(c)
    return late


def _pow2_start(a: dict[str, Any], pa) -> int | None:
    """The index in ``a["terms"]`` of the first term 2^k V with k >= shift of an assignment that
    is rounded with half an LSB and nothing else: the sum can start at V 2^k + 2^(shift-1)
    (ctrlgen_pow2_half_i64), without a product for it or a 64-bit addition for the rounding."""
    if pa.shift <= 0 or pa.offset:
        return None
    for i, t in enumerate(a["terms"]):
        c = t["coef"]
        if c > 0 and c & (c - 1) == 0 and pa.shift <= c.bit_length() - 1:
            return i
    return None


def _wide_forms(assigns: list[dict[str, Any]], planned) -> None:
    """The forms of a 64-bit accumulator's assignments (the C computes the same integers):
    ``start``, a power-of-two term that begins the sum with half an LSB folded in;
    ``copy_unlimited``, the source of an assignment that is exactly that term (k = shift) while
    its limit is inactive; ``deferred``, a limited copy u = clamp(v) whose clamp is made in the
    branch of the next limit correction of (u, v) (``limit.clamp``), so one test serves both."""
    for a, pa in zip(assigns, planned):
        a["terms"].sort(key=_operand_rank)
        i = _pow2_start(a, pa) if a["terms"] and not a["copy_from"] else None
        if i is None:
            continue
        start = a["terms"].pop(i)
        a["start"] = start | {"k": start["coef"].bit_length() - 1}
        if a["limit"] and not a["terms"] and not a["clamp"] and not pa.residue and a["start"]["k"] == pa.shift:
            a["copy_unlimited"] = start["operand"]
    _defer_clamps(assigns)


def _operand_rank(t: dict[str, Any]) -> int:
    """The order of a 64-bit sum's products: states, then the step's own values, then the inputs
    (the same integer in any order; gcc at -Os keeps the source order, and in this one the PFOH's
    estimator rows spill fewer operands: 9 instructions fewer per step on the Cortex-M4)."""
    op = t["operand"]
    return 0 if op.startswith("st->") else 2 if op.startswith("in->") else 1


def _defer_clamps(assigns: list[dict[str, Any]]) -> None:
    """Mark each limited copy u = clamp(v) as ``deferred`` to the first assignment whose limit
    correction is of (u, v), if nothing before that correction reads u or stores it."""
    for i, a in enumerate(assigns):
        if not (a["copy_from"] and a["clamp"]) or a["commit"]:
            continue
        u, v = a["target"], a["copy_from"]
        for b in assigns[i + 1 :]:
            lim = b["limit"]
            if lim and lim["applied"] == u and lim["unlimited"] == v:
                if u not in _reads(b | {"limit": None}):
                    a["deferred"] = True
                    lim["clamp"] = {"lo": a["clamp"][0], "hi": a["clamp"][1], "comment": a["clamp_comment"]}
                break
            if u in _reads(b) or any(c["next"] == u for c in b["commit"]):
                break


def cint(v: int, w: int) -> str:
    """An integer of a w-bit word as a C constant: INT<w>_C takes only non-negative values in
    range (C99 7.18.4), so a negative one is negated, and the word's minimum is formed."""
    if v == -(1 << (w - 1)):
        return f"(-INT{w}_C({(1 << (w - 1)) - 1}) - 1)"
    return f"(-INT{w}_C({-v}))" if v < 0 else f"INT{w}_C({v})"


def _environment():
    """The template environment with the one integer-constant formatter: ``{{ v | cint(w) }}``."""
    env = _templates()
    env.filters["cint"] = cint
    return env


def _raw_text(f, is_input: bool) -> dict[str, Any] | None:
    """How a converter word reads ([io]): the count of a real x, and back."""
    if not f.raw:
        return None
    zero = f.zero * 2.0**-f.frac if is_input else f.zero
    return {"scale": repr(f.scale), "zero": _r(zero) if zero != int(zero) else str(int(zero))}


def _io_context(plan: Plan) -> dict[str, Any] | None:
    """[io]: the entry clamp and shift of each ADC count, and the converters' lines of the header."""
    prog, w = plan.program, plan.word
    if not prog.raw:
        return None
    entry, lines = [], []
    for r in prog.raw:
        f = plan.formats[r.var]
        if r.var in prog.inputs:
            k = f.frac
            entry.append(
                {
                    "name": r.var,
                    "lo": cint(r.words[0], w),
                    "hi": cint(r.words[1], w),
                    "mul": cint(1 << k, w) if k else None,
                    "k": k,
                }
            )
            zero = number_text(f.zero * 2.0**-f.frac)
            lines.append(
                f"in.{r.var}: ADC counts {r.words[0]}..{r.words[1]}, {number_text(r.scale, 10)} counts per m, count {zero} = 0 m (clamped to those counts, then exactly x 2^{k})"
            )
        else:
            field = next(fl for fl, v in prog.outputs if v == r.var)
            span = f"DAC codes {r.words[0]}..{r.words[1]}, " if r.words else "DAC codes, "
            lines.append(
                f"out.{field}: {span}{number_text(r.scale, 10)} codes per unit of u, {field} = (code - {number_text(f.zero, 10)}) / {number_text(r.scale, 10)}"
            )
    return {"entry": entry, "lines": lines}


def _interface(plan: Plan, u_clamp: tuple[int, int]) -> dict[str, Any]:
    """The interface macros of the header: per input and output its fraction bits, integer
    range, scale and unit, and the format digest (32 bits of sha256 over the word and every
    signal's name, fraction bits and unit: what application constants depend on)."""
    prog, w = plan.program, plan.word
    wmax = (1 << (w - 1)) - 1
    signals = []
    for sig, var in [(v, v) for v in prog.inputs] + list(prog.outputs):
        f = plan.formats[var]
        if f.raw:  # [io]: the struct holds the converter's count (an input before its entry shift)
            f = replace(f, frac=0, zero=f.zero * 2.0**-f.frac, span=0)
        if sig in HELD_U:
            lo, hi = u_clamp
        elif f.raw:
            reach = math.ceil(plan.guaranteed[var] * f.scale)
            lo, hi = max(-wmax - 1, math.floor(f.zero) - reach), min(wmax, math.ceil(f.zero) + reach)
        else:
            hi = min(wmax, math.ceil(plan.guaranteed[var] * 2**f.frac))
            lo = -hi
        signals.append(
            {
                "SIG": sig.upper(),
                "sig": sig,
                "frac": f.frac,
                "min": cint(lo, w),
                "max": cint(hi, w),
                "min_real": number_text(f.to_real(lo)),
                "max_real": number_text(f.to_real(hi)),
                "scale": repr(f.scale) if f.raw else repr(math.ldexp(1.0, f.frac)),
                "zero": (" + " + _r(f.zero)) if f.raw and f.zero else "",
                "unit": ("counts" if var in prog.inputs else "DAC code" if sig in HELD_U else "DAC codes")
                if f.raw
                else plan.spec.plant.unit(sig),
                "raw": f.raw,
            }
        )
    body = {
        "word": w,
        "signals": [[x["sig"], x["frac"], x["unit"]] + ([x["scale"], x["zero"]] if x["raw"] else []) for x in signals],
    }
    digest = hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:8]
    return {"signals": signals, "digest": f"0x{digest}UL", "wmax": wmax}


def _init_at(plan: Plan) -> dict[str, Any]:
    """The sums of products of <prefix>_init_at (ctrlgen.fixed.bumpless)."""
    w = plan.word
    rows = []
    for ia in init_plan(plan):
        terms = [{"coef": cint(t.coef, w), "var": t.var, "comment": f"{_r(t.real)} (ideal {_ideal(t.ideal)})"} for t in ia.terms]
        rows.append(
            {
                "target": ia.target,
                "q": plan.formats[ia.target].q,
                "terms": terms,
                "shift": ia.shift,
                "round": ia.round_const + ia.offset,
                "offset": ia.offset,
                "acc_bits": number_text(math.log2(ia.acc_bound), 4),
            }
        )
    listed = {r["target"] for r in rows}
    used = {t["var"] for r in rows for t in r["terms"]}
    unused = [v for v in [*plan.program.inputs, U0] if v not in used]
    return {"rows": rows, "zero": [s for s in plan.program.states if s not in listed], "u0": U0, "unused": unused}


def _realization_lines(plan: Plan) -> list[str]:
    return [f"{x[0].upper()}{x[1:]}." for x in plan.facts()]


def render(plan: Plan) -> Rendered:
    """Header, source and cdef of one controller."""
    env = _environment()
    ctx = context(plan)
    p = ctx["prefix"]
    t = plan.spec.template
    files = {
        f"{p}.h": env.get_template(f"{t}.h.j2").render(ctx),
        f"{p}.c": env.get_template(f"{t}.c.j2").render(ctx),
    }
    return Rendered(prefix=p, files=files, cdef=env.get_template("cdef.h.j2").render(ctx), context=ctx)


def render_template(name: str, **ctx: Any) -> str:
    """Any template of templates/ (e.g. the test programs of ctrlgen.sil.target)."""
    return _environment().get_template(name).render(**ctx)


def helper_header() -> str:
    """ctrlgen_fixed.h: the static header of the fixed-point helpers (templates/static/), as it
    is copied into each word folder."""
    return static_text(HELPER_HEADER)


def render_acsl() -> str:
    """ctrlgen_acsl.h: the logic functions and axioms of the contracts (ctrlgen.codegen.acsl)."""
    return _environment().get_template(f"{ACSL_HEADER}.j2").render(version=ctrlgen_version(), **acsl_context())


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
