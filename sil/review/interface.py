"""The code's interface on its review page: the functions of the header with what each does,
every field of the in, out and state structs (C type, Q format, scale, unit, range, meaning)
from the plan, and the code's metrics: bytes of state and of the structs, and, from the target
results when given, code size, stack and instructions per step, and the CPU load per period at
each board's clock."""

from __future__ import annotations

import re

from ctrlgen.sil.checks.eva import struct_fields
from ctrlgen.sil.review.html import SIGNAL_UNITS, esc, num, table
from ctrlgen.sil.target.toolchain import TARGETS


def functions(header: str, prefix: str) -> list[tuple[str, str]]:
    """(prototype, first sentence of its doc comment) of each function the header declares or
    defines inline."""
    pat = re.compile(rf"^(?:static inline )?([A-Za-z_][\w ]*?\**)\s*\b({prefix}_\w+)\(([^)]*)\)\s*[;{{]", re.M)
    out = []
    for m in pat.finditer(header):
        before = header[: m.start()].rstrip()
        doc = before[before.rindex("/**") :] if before.endswith("*/") and "/**" in before else ""
        text = re.sub(r"\s*\*\s*", " ", doc.strip("/*")).strip()
        first = re.split(r"(?<=\.)\s", text, maxsplit=1)[0] if text else ""
        out.append((f"{m.group(1)} {m.group(2)}({m.group(3)})", first))
    return out


def fields(header: str, prefix: str) -> list[tuple[str, str, str]]:
    """(struct, C type, field) of the in, out and state structs, in declaration order."""
    return [(kind, ctype, name) for kind, members in struct_fields(header, prefix).items() for ctype, name in members]


def _var(plan, struct: str, field: str) -> str:
    return dict(plan.program.outputs).get(field, field) if struct == "out" else field


def _clamp(plan, var: str) -> tuple[float, float] | None:
    """The real limits a variable's assignment clamps it to, if any."""
    a = next((a for a in plan.assigns if a.target == var and a.clamp), None)
    return None if a is None else (a.clamp[0] * plan.formats[var].lsb, a.clamp[1] * plan.formats[var].lsb)


def field_rows(plan, header: str, prefix: str) -> list[list[str]]:
    rows = []
    for struct, ctype, field in fields(header, prefix):
        var = _var(plan, struct, field)
        f = plan.formats[var]
        scale = f"(x − {f.zero:g}) / {f.scale:g}" if f.raw else f"x / 2^{f.frac}"
        unit = SIGNAL_UNITS.get(field, "") if struct != "state" else ""
        lim = _clamp(plan, var)
        rng = f"[{lim[0]:g}, {lim[1]:g}] (its limits)" if lim else f"|x| ≤ {plan.guaranteed[var]:.4g}"
        rows.append(
            [
                f"<code>{esc(struct)}.{esc(field)}</code>",
                esc(ctype),
                esc(f.q),
                esc(scale),
                esc(unit) or '<span class="muted">—</span>',
                esc(rng),
                esc(plan.program.describe.get(var) or plan.program.describe.get(field, "")),
            ]
        )
    return rows


def struct_bytes(header: str, prefix: str) -> dict[str, int]:
    """Bytes of each struct (fields of one type each: no padding between them)."""
    out: dict[str, int] = {}
    for struct, ctype, _ in fields(header, prefix):
        out[struct] = out.get(struct, 0) + int(re.search(r"\d+", ctype).group(0)) // 8
    return out


def load(instructions: float, h: float, clock_hz: float) -> float:
    """The share of a period a step of ``instructions`` takes at one instruction per cycle."""
    return instructions / (clock_hz * h)


def metric_rows(plan, target_rows: list[dict], clock_hz: float | None = None) -> list[list[str]]:
    """One row per target result; the load at ``clock_hz`` (the config's target.clock_hz), else
    at the emulated board's clock."""
    rows = []
    for t in target_rows:
        ins = (t.get("instructions") or {}).get("max") or t.get("worst_cycles")  # the AVR's rows count cycles
        clock = clock_hz or (TARGETS[t["target"]].clock_hz if t.get("target") in TARGETS else None)
        share = load(ins, plan.program.h, clock) if ins and clock else None
        rows.append(
            [
                esc(t.get("target", "")),
                esc(t.get("opt", "")),
                num(t.get("text"), "d"),
                num(t.get("step_stack"), "d"),
                num(ins, "d"),
                f"{clock / 1e6:g} MHz" if clock else "—",
                f"{100 * share:.3g} %" if share is not None else "—",
            ]
        )
    return rows


def interface_section(plan, prefix: str, header: str, target_rows: list[dict], clock_hz: float | None = None) -> str:
    fn = table(["function", "what it does"], [[f"<code>{esc(p)}</code>", esc(d)] for p, d in functions(header, prefix)], left=2)
    head = ["field", "C type", "Q format", "real value", "unit", "range", "meaning"]
    sizes = struct_bytes(header, prefix)
    size_text = ", ".join(f"{k} {v} B" for k, v in sizes.items())
    metrics = (
        table(
            [
                "target",
                "opt",
                ".text (B)",
                "stack (B)",
                "instructions (cycles on the AVR) per step, max",
                "clock",
                f"CPU load per period (h = {plan.program.h:g} s)",
            ],
            metric_rows(plan, target_rows, clock_hz),
            left=2,
        )
        if target_rows
        else '<p class="muted">Code size, stack and instructions per step: give the target results '
        "(<code>ctrlgen report --target-json FILE</code>, from <code>python -m ctrlgen.sil.target --cost --json</code>).</p>"
    )
    return (
        '<h2 id="interface">Interface and metrics</h2>'
        + fn
        + table(head, field_rows(plan, header, prefix), left=2)
        + f"<p>Data: {esc(size_text)} (no heap, no static data: the caller owns every struct). "
        + (
            f"The CPU load is at {clock_hz / 1e6:g} MHz (the config's target.clock_hz)"
            if clock_hz
            else "The CPU load is at the emulated board's clock (the config's target.clock_hz sets another)"
        )
        + ", one instruction per cycle on the Cortex-M (the AVR's rows count cycles).</p>"
        + metrics
    )
