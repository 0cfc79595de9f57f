"""The example firmware's command line: ``python -m ctrlgen.sil.target.examples [--mcu
cortex-m4|atmega328p] [CONTROLLER[WORD] ...]`` builds and runs each generated controller's
example (:mod:`ctrlgen.sil.target.firmware`, :mod:`ctrlgen.sil.target.firmware_avr`) and
compares it with the SIL."""

from __future__ import annotations

import sys
from pathlib import Path

from ctrlgen.codegen.render import prefix_for
from ctrlgen.design.designs import Design
from ctrlgen.fixed.plan import Plan
from ctrlgen.pipeline import plan_controller
from ctrlgen.sil.scenario import THESIS
from ctrlgen.sil.target import firmware_avr as avr
from ctrlgen.sil.target.firmware import TARGET, example, expected_lines, hold_of, run_example
from ctrlgen.sil.target.toolchain import TargetError

MCUS = ("cortex-m4", "atmega328p")
USAGE = "usage: python -m ctrlgen.sil.target.examples [--mcu cortex-m4|atmega328p] [CONTROLLER[WORD] ...]"


def _avr_line(d: Design, plan: Plan, source_dir: Path) -> tuple[str, bool]:
    """Run the ATmega328P example of ``plan`` and compare it with the SIL: (report line, ok)."""
    from ctrlgen.sil.build import build
    from ctrlgen.sil.compiled import run_c

    res = avr.run_avr_example(d, plan, source_dir)
    run = run_c(build(plan, source_dir=source_dir), avr.QUIET_THESIS, hold=hold_of(plan))
    same = res.lines == expected_lines(run)
    period = round(plan.program.h * avr.AVR_HZ)
    sizes = (
        f"flash {res.text + res.data} B of {avr.FLASH}, RAM {res.data + res.bss} B + stack {res.stack} B of {avr.RAM}"
        f"{'' if res.fits else ' (DOES NOT FIT)'}"
    )
    cycles = f"step {res.step_cycles} cycles, Timer1 interrupt {res.isr_cycles}, plant ready {res.plant_cycles} of {period}"
    verdict = "bit-identical to the SIL" if same else "DIFFERS from the SIL"
    return (
        f"{prefix_for(plan.controller, plan.word, d.config)}: {len(run.ins)} steps ({hold_of(plan)}), {verdict}; {sizes}; {cycles}",
        same and res.fits,
    )


def main(argv: list[str] | None = None) -> int:
    from ctrlgen.config import Config
    from ctrlgen.design.designs import CONTROLLERS
    from ctrlgen.pipeline import design_all
    from ctrlgen.sil.build import build
    from ctrlgen.sil.compiled import run_c
    from ctrlgen.sil.target.toolchain import GENERATED

    args = list(argv if argv is not None else sys.argv[1:])
    mcu = "cortex-m4"
    if "--mcu" in args:
        i = args.index("--mcu")
        mcu = args[i + 1] if i + 1 < len(args) else ""
        del args[i : i + 2]
    known = {f"{n}{w}" for n in CONTROLLERS for w in (32, 16)}
    bad = [a for a in args if a not in known]
    if mcu not in MCUS or bad:
        what = (
            f"--mcu {mcu!r}: must be one of {', '.join(MCUS)}"
            if mcu not in MCUS
            else f"{bad[0]!r}: not a controller ({', '.join(sorted(known))})"
        )
        print(f"firmware: {what} ({USAGE})", file=sys.stderr)
        return 2
    d = design_all(Config())
    if mcu == "atmega328p":
        print(
            "atmega328p under simavr, 16 MHz: the thesis scenario without its measurement noise (60 s; r and the load "
            "are computed on the device from their steps; the sinusoidal noise is left out: its double-precision sin() "
            "cannot be reproduced bit for bit there, and its table would not fit in 32 KB of flash)"
        )
    ok = True
    for word in (32, 16):
        for name in CONTROLLERS:
            if args and f"{name}{word}" not in args:
                continue
            plan = plan_controller(d, name, word)
            try:
                if mcu == "atmega328p":
                    line, same = _avr_line(d, plan, GENERATED / f"int{word}")
                else:
                    ex = example(d, plan)
                    run = run_c(build(plan, source_dir=GENERATED / f"int{word}"), THESIS, hold=hold_of(plan))
                    same = run_example(ex, GENERATED / f"int{word}") == expected_lines(run)
                    verdict = "bit-identical to the SIL" if same else "DIFFERS from the SIL"
                    line = f"{ex.prefix}: {ex.steps} steps on {TARGET.machine} ({hold_of(plan)}), {verdict}"
            except TargetError as e:
                print(f"firmware: {e}", file=sys.stderr)
                return 1
            ok &= same
            print(line, flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
