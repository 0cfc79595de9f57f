"""The measured tables of ``docs/``, written from the committed tree.

Each table in a ``docs/*.md`` file stands between ``<!-- table:NAME -->`` and
``<!-- /table:NAME -->``; this module computes it (from the plans behind ``generated/``, the
bit-true model, the emulated runs of ``generated/`` and ``proofs/wp-unproven.json``) and
writes it there. ``--check`` writes nothing and fails (exit 1) where a committed table differs
from what it computes, as ``ctrlgen generate --check`` does for the C. A table whose tools are
missing (QEMU and arm-none-eabi-gcc, or avr-gcc and simavr) is left as it is and named.

    python -m ctrlgen.sil.docs_tables [--check] [--only NAME,...]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from ctrlgen.codegen.generate import WORD_DIRS
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.fixed.cost import limit_products, products, residue_products
from ctrlgen.pipeline import realize
from ctrlgen.sil.batch import LoopRadius
from ctrlgen.sil.robust import margins, stable_interval
from ctrlgen.sil.steady import steady_state
from ctrlgen.sil.target import word16 as target_word16
from ctrlgen.sil.target.cost import CONFIGS, config_label, cost_table
from ctrlgen.sil.target.emulate import AVR_HZ, run_emulated
from ctrlgen.sil.target.firmware_avr import run_avr_example
from ctrlgen.sil.target.toolchain import GENERATED, TARGETS, compile_sizes
from ctrlgen.sil.target.vectors import nominal, plan_for
from ctrlgen.sil.target.word16 import word_choices

# the checkout: the first folder above this module with pyproject.toml and docs/ (wherever in
# the package the module stands)
ROOT = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").exists() and (p / "docs").is_dir())
DOCS = ROOT / "docs"
WP_UNPROVEN = ROOT / "proofs" / "wp-unproven.json"

TITLES = dict(zip(CONTROLLERS, ("PI", "PID", "ZOH", "PFOH")))
ARM = ("cortex-m4", "cortex-m0plus")
AVR = ("atmega328p",)
MARKER = re.compile(r"<!-- table:([a-z0-9-]+) -->\n(.*?)<!-- /table:\1 -->", re.S)


@dataclass(frozen=True)
class Table:
    compute: Callable[[], str]
    targets: tuple[str, ...] = ()  # emulated targets it runs on (their tools must be present)


def markdown(head: tuple[str, ...], rows: list[tuple[str, ...]], right_from: int = 1) -> str:
    """A Markdown table; the columns from ``right_from`` on right-aligned (numbers)."""
    rule = ["---" if i < right_from else "---:" for i in range(len(head))]
    lines = [head, tuple(rule), *rows]
    return "".join("| " + " | ".join(cells) + " |\n" for cells in lines)


def _e(x: float) -> str:
    return f"{x:.2g}"


def _controllers() -> tuple[str, ...]:
    return tuple(CONTROLLERS)


def _plan(name: str, word: int):
    return plan_for(name, word)


# --------------------------------------------------------------------------- from the plans


def realizations() -> str:
    """The realization each plan ships and its candidates' bounds on y2 (against the ideal
    design) and costs (M4 instructions at the multiply-accumulate bound)."""
    head = ("controller", "word", "ships", "direct", "difference", "difference+feedback")
    rows = []
    for word in (32, 16):
        for name in _controllers():
            plan = _plan(name, word)
            cells = {}
            for c in plan.candidates:
                if "error" in c:
                    cells[c["realization"]] = "refused"
                    continue
                offset = ", offset" if c["offset_free"] is False else ""
                cells[c["realization"]] = f"{_e(c['bound_tracked'])} ({c['cost']}{offset})"
            rows.append((TITLES[name], str(word), plan.realization, *(cells.get(r, "-") for r in head[3:])))
    return markdown(head, rows, 3)


def steady() -> str:
    """The steady state after the load step (bit-true model, thesis scenario without noise,
    50-60 s) against the float loop, and its floor, in LSB of the y2 input."""
    head = ("controller", "word", "LSB of y2 (m)", "max", "mean", "cycle", "floor (max)")
    rows = []
    for word in (16, 32):
        for name in _controllers():
            s = steady_state(nominal(), _plan(name, word))
            m, f = s["measured"], s["floor"]
            rows.append(
                (
                    TITLES[name], str(word), f"{s['lsb']:.3g}", f"{m['max_lsb']:.2f}", f"{m['mean_lsb']:+.2f}",
                    f"{m['cycle_lsb']:.2f}", f"{f['max_lsb']:.2f}",
                )
            )  # fmt: skip
    return markdown(head, rows, 2)


@cache
def _accuracy(name: str, word: int) -> tuple[float, float, float]:
    return target_word16.accuracy(name, word)


def accuracy() -> str:
    """The bit-true loop (which the C equals) against the ideal float design on the thesis
    scenario, beside the proven bound on y2."""
    head = ("controller", "word", "max \\|u - u ideal\\|", "max \\|y2 - y2 ideal\\|", "bound on y2")
    rows = []
    for word in (16, 32):
        for name in _controllers():
            eu, ey, bound = _accuracy(name, word)
            rows.append((TITLES[name], str(word), _e(eu), _e(ey), _e(bound)))
    return markdown(head, rows, 2)


def _percent_range(lo: float, hi: float, end_lo: float = -0.6, end_hi: float = 2.0) -> str:
    if lo != lo:  # nan: unstable at nominal
        return "unstable"
    if lo <= end_lo and hi >= end_hi:
        return "all"
    if lo <= end_lo:
        return f"up to {100 * hi:+.1f} %"
    if hi >= end_hi:
        return f"from {100 * lo:+.1f} %"
    return f"{100 * lo:+.1f} .. {100 * hi:+.1f} %"


def robust() -> str:
    """Margins of the sampled loops broken at the plant input, and the stable intervals of k and
    m2 (search range -60..+200 %), float and with the 16-bit coefficients."""
    d = nominal()
    head = ("controller", "GM down", "GM up", "PM", "delay margin", "Ms", "stable k (float / 16 bits)", "stable m2 (float)")
    rows = []
    for name in _controllers():
        m = margins(d, name)
        radius = LoopRadius(realize(d, name), d.plant)
        q16 = LoopRadius(_plan(name, 16).quantized_program(), d.plant)
        k, k16, m2 = (stable_interval(r, d, p) for r, p in ((radius, "k"), (q16, "k"), (radius, "m2")))
        rows.append(
            (
                TITLES[name], f"{m['gain_margin_down']:.3g}", f"{m['gain_margin_up']:.3g}", f"{m['phase_margin_deg']:.3g} deg",
                f"{1e3 * m['delay_margin_s']:.3g} ms", f"{m['sensitivity_peak']:.3g}",
                f"{_percent_range(*k)} / {_percent_range(*k16)}", _percent_range(*m2),
            )
        )  # fmt: skip
    return markdown(head, rows, 1)


# --------------------------------------------------------------------------- emulated runs


@cache
def _cost_rows() -> tuple:
    rows, problems = cost_table()
    bad = [p for p in problems if not p.startswith("skipped:")]
    if bad:
        raise RuntimeError("; ".join(bad))
    return tuple(rows)


def cost() -> str:
    """Mean executed instructions per step (QEMU, thesis scenario and extremes, every build
    bit-exact), the products of the plan and the M4 multiply-accumulate bound."""
    by = {(r.controller, r.target, r.opt): r for r in _cost_rows()}
    head = ("controller", "realization", *(config_label(t, o) for t, o in CONFIGS), "products (limit, feedback)", "M4 bound", "M4 -Os / bound")  # fmt: skip
    rows = []
    for word in (32, 16):
        for name in _controllers():
            plan, prefix = _plan(name, word), f"{name}{word}"
            means = [by[(prefix, t, o)].instructions.mean for t, o in CONFIGS]
            bound = by[(prefix, *CONFIGS[0])].bound
            products_cell = f"{products(plan)} ({limit_products(plan)}, {residue_products(plan) // 2})"
            m4s = by[(prefix, "cortex-m4", "-Os")].instructions.mean
            rows.append(
                (prefix, plan.realization, *(f"{x:.1f}".removesuffix(".0") for x in means), products_cell, str(bound), f"{m4s / bound:.2f}")
            )  # fmt: skip
    return markdown(head, rows, 2)


def word16() -> str:
    """The M0+ cost at 16 and 32 bits beside the accuracy of each word on the thesis scenario."""
    head = ("controller", "M0+ -Os int16", "int32", "int32 / int16", "16-bit max \\|y2 - y2 ideal\\| (bound)", "32-bit")
    rows = [
        (
            TITLES[c.controller], f"{c.instructions[16]:.0f}", f"{c.instructions[32]:.0f}", f"{c.speedup:.1f}",
            f"{_e(c.err_y2[16])} ({_e(c.bound_y2[16])})", _e(c.err_y2[32]),
        )
        for c in word_choices(list(_cost_rows()))
    ]  # fmt: skip
    return markdown(head, rows, 1)


def avr() -> str:
    """The ATmega328P's .text and the cycles of the slowest of the checked steps (simavr is
    cycle-exact) at 16 MHz, against the period."""
    target = TARGETS["atmega328p"]
    h = nominal().h
    head = ("controller", ".text", "cycles per step (worst)", "at 16 MHz", "of the period")
    rows = []
    for word in (32, 16):
        text = {s.prefix: s.text for s in compile_sizes(target, word)}
        for name in _controllers():
            prefix = f"{name}{word}"
            run = run_emulated(target, nominal(), _plan(name, word), GENERATED / WORD_DIRS[word])
            if not run.ok:
                raise RuntimeError(f"{prefix} on the ATmega328P: {run.mismatches} mismatching steps")
            seconds = run.worst_cycles / AVR_HZ
            rows.append(
                (prefix, f"{text[prefix]} B", str(run.worst_cycles), f"{1e6 * seconds:.0f} us", f"{100 * seconds / h:.1f} %")
            )
    return markdown(head, rows, 1)


def avr_firmware_row(name: str, word: int) -> str:
    """One row of :func:`avr_firmware` (a minute of simavr: the tests check the rows one by one)."""
    r = run_avr_example(nominal(), _plan(name, word), GENERATED / WORD_DIRS[word])
    cells = (
        f"{name}{word}", f"{r.text + r.data:,} B", f"{r.data + r.bss} + {r.stack} B", f"{r.step_cycles:,}",
        f"{r.isr_cycles:,}", f"{r.plant_cycles:,}",
    )  # fmt: skip
    return "| " + " | ".join(cells) + " |\n"


def avr_firmware_head() -> str:
    period = round(nominal().h * AVR_HZ)
    head = ("example", "flash", "RAM + stack", "step", "Timer1 interrupt", f"plant ready (of {period})")
    return markdown(head, [], 1)


def avr_firmware() -> str:
    """The ATmega328P example firmware on the thesis scenario without noise (simavr): flash
    (.text + .data of the whole example), RAM (.data + .bss) and stack (painted), and the worst
    cycles of the step, of the Timer1 interrupt and until the plant model has the next sample
    ready, against the period's cycles."""
    return avr_firmware_head() + "".join(avr_firmware_row(n, w) for w in (32, 16) for n in _controllers())


# --------------------------------------------------------------------------- proofs


def _function(goal: str, prefix: str) -> str:
    rest = goal.removeprefix(prefix + "_")
    return rest.split("_ensures")[0].split("_call_")[0]


def wp_unproven() -> str:
    """The goals WP leaves unproven (``proofs/wp-unproven.json``), per controller and function."""
    data = json.loads(WP_UNPROVEN.read_text())
    head = ("controller", "timed out", "not attempted")
    rows = []
    for prefix, goals in data.items():
        timed = ", ".join(g.split("_ensures_")[-1] for g in goals["timed_out"]) or "-"
        counts: dict[str, int] = {}
        for g in goals["not_attempted"]:
            counts[_function(g, prefix)] = counts.get(_function(g, prefix), 0) + 1
        waiting = ", ".join(f"{f} {n}" for f, n in counts.items()) or "-"
        rows.append((f"`{prefix}`", f"{len(goals['timed_out'])}: {timed}", f"{len(goals['not_attempted'])}: {waiting}"))
    return markdown(head, rows, 3)


TABLES: dict[str, Table] = {
    "realizations": Table(realizations),
    "steady": Table(steady),
    "accuracy": Table(accuracy),
    "robust": Table(robust),
    "wp-unproven": Table(wp_unproven),
    "cost": Table(cost, ARM),
    "word16": Table(word16, ARM),
    "avr": Table(avr, AVR),
    "avr-firmware": Table(avr_firmware, AVR),
}


def missing_tools(name: str) -> str | None:
    """Why the table ``name`` cannot be computed here (its emulated targets' missing tools), or None."""
    reasons = [r for t in TABLES[name].targets if (r := TARGETS[t].skip_reason(emulate=True))]
    return "; ".join(reasons) or None


def doc_files(docs: Path = DOCS) -> list[Path]:
    return sorted(docs.glob("*.md"))


def tables_in(text: str) -> list[str]:
    return [m.group(1) for m in MARKER.finditer(text)]


def committed(docs: Path = DOCS) -> dict[str, str]:
    """Table name -> its committed body (each table stands once in docs/)."""
    out = {}
    for path in doc_files(docs):
        for m in MARKER.finditer(path.read_text()):
            if m.group(1) in out:
                raise ValueError(f"{path.name}: table {m.group(1)} stands twice in docs/")
            out[m.group(1)] = m.group(2)
    return out


def fill(text: str, bodies: dict[str, str]) -> str:
    """``text`` with each marked table that ``bodies`` names replaced by its body."""

    def sub(m: re.Match) -> str:
        name = m.group(1)
        body = bodies.get(name, m.group(2))
        return f"<!-- table:{name} -->\n{body}<!-- /table:{name} -->"

    return MARKER.sub(sub, text)


def compute(names) -> tuple[dict[str, str], list[str]]:
    """The bodies of the tables ``names`` that this machine can compute, and the skipped ones with why."""
    bodies, skipped = {}, []
    for name in names:
        why = missing_tools(name)
        if why:
            skipped.append(f"{name}: skipped: {why}")
            continue
        bodies[name] = TABLES[name].compute()
    return bodies, skipped


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ctrlgen.sil.docs_tables", description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a committed table differs")
    ap.add_argument("--only", help=f"comma-separated tables (default all: {', '.join(TABLES)})")
    ap.add_argument("--docs", type=Path, default=DOCS, help="folder of the Markdown files (default docs/)")
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.only.split(",")] if args.only else list(TABLES)
    unknown = [n for n in names if n not in TABLES]
    if unknown:
        print(f"error: --only: {', '.join(unknown)} not one of {', '.join(TABLES)}", file=sys.stderr)
        return 2
    have = committed(args.docs)
    absent = [n for n in names if n not in have]
    if absent:
        print(f"error: no <!-- table:NAME --> markers in {args.docs} for {', '.join(absent)}", file=sys.stderr)
        return 2
    bodies, skipped = compute(names)
    for s in skipped:
        print(s)
    stale = [n for n, body in bodies.items() if have[n] != body]
    if args.check:
        for n in stale:
            print(f"stale: table {n} (python -m ctrlgen.sil.docs_tables --only {n} rewrites it)")
        return 1 if stale else 0
    for path in doc_files(args.docs):
        text = path.read_text()
        new = fill(text, bodies)
        if new != text:
            path.write_text(new)
            print(f"wrote {path.name}: {', '.join(n for n in tables_in(text) if n in stale)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
