"""The axioms of ctrlgen_acsl.h checked by z3 in bit-vector arithmetic, at each width each is
used with.

An axiom is a formula over ACSL's unbounded integers. At width w its variables range over the
values of w-bit words, signed or unsigned ([-2^(w-1), 2^w)), its shift counts (``n``, ``m``,
``k``) over [-1, w]; the formula is evaluated in bit vectors wide enough that no sum, product
or power of two in it can wrap, where two's complement gives ~, &, |, ^, >> and the
conversions their meaning for the integers. z3 must find no counterexample (``unsat`` of the
negation).
"""

from __future__ import annotations

import re
import shutil
import subprocess

from ctrlgen.codegen.acsl import FACTS, Fact

COUNTS = {"n", "m", "k"}
_TOKEN = re.compile(r"\s*(\d+|[A-Za-z_]\w*|==>|<==>|&&|\|\||==|!=|<=|>=|<<|>>|\(u?int\d+_t\)|[-+*/%~^&|<>?:()])")
_BINARY = [  # loosest first; each level: operator -> SMT function
    {"||": "or"},
    {"&&": "and"},
    {"|": "bvor"},
    {"^": "bvxor"},
    {"&": "bvand"},
    {"==": "=", "!=": "distinct"},
    {"<": "bvslt", "<=": "bvsle", ">": "bvsgt", ">=": "bvsge"},
    {"<<": "bvshl", ">>": "bvashr"},
    {"+": "bvadd", "-": "bvsub"},
    {"*": "bvmul", "/": "bvsdiv", "%": "bvsrem"},
]
_COMPARE = 6  # the level whose operators chain (0 <= x < 2^32)


class _Parser:
    def __init__(self, text: str, width: int):
        self.toks, pos = [], 0
        while pos < len(text.rstrip()):
            m = _TOKEN.match(text, pos)
            if not m:
                raise ValueError(f"cannot read {text[pos:]!r}")
            self.toks.append(m.group(1))
            pos = m.end()
        self.i, self.W = 0, width

    def peek(self) -> str | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def take(self, expect: str | None = None) -> str:
        t = self.peek()
        if t is None or (expect is not None and t != expect):
            raise ValueError(f"expected {expect or 'more'} at token {self.i} ({t!r})")
        self.i += 1
        return t

    def formula(self) -> str:
        cond = self.implies()
        if self.peek() == "?":
            self.take()
            a = self.formula()
            self.take(":")
            return f"(ite {cond} {a} {self.formula()})"
        return cond

    def implies(self) -> str:
        lhs = self.binary(0)
        if self.peek() == "==>":
            self.take()
            return f"(=> {lhs} {self.implies()})"
        return lhs

    def binary(self, level: int) -> str:
        if level == len(_BINARY):
            return self.unary()
        ops, lhs = _BINARY[level], self.binary(level + 1)
        chain = []
        while self.peek() in ops:
            op = self.take()
            rhs = self.binary(level + 1)
            if level == _COMPARE:
                chain.append(f"({ops[op]} {lhs} {rhs})")
                lhs = rhs
            else:
                lhs = f"({ops[op]} {lhs} {rhs})"
        return (chain[0] if len(chain) == 1 else f"(and {' '.join(chain)})") if chain else lhs

    def unary(self) -> str:
        t = self.peek()
        if t in ("-", "~"):
            self.take()
            return f"({'bvneg' if t == '-' else 'bvnot'} {self.unary()})"
        if t and t.startswith("(") and t.endswith("_t)"):
            self.take()
            bits = int(re.search(r"\d+", t).group(0))
            ext = "zero_extend" if t.startswith("(u") else "sign_extend"
            return f"((_ {ext} {self.W - bits}) ((_ extract {bits - 1} 0) {self.unary()}))"
        if t == "(":
            self.take()
            inner = self.formula()
            self.take(")")
            return inner
        self.take()
        return f"(_ bv{t} {self.W})" if t.isdigit() else t


def smt_query(fact: Fact, width: int) -> str:
    """SMT-LIB2 asking for a counterexample to ``fact`` among w-bit values."""
    W = max((2 if "*" in fact.formula else 1) * width + 8, 72)  # no sum, product or 2^64 constant can wrap
    p = _Parser(fact.formula, W)
    body = p.formula()
    if p.peek() is not None:
        raise ValueError(f"{fact.name}: unread {p.toks[p.i :]}")
    lines = ["(set-logic QF_BV)"]
    for v in fact.variables:
        lo, hi = (-1, width) if v in COUNTS else (-(1 << (width - 1)), (1 << width) - 1)
        lines += [
            f"(declare-const {v} (_ BitVec {W}))",
            f"(assert (bvsle {_lit(lo, W)} {v}))",
            f"(assert (bvsle {v} {_lit(hi, W)}))",
        ]
    return "\n".join([*lines, f"(assert (not {body}))", "(check-sat)", ""])


def _lit(v: int, W: int) -> str:
    return f"(_ bv{v} {W})" if v >= 0 else f"(bvneg (_ bv{-v} {W}))"


def check(fact: Fact, width: int, timeout: int = 300) -> str:
    """z3's answer: 'unsat' when the fact holds for every w-bit value."""
    res = subprocess.run(
        [shutil.which("z3") or "z3", "-in", "-smt2", f"-T:{timeout}"],
        input=smt_query(fact, width),
        capture_output=True,
        text=True,
        timeout=timeout + 30,
    )
    return res.stdout.strip() or res.stderr.strip()


def cases() -> list[tuple[Fact, int]]:
    return [(f, w) for f in FACTS for w in f.widths]
