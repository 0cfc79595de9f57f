"""The generated C on embedded targets: cross builds, sizes, bit-exact emulated runs and the
cost of a step.

``python -m ctrlgen.sil.target [--generated DIR] [--compile-only | --cost] [--json]``

Targets
  cortex-m4      arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb; run on QEMU's mps2-an386 board.
  cortex-m0plus  arm-none-eabi-gcc -mcpu=cortex-m0plus -mthumb; run on QEMU's microbit board (a
                 Cortex-M0: the same ARMv6-M instruction set, so the same instructions execute).
  atmega328p     avr-gcc -mmcu=atmega328p (AVR's ``int`` has 16 bits: the check that the int16
                 code has no integer-promotion problems); run on simavr, output through USART0,
                 each step timed with Timer1 (simavr counts cycles exactly).
  Both word lengths on each. The Cortex-M programs have a minimal startup (vector table, .bss
  clearing) and use semihosting (BKPT 0xAB) for the output and the exit status.

1. Every controller of ``generated/int32`` and ``generated/int16`` is compiled on its own with
   the host build's strict flags, ``-Os`` (``--cost``: also ``-O2``) and the target's flags;
   .data and .bss must be 0 (no mutable globals, no initialised data).
2. For each controller a test program (templates/target/check_main.c.j2) runs a table of integer
   inputs (the thesis scenario's closed-loop inputs at three windows, every pattern of {min,
   max, 0, -1} on the inputs, uniformly random words, then zeros) through <prefix>_step and
   prints the outputs and the states after each step (and, for PFOH, <prefix>_ramp for every
   DAC slot and two larger j). They are compared integer for integer with
   :class:`ctrlgen.fixed.bittrue.BitTrue` on the same inputs (the ramp with
   ctrlgen.fixed.bittrue.ramp_value).
3. On the Cortex-M cores every step's executed instructions are counted in the same run (method:
   :data:`ctrlgen.sil.target.cost.COUNT_METHOD`); ``--cost`` prints, per controller, core and level,
   their min, mean and max over the thesis inputs and the extremes, the .text and stack frame
   (``-fstack-usage``) of the step, the products of the plan and the ratio to the
   multiply-accumulate bound (:mod:`ctrlgen.sil.target.cost`).

Modules: :mod:`ctrlgen.sil.target.toolchain` (tools, builds, object files), :mod:`ctrlgen.sil.target.vectors`
(plans, inputs, model, program text, parsing; no cross compiler needed), :mod:`ctrlgen.sil.target.emulate`
(build, emulate, compare, count), :mod:`ctrlgen.sil.target.cost` (the cost table).

Before running, the plan digests and file hashes in ``generated/manifest.json`` are checked
against the current plans, so a stale ``generated/`` is reported as such, not as a mismatch.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ctrlgen.codegen.generate import WORD_DIRS
from ctrlgen.codegen.render import prefix_for
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.sil.target.cost import (
    COUNT_METHOD,
    cost_table,
    format_detail,
    format_profile,
    format_recommended,
    format_summary,
    recommended_levels,
)
from ctrlgen.sil.target.emulate import AVR_HZ, TargetError, run_emulated
from ctrlgen.sil.target.toolchain import GENERATED, TARGETS, compile_sizes
from ctrlgen.sil.target.vectors import manifest_problems, nominal, plan_for
from ctrlgen.sil.target.word16 import GOOD_ENOUGH, NOISE_AMPLITUDE, format_word_choices, word_choices

# --------------------------------------------------------------------------- CLI


def report(generated: Path = GENERATED, emulate_runs: bool = True) -> tuple[list[dict], list[str]]:
    """One row per (target, controller) with the sizes and the emulated result; and problems."""
    rows: list[dict] = []
    problems: list[str] = []
    d = nominal()
    if emulate_runs:
        stale = manifest_problems(generated)
        if stale:
            problems += [f"generated/: {p}" for p in stale]
            emulate_runs = False
    for target in TARGETS.values():
        reason = target.skip_reason()
        if reason:
            problems.append(f"skipped: {reason}")
            continue
        can_run = emulate_runs and not target.missing(emulate=True)
        for word in target.words:
            try:
                sizes = compile_sizes(target, word, generated)
            except TargetError as e:
                problems.append(str(e))
                continue
            for s in sizes:
                row = {"target": target.name, "controller": s.prefix, "text": s.text, "data": s.data, "bss": s.bss}
                if s.data or s.bss:
                    problems.append(f"{target.name} {s.prefix}: .data {s.data} + .bss {s.bss} bytes (must be 0)")
                row["emulated"] = "compile only"
                if can_run:
                    name = s.prefix[: -len(str(word))]
                    try:
                        r = run_emulated(target, d, plan_for(name, word), generated / WORD_DIRS[word])
                    except TargetError as e:
                        problems.append(str(e).splitlines()[0])
                        row["emulated"] = "FAILED"
                    else:
                        row["emulated"] = f"{r.matched}/{r.steps} bit-exact" if r.ok else f"MISMATCH {r.mismatches}"
                        row["worst_cycles"] = r.worst_cycles
                        row["best_cycles"] = r.best_cycles
                        row["mean_cycles"] = r.mean_cycles
                        if r.instructions:
                            row["instructions"] = {"min": min(r.instructions), "max": max(r.instructions)}
                        if not r.ok:
                            problems.append(
                                f"{target.name} {s.prefix}: {r.mismatches} mismatching steps; first: {r.first_mismatch}"
                            )
                rows.append(row)
    return rows, problems


def format_table(rows: list[dict]) -> str:
    head = ("target", "controller", ".text B", "data+bss B", "emulated", "per step (-Os): instructions, or AVR cycles at 16 MHz")
    body = []
    for r in rows:
        cost = "-"
        if r.get("instructions"):
            cost = f"{r['instructions']['min']}..{r['instructions']['max']} instructions"
        elif r.get("worst_cycles"):
            cost = f"{r['best_cycles']}..{r['worst_cycles']} cycles ({r['worst_cycles'] / AVR_HZ * 1e6:.0f} us)"
        body.append((r["target"], r["controller"], str(r["text"]), str(r["data"] + r["bss"]), r["emulated"], cost))
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*b) for b in body]
    return "\n".join(line.rstrip() for line in lines)


def print_problems(problems: list[str]) -> None:
    for p in problems:
        print(p if p.startswith("skipped:") else f"problem: {p}")


def cost_main(generated: Path, as_json: bool, controllers: list[str] | None, check_steps: int) -> tuple[list, list[str]]:
    problems = [f"generated/: {p}" for p in manifest_problems(generated)]
    picked = [(n, w) for w in (32, 16) for n in CONTROLLERS if controllers is None or prefix_for(n, w) in controllers]
    rows = []
    for n, w in picked if not problems else ():
        r, p = cost_table(generated, words=(w,), controllers=(n,), check_steps=check_steps)
        rows += r
        problems += [x for x in p if x not in problems]
    choices = word_choices(rows)
    if as_json:
        rec = [
            {"target": t, "word": w, "opt": best, "sums": sums}
            for (t, w), (best, sums) in sorted(recommended_levels(rows).items())
        ]
        doc = {"method": COUNT_METHOD, "rows": [r.to_json() for r in rows], "recommended": rec, "problems": problems}
        doc["m0plus_word"] = [c.__dict__ | {"speedup": c.speedup, "int16_enough": c.sixteen_is_enough} for c in choices]
        sys.stdout.write(json.dumps(doc, indent=2) + "\n")
        return rows, problems
    if rows:
        print("Executed instructions per step: min..max (mean) over the thesis scenario's closed-loop inputs and the extremes")
        print(format_summary(rows))
        rec = format_recommended(rows)
        if rec:
            print("fewest instructions, per core and word length, at:")
            print(rec)
        print()
        print(format_detail(rows))
        print()
        print(f"method: {COUNT_METHOD}.")
        print(
            "bound: 2 instructions per product the step performs with no limit active (the limit corrections are "
            "skipped then; each rounding-error feedback adds two: the residue added and the residue kept) plus the "
            "rounding of each assignment (7 with a 64-bit accumulator, 2 with a 32-bit one), the Cortex-M4's "
            "multiply-accumulate bound; x M4 bound = max / bound. "
            "stack used: the deepest stack word a step wrote, library calls included (the stack below the caller is "
            "painted with a pattern before each step); frame: the step's own frame from -fstack-usage."
        )
        if choices:
            print()
            print(
                "16 bits on the M0+ (mean instructions per step at -Os; accuracy of the bit-true model, which the runs "
                "equal, in closed loop on the thesis scenario against the ideal float design):"
            )
            print(format_word_choices(choices))
            print(
                f"int16 enough: |y2 - y2 ideal| <= {GOOD_ENOUGH:g}, a tenth of the scenario's measurement noise "
                f"({NOISE_AMPLITUDE:g} on y)."
            )
        if check_steps:
            n = sum(r.trace_checked for r in rows)
            print(f"count check: {n} steps ({check_steps} of each input part per build) counted alike by the single-step log.")
            print()
            print(f"Where the instructions go (single-step log, the same {check_steps} steps of each input part):")
            print(format_profile(rows))
    print_problems(problems)
    return rows, problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ctrlgen.sil.target", description=__doc__.splitlines()[0])
    ap.add_argument("--generated", type=Path, default=GENERATED, help="folder with int32/ and int16/ (default generated/)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--compile-only", action="store_true", help="cross builds and sizes, no emulated runs")
    mode.add_argument("--cost", action="store_true", help="instructions per step on the Cortex-M cores at -O2 and -Os")
    ap.add_argument("--controllers", help="with --cost: comma-separated prefixes (e.g. pid32,pfoh_lqg16; default all)")
    ap.add_argument(
        "--check-count", type=int, default=0, metavar="N",
        help="with --cost: also count N steps of each input part by QEMU's single-step log and require the same counts",
    )  # fmt: skip
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    known = [prefix_for(n, w) for w in (32, 16) for n in CONTROLLERS]
    chosen = None
    if args.controllers is not None:
        chosen = [c.strip() for c in args.controllers.split(",") if c.strip()]
        unknown = [c for c in chosen if c not in known]
        if unknown or not chosen:
            print(f"error: --controllers: {', '.join(unknown) or 'empty'} not one of {', '.join(known)}", file=sys.stderr)
            return 2
    if args.check_count < 0:
        print("error: --check-count: must be >= 0", file=sys.stderr)
        return 2
    if args.cost:
        rows, problems = cost_main(args.generated, args.json, chosen, args.check_count)
    else:
        rows, problems = report(args.generated, emulate_runs=not args.compile_only)
        if args.json:
            sys.stdout.write(json.dumps({"rows": rows, "problems": problems}, indent=2) + "\n")
        else:
            print(format_table(rows))
            if rows and any("bit-exact" in r["emulated"] for r in rows):
                print(
                    "emulated: the controller's outputs and states after every step equal the bit-true model "
                    "(thesis closed-loop inputs, every {min,max,0,-1} pattern, random words, zeros)"
                )
                print(f"instructions: {COUNT_METHOD}")
            print_problems(problems)
    failed = [p for p in problems if not p.startswith("skipped:")]
    return 1 if failed or not rows else 0


if __name__ == "__main__":
    raise SystemExit(main())
