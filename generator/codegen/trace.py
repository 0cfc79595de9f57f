"""Traceability of the generated C: which line belongs to which plan assignment, and which
integer constant to which term (used by the review pages and by the diff of two trees)."""

from __future__ import annotations

import re
from dataclasses import dataclass

_DEF = re.compile(r"^\s*(?:const\s+)?u?int(?:8|16|32|64)_t\s+(\w+)\s*=")
_SET = re.compile(r"^\s*(\w+)\s*=[^=]")
# An integer constant as ctrlgen.codegen.render.cint writes it: INT32_C(n), (-INT32_C(n)), or
# the word's minimum (-INT32_C(n) - 1); read back by int_value.
INT_CONST = (
    r"(?:\(-INT(?:8|16|32)_C\((?P<min>\d+)\) - 1\)|\(-INT(?:8|16|32)_C\((?P<neg>\d+)\)\)|INT(?:8|16|32)_C\((?P<pos>\d+)\))"
)
# INT16_C(c) * v, or CTRLGEN_MUL_I32((int64_t)INT32_C(c), v): the coefficient and its operand
_COEF = re.compile(INT_CONST + r"(?:\s*(?:\*|,)\s*(?:st->|in->)?(?P<var>\w+))?")
# a term 2^k v that begins a sum, ctrlgen_pow2_half_i64(v, ku, su): the coefficient is its exponent
_POW2 = re.compile(r"ctrlgen_pow2_half_i64\((?:st->|in->)?(?P<var>\w+), (?P<k>\d+)u")


def int_value(m: re.Match) -> int:
    """The value of an :data:`INT_CONST` match."""
    if m.group("min") is not None:
        return -int(m.group("min")) - 1
    return -int(m.group("neg")) if m.group("neg") is not None else int(m.group("pos"))


@dataclass(frozen=True)
class Link:
    href: str
    title: str


def line_targets(lines: list[str], targets: set[str]) -> dict[int, str]:
    """Line number (1-based) -> the plan assignment it belongs to.

    A block is a run of non-blank lines; each of its lines belongs to the next assignment
    defined at or after it in the block (``const int32_t v = ...``), or assigned again there
    after its definition in the same block (``int32_t v = x;`` the value while a limit is
    inactive, then ``v = ...`` in the limit's branch)."""
    out: dict[int, str] = {}
    block: list[int] = []

    def flush():
        pending, here = [], set()
        for n in block:
            pending.append(n)
            m = _DEF.match(lines[n - 1])
            again = _SET.match(lines[n - 1])
            target = m.group(1) if m else again.group(1) if again and again.group(1) in here else None
            if target in targets:
                here.add(target)
                for k in pending:
                    out[k] = target
                pending = []
        block.clear()

    for n, text in enumerate(lines, 1):
        if text.strip():
            block.append(n)
        else:
            flush()
    flush()
    return out


def coefficient_links(plan, lines: list[str], owner: dict[int, str]) -> dict[int, dict[int, Link]]:
    """Line -> {integer value -> link to its term}, and for a power-of-two term that begins a
    sum {its exponent's token ("30u") -> link}; the term is looked up in the line's assignment
    first, then (an integer constant) among all terms (a unique match only)."""
    by_target = {a.target: a for a in plan.assigns}
    everywhere: dict[int, list[tuple[str, int]]] = {}
    for a in plan.assigns:
        for j, t in enumerate(a.terms):
            everywhere.setdefault(t.coef, []).append((a.target, j))
    out: dict[int, dict[int | str, Link]] = {}
    for n, text in enumerate(lines, 1):
        a = by_target.get(owner.get(n, ""))
        found = [(int_value(m), m.group("var"), None) for m in _COEF.finditer(text)]
        found += [(2 ** int(m.group("k")), m.group("var"), f"{m.group('k')}u") for m in _POW2.finditer(text)]
        for value, var, token in found:
            hit = None
            if a is not None:  # the term of this assignment with this integer (and operand)
                hits = [(a.target, j) for j, t in enumerate(a.terms) if t.coef == value]
                hit = next((h for h in hits if a.terms[h[1]].var == var), hits[0] if hits else None)
            if hit is None:  # a unique term with this integer (and operand) among all
                alike = [h for h in everywhere.get(value, []) if token is None or by_target[h[0]].terms[h[1]].var == var]
                hit = alike[0] if len(alike) == 1 else None
            if hit is None:
                continue
            t = by_target[hit[0]].terms[hit[1]]
            title = f"{t.source} = {t.real:.12g} (integer {t.coef} / 2^{t.frac}); ideal {t.ideal:.12g}; relative error {t.rel_error:.2g}"
            out.setdefault(n, {})[abs(value) if token is None else token] = Link(f"#t-{hit[0]}-{hit[1]}", title)
    return out
