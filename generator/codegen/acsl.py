"""ACSL contracts of the generated C, from the plan that drives the C and the bit-true model.

Every ``<prefix>_step`` states each output and each next state as the integer function of the
old state and the inputs that :mod:`ctrlgen.fixed.bittrue` computes (the plan's terms, shift,
half an LSB, offset, saturation, clamp and residues); ``_init_at`` the sums of
:func:`ctrlgen.fixed.bumpless.init_plan`; the PFOH's ``_ramp`` the staircase of
:func:`ctrlgen.fixed.bittrue.ramp_value`. The words of the contracts (floor division by 2^n,
saturation, clamp) and the two's-complement facts the helpers' proofs rest on are stated once,
in ``ctrlgen_acsl.h`` (:data:`FACTS`, :data:`LOGIC`). Frama-C WP proves the C against them
(``python -m ctrlgen.sil.checks.wp``); compilers read them as comments.
"""

from __future__ import annotations

from dataclasses import dataclass

from ctrlgen.fixed.bumpless import U0, init_plan
from ctrlgen.fixed.cost import limit_terms, limited_copies
from ctrlgen.fixed.plan import Plan

ACSL_HEADER = "ctrlgen_acsl.h"


@dataclass(frozen=True)
class Fact:
    """A two's-complement fact about WP's mathematical bit operators (an axiom of
    ``ctrlgen_acsl.h``), checked by a bit-vector query at each width it is used with."""

    name: str
    variables: tuple[str, ...]
    formula: str  # ACSL, over the integers ``variables``
    widths: tuple[int, ...]


FACTS = (
    Fact("lnot_arith", ("x",), "~x == -1 - x", (32, 64)),
    Fact("lsr_div", ("x", "n"), "0 <= x && 0 <= n ==> (x >> n) == x / (1 << n)", (16, 32, 64)),
    Fact("lsl_mul", ("x", "n"), "0 <= n ==> (x << n) == x * (1 << n)", (16, 32, 64)),
    Fact("pow2_pos", ("n",), "0 <= n ==> 1 <= (1 << n)", (16, 32, 64)),
    Fact("pow2_succ", ("n",), "0 <= n ==> (1 << (n + 1)) == 2 * (1 << n)", (16, 32, 64)),
    Fact("pow2_mono", ("m", "n"), "0 <= m <= n ==> (1 << m) <= (1 << n)", (16, 32, 64)),
    Fact("lsr_31", ("x",), "0 <= x ==> (x >> 31) == x / 2147483648", (32, 64)),
    Fact("lsr_32", ("x",), "0 <= x ==> (x >> 32) == x / 4294967296", (64,)),
    Fact("u32_nonneg", ("x",), "0 <= x ==> (uint32_t)x == x % 4294967296", (32, 64)),
    Fact("u32_neg", ("x",), "x < 0 ==> (uint32_t)x == (4294967296 - ((-x) % 4294967296)) % 4294967296", (32, 64)),
    Fact("u64_neg", ("x",), "-9223372036854775808 <= x < 0 ==> (uint64_t)x == x + 18446744073709551616", (64,)),
    Fact("s32_u32", ("x",), "2147483648 <= x < 4294967296 ==> (int32_t)x == x - 4294967296", (32,)),
    Fact(
        "lxor_31", ("x",), "0 <= x < 4294967296 ==> (x ^ 2147483648) == (x < 2147483648 ? x + 2147483648 : x - 2147483648)", (32,)
    ),
    Fact("land_mask", ("x", "n"), "0 <= x && 0 <= n ==> (x & ((1 << n) - 1)) == x % (1 << n)", (16, 32, 64)),
    Fact(
        "lxor_top",
        ("x", "n"),
        "0 <= n && 0 <= x < (1 << (n + 1)) ==> (x ^ (1 << n)) == (x < (1 << n) ? x + (1 << n) : x - (1 << n))",
        (16, 32),
    ),
    Fact("lor_low", ("a", "b", "k"), "0 <= k && 0 <= a && 0 <= b < (1 << k) && a % (1 << k) == 0 ==> (a | b) == a + b", (32, 64)),
    Fact("u32_window", ("a", "m"), "0 <= a < 4294967296 ==> (uint32_t)(a + 4294967296 * m) == a", (32, 64)),
)


def constant_facts(helper: str, values: tuple[int, ...]) -> list[Fact]:
    """The facts a helper's proof for constant shifts ``values`` needs beyond :data:`FACTS`:
    instances of ``lsl_mul``, ``lor_low``, ``land_mask`` and ``lxor_top`` with the power of two
    written as a number (the solvers do not evaluate ``1 << 30`` inside an axiom's instance).
    Each is checked by z3 like the others (tests/test_wp.py); python -m ctrlgen.sil.checks.wp states them
    beside the helpers' wrappers, not in ctrlgen_acsl.h."""
    if helper == "ctrlgen_pow2_half_i64":
        k, s = values
        return [
            Fact(f"lsl_{k}", ("x",), f"(x << {k}) == x * {1 << k}", (32,)),
            Fact(
                f"lor_low_{k}_{s - 1}",
                ("a",),
                f"0 <= a && a % {1 << k} == 0 ==> (a | {1 << (s - 1)}) == a + {1 << (s - 1)}",
                (32,),
            ),
        ]
    if helper in ("ctrlgen_res_half_i32", "ctrlgen_res_i32", "ctrlgen_res_i16"):
        (s,) = values
        facts = [Fact(f"land_low_{s}", ("x",), f"0 <= x ==> (x & {(1 << s) - 1}) == x % {1 << s}", (32,))]
        if helper != "ctrlgen_res_half_i32":  # the flip of bit s-1
            h = 1 << (s - 1)
            facts.append(
                Fact(f"lxor_top_{s - 1}", ("x",), f"0 <= x < {1 << s} ==> (x ^ {h}) == (x < {h} ? x + {h} : x - {h})", (32,))
            )
        return facts
    return []


LOGIC = (
    ("floor(x / 2^n)", "logic integer fdiv(integer x, integer n) = x >= 0 ? x / (1 << n) : -1 - ((-1 - x) / (1 << n));"),
    (
        "floor((x + 2^(n-1)) / 2^n): one rounding, halves up",
        "logic integer rnd(integer x, integer n) = fdiv(x + (1 << (n - 1)), n);",
    ),
    ("x limited to [lo, hi]", "logic integer clamp(integer x, integer lo, integer hi) = x < lo ? lo : (x > hi ? hi : x);"),
    ("saturation to int32", "logic integer sat32(integer x) = clamp(x, -2147483648, 2147483647);"),
    ("saturation to int16", "logic integer sat16(integer x) = clamp(x, -32768, 32767);"),
)
RESERVED = {"st", "in", "out", "fdiv", "rnd", "clamp", "sat32", "sat16", "integer"}


def acsl_context() -> dict:
    """What ``ctrlgen_acsl.h.j2`` prints."""
    return {"facts": FACTS, "logic": [{"comment": c, "text": t} for c, t in LOGIC]}


def _sum(terms: list[tuple[int, str]], const: int = 0) -> str:
    """c1 * v1 + c2 * v2 - ... + const, as ACSL."""
    parts = []
    for c, v in terms:
        mag = f"{abs(c)} * {v}" if abs(c) != 1 else v
        parts.append(("- " if c < 0 else "+ ") + mag)
    if const:
        parts.append(("- " if const < 0 else "+ ") + str(abs(const)))
    if not parts:
        return "0"
    text = " ".join(parts)
    return text[2:] if text.startswith("+ ") else "-" + text[2:]


class _Step:
    """The plan's assignments as ACSL \\let bindings over \\old(st->...) and \\old(in->...)."""

    def __init__(self, plan: Plan):
        self.plan, prog = plan, plan.program
        self.sat = f"sat{plan.word}"
        self.lets: dict[str, str] = {}  # variable -> its ACSL value (plan order)
        self.limits = limited_copies(plan)
        self.limit_of = {pa.target: lim[:2] for pa in plan.assigns if (lim := limit_terms(pa, self.limits)[1])}
        self.deps: dict[str, set[str]] = {}
        for v in prog.inputs:
            raw = prog.raw_words.get(v)
            if raw is not None:  # [io]: an ADC count, clamped to the converter's words and shifted into its format
                k = plan.formats[v].frac
                self._bind(v, f"clamp(\\old(in->{v}), {raw.words[0]}, {raw.words[1]})" + (f" * {1 << k}" if k else ""), set())
        for pa in plan.assigns:
            self._assign(pa)

    def ref(self, v: str) -> str:
        prog = self.plan.program
        if v in prog.states:
            return f"\\old(st->{v})"
        if v in prog.inputs and v not in self.lets:
            return f"\\old(in->{v})"
        return v

    def _bind(self, v: str, value: str, reads: set[str]) -> None:
        if v in RESERVED:
            raise ValueError(f"{v}: a variable name that is a word of the ACSL contracts")
        self.lets[v] = value
        self.deps[v] = reads | set().union(*(self.deps[r] for r in reads))

    def _assign(self, pa) -> None:
        terms = [(t.coef, self.ref(t.var)) for t in pa.terms]
        reads = {t.var for t in pa.terms if t.var in self.lets}
        if pa.copy_of and not pa.residue and _exact_copy(pa):
            value = self.ref(pa.copy_of)  # floor((2^s v + 2^(s-1)) / 2^s) = v exactly
        else:
            before = _sum(terms + ([(1, self.ref(pa.residue))] if pa.residue else []))
            value = _rounded(before, pa, self.sat)
            src = _limited_copy(pa, self.limits, self.plan.word)
            if src is not None:  # as the C forms it: the copy while u == v (lemma <prefix>_copy_<s>)
                u, v = self.limit_of[pa.target]
                value = f"({self.ref(u)} == {self.ref(v)} ? {self.ref(src)} : {value})"
        if pa.clamp:
            value = f"clamp({value}, {pa.clamp[0]}, {pa.clamp[1]})"
        self._bind(pa.target, value, reads)
        if pa.residue:  # what the rounding dropped, saturated to the word
            nxt = self.plan.program.next_of(pa.residue)
            rest = _sum(terms + [(1, self.ref(pa.residue)), (-(1 << pa.shift), pa.target)])
            self._bind(nxt, f"{self.sat}({rest})", reads | {pa.target})

    def ensures(self, name: str, lhs: str, var: str) -> str:
        """A named postcondition lhs == var, with the \\let bindings it needs."""
        need = self.deps.get(var, set()) | ({var} if var in self.lets else set())
        lets = [f"\\let {v} = {self.lets[v]};" for v in self.lets if v in need]
        return "\n".join([f"ensures {name}:", *(f"    {x}" for x in lets), f"    {lhs} == {self.ref(var)};"])


def _limited_copy(pa, limits: dict[str, str], word: int) -> str | None:
    """The source x of an assignment that is exactly x while its limit correction c u - c v is 0
    (its other term 2^s x, rounded by s; a 64-bit accumulator: the C copies x then, as
    ctrlgen.codegen.render's ``copy_unlimited``), else None."""
    always, limit = limit_terms(pa, limits)
    if word != 32 or limit is None or pa.residue or pa.clamp or pa.offset or len(always) != 1 or pa.shift <= 0:
        return None
    (t,) = always
    return t.var if t.coef == 1 << pa.shift else None


def copy_lemmas(plan: Plan, prefix: str) -> list[str]:
    """One lemma per shift s of the limited copies: x = sat(floor((2^s x + 2^(s-1)) / 2^s)) for
    every word x, which makes a contract's copy (u == v ? x : ...) the plan's rounding."""
    limits = limited_copies(plan)
    shifts = sorted({pa.shift for pa in plan.assigns if _limited_copy(pa, limits, plan.word) is not None})
    w = plan.word
    return [
        f"/*@ lemma {prefix}_copy_{s}: \\forall integer x; {-(1 << (w - 1))} <= x <= {(1 << (w - 1)) - 1} ==> x == sat{w}(fdiv({1 << s} * x + {1 << (s - 1)}, {s})); */"
        for s in shifts
    ]


def _exact_copy(pa) -> bool:
    """The plan's copy v of one term 2^s v rounded by s (or 1 v unshifted): the integer is v."""
    (t,) = pa.terms
    return not pa.offset and t.var == pa.copy_of and t.coef == 1 << max(pa.shift, 0) and pa.shift >= 0


def _rounded(before: str, pa, sat: str) -> str:
    """sat(floor((sum + offset + 2^(s-1)) / 2^s)) as the bit-true model rounds (s > 0), or the
    exact product by 2^-s (s <= 0)."""
    if pa.shift > 0:
        return f"{sat}(fdiv({before}{_const(pa.offset + (1 << (pa.shift - 1)))}, {pa.shift}))"
    scaled = f"({before}{_const(pa.offset)}) * {1 << -pa.shift}" if pa.shift < 0 else f"{before}{_const(pa.offset)}"
    return f"{sat}({scaled})"


def _const(c: int) -> str:
    return f" + {c}" if c > 0 else f" - {-c}" if c < 0 else ""


def step_contract(plan: Plan) -> list[str]:
    """The clauses of ``<prefix>_step``'s contract (one named postcondition per output and per
    next state)."""
    s, prog = _Step(plan), plan.program
    out = [
        "requires \\valid(st) && \\valid_read(in) && \\valid(out);",
        "requires \\separated(st, in, out);",
        "assigns *st, *out;",
    ]
    out += [s.ensures(f, f"out->{f}", v) for f, v in prog.outputs]
    out += [s.ensures(st, f"st->{st}", prog.next_of(st)) for st in prog.states]
    return out


def reset_contract(plan: Plan) -> list[str]:
    """``_reset`` and ``_init``: every state 0."""
    return ["requires \\valid(st);", "assigns *st;", *(f"ensures st->{v} == 0;" for v in plan.program.states)]


def init_at_clauses(plan: Plan, ref) -> list[str]:
    """The postconditions of ``_init_at`` (``ref(v)``: how the contract names argument v)."""
    w = plan.word
    rows = {ia.target: ia for ia in init_plan(plan)}
    out = []
    for v in plan.program.states:
        ia = rows.get(v)
        if ia is None or not ia.terms:
            out.append(f"ensures {v}: st->{v} == 0;")
            continue
        total = _sum([(t.coef, ref(t.var)) for t in ia.terms], ia.offset)
        value = f"sat{w}(fdiv({total}{_const(ia.round_const)}, {ia.shift}))" if ia.shift > 0 else f"sat{w}({total})"
        out.append(f"ensures {v}: st->{v} == {value};")
    return out


def init_at_contract(plan: Plan) -> list[str]:
    return ["requires \\valid(st);", "assigns *st;", *init_at_clauses(plan, lambda v: v)]


def track_contract(plan: Plan) -> list[str]:
    """``_track``: the bumpless start from the inputs of the in struct and the applied u."""
    inputs = set(plan.program.inputs)

    def ref(v: str) -> str:
        return f"\\old(in->{v})" if v in inputs else "u_applied" if v == U0 else v

    return [
        "requires \\valid(st) && \\valid_read(in);",
        "requires \\separated(st, in);",
        "assigns *st;",
        *init_at_clauses(plan, ref),
    ]


def ramp_contract(plan: Plan, updates: int) -> list[str]:
    """The PFOH's ``_ramp(out, j)``: clamp(sat(u_start + floor((2 min(j, M - 1) + 1) du / 2)))."""
    w = plan.word
    lo, hi = plan.assign(plan.u_var).clamp or (plan.arith.word_min, plan.arith.word_max)
    return [
        "requires \\valid_read(out);",
        "assigns \\nothing;",
        f"ensures \\let slot = (j < {updates} ? j : {updates - 1});",
        f"    \\result == clamp(sat{w}(out->u_start + fdiv((2 * slot + 1) * out->du, 1)), {lo}, {hi});",
    ]


def comment(clauses: list[str]) -> str:
    """The clauses as one ACSL comment, indented under ``/*@``."""
    body = "\n".join("    " + line for c in clauses for line in c.split("\n"))
    return "/*@" + body[3:] + "\n*/"


def contracts(plan: Plan) -> dict[str, str]:
    """The context key ``acsl`` of :func:`ctrlgen.codegen.render.context`: each function's contract."""
    out = {
        "step": comment(step_contract(plan)),
        "reset": comment(reset_contract(plan)),
        "init_at": comment(init_at_contract(plan)),
        "track": comment(track_contract(plan)),
    }
    if plan.spec.ramp:
        out["ramp"] = comment(ramp_contract(plan, plan.spec.dac_updates))
    return out
