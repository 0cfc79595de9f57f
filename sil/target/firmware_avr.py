"""Example firmware on the ATmega328P under simavr: Timer1's compare interrupt calls the
generated ``step`` every h, for the PFOH Timer2's compare interrupt writes ``ramp(j)`` M times a
period, against the exact sampled plant run in the main loop with IEEE double arithmetic in
integers (``templates/static/f64.h``: avr-gcc's ``double`` has 32 bits), so the run is the
SIL's bit for bit. Flash (32 KB) and RAM (2 KB) hold no per-sample tables: the scenario goes in
as the samples where r and the load change (and the load's effect for the periods with a step
inside), so it must be piecewise constant and free of measurement noise. The default,
:data:`QUIET_THESIS`, is the thesis scenario without its noise (a sinusoid, whose
double-precision ``sin`` the device cannot reproduce bit for bit).
"""

from __future__ import annotations

import math
import shutil
import struct
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctrlgen.codegen.render import prefix_for, render_template
from ctrlgen.codegen.templates import static_bytes
from ctrlgen.design.designs import Design
from ctrlgen.design.sampling import pfoh
from ctrlgen.fixed.linear import measured_row
from ctrlgen.fixed.plan import Plan
from ctrlgen.sil.scenario import Scenario
from ctrlgen.sil.target.emulate import AVR_HZ, emulate
from ctrlgen.sil.target.firmware import example
from ctrlgen.sil.target.toolchain import (
    DEFAULT_OPT,
    PROGRAM_FLAGS,
    TARGETS,
    TargetError,
    compile_controller,
    object_size,
    run_tool,
)
from ctrlgen.sil.target.vectors import console_lines

TARGET = TARGETS["atmega328p"]
FLASH, RAM = 32 * 1024, 2 * 1024
QUIET_THESIS = Scenario(noise_amp=0.0, name="thesis without noise")
"""The thesis scenario (reference step at 0, load -0.1 from 20 s, to 60 s) without measurement noise."""
TIMER1_PRESCALE = 8
TIMER2_PRESCALES = (1, 8, 32, 64, 128, 256, 1024)  # clock select 1..7


def f64_literal(x: float) -> str:
    """A double as its IEEE bit pattern, commented with its value."""
    bits = struct.unpack("<Q", struct.pack("<d", float(x)))[0]
    return f"UINT64_C(0x{bits:016X}) /* {float(x)!r} */"


def _lits(a) -> list[str]:
    return [f64_literal(v) for v in np.atleast_1d(a)]


def _changes(values: np.ndarray) -> list[tuple[int, str]]:
    """(sample, value) where a per-sample signal takes a new value (bitwise), from sample 0."""
    bits = values.astype(float).view(np.uint64)
    return [(k, f64_literal(values[k])) for k in range(len(values)) if k == 0 or bits[k] != bits[k - 1]]


def timer2(h: float, m: int) -> tuple[int, int]:
    """(prescaler, ticks) of the DAC timer: the finest clock whose 8-bit compare reaches h/M,
    ticks rounded down, so the M-1 slots after the sample's end before the next sample."""
    cycles = h * AVR_HZ / m
    for pre in TIMER2_PRESCALES:
        if math.floor(cycles / pre) <= 256:
            return pre, math.floor(cycles / pre)
    raise TargetError(f"h/M = {h / m:g} s is longer than Timer2 reaches at {AVR_HZ} Hz")


def render_avr_example(d: Design, plan: Plan, scenario: Scenario = QUIET_THESIS) -> str:
    """The example's C for ``plan`` on ``scenario`` (refused, naming why, if the device cannot run it)."""
    ex = example(d, plan, scenario)  # the arrays the SIL harness gets, as for the M4 example
    h, m, k = plan.program.h, ex.m, ex.steps
    if np.any(ex.noise != 0.0):
        raise TargetError(f"scenario {scenario.name}: the ATmega328P example runs scenarios without measurement noise")
    if d.plant.n != 4 or d.plant.p != 2 or k >= 0xFFFF:
        raise TargetError(f"scenario {scenario.name}: the example is for the two-mass plant and fewer than 65535 samples")
    t1_ticks = round(h * AVR_HZ / TIMER1_PRESCALE)
    if t1_ticks > 0x10000:
        raise TargetError(f"h = {h:g} s is longer than Timer1 reaches at {AVR_HZ} Hz")
    pre, t2_ticks = timer2(h, m)
    gl = pfoh(d.plant.A, d.plant.B_load, h).Gamma[:, 0]  # as disturbance_effect
    dk = np.asarray(scenario.d(np.arange(k) * h), dtype=float)
    w = ex.w
    inside = [i for i in range(k) if np.any(w[i].view(np.uint64) != (dk[i] * gl).view(np.uint64))]
    fr = {v: plan.formats[v].frac for v in plan.program.inputs}
    return render_template(
        "firmware/atmega328p_example.c.j2",
        prefix=ex.prefix,
        scenario=scenario.name,
        mhz=AVR_HZ // 1_000_000,
        word=plan.word,
        ctype=plan.arith.ctype,
        h=repr(h),
        t1_ticks=t1_ticks,
        m=m,
        t2_prescale=pre,
        t2_cs=TIMER2_PRESCALES.index(pre) + 1,
        t2_ticks=t2_ticks,
        t2_cycles=t2_ticks * pre,
        pfoh=plan.spec.ramp,
        slot_type="uint16_t" if plan.word == 16 else "uint32_t",
        steps=k,
        phi=[_lits(row) for row in ex.phi],
        cy=[_lits(row) for row in ex.cy],
        g_start=_lits(ex.g_start),
        g_end=_lits(ex.g_end),
        g_slot=[_lits(row) for row in ex.g_slot],
        g_load=_lits(gl),
        u_lsb=f64_literal(2.0 ** -plan.formats[plan.u_var].frac),
        r_changes=_changes(ex.r),
        d_changes=_changes(dk),
        w_inside=[(i, _lits(w[i])) for i in inside],
        frac=fr,
        inputs=list(plan.program.inputs),
        outputs=[f for f, _ in plan.program.outputs],
        measures=[{"name": v, "index": measured_row(plan.spec.plant, v), "frac": fr[v]} for v in plan.program.inputs[1:]],
    )


@dataclass
class AvrRun:
    lines: list[str]  # the 'o' lines, then 'm <missed>' and 'END' (the form of firmware.expected_lines)
    text: int  # bytes of flash: .text + .data of the ELF
    data: int
    bss: int
    stack: int  # most bytes of stack used (measured: painted RAM)
    step_cycles: int  # worst controller step (Timer1 at clk/8: to 8 cycles)
    isr_cycles: int  # worst Timer1 interrupt, from the compare match
    plant_cycles: int  # worst time after the sample when the plant model had the next inputs ready

    @property
    def fits(self) -> bool:
        return self.text + self.data <= FLASH and self.data + self.bss + self.stack <= RAM


def run_avr_example(d: Design, plan: Plan, source_dir: Path, scenario: Scenario = QUIET_THESIS, keep: bool = False) -> AvrRun:
    """Build the example against the controller in ``source_dir`` and run it on simavr."""
    missing = TARGET.skip_reason(emulate=True)
    if missing:
        raise TargetError(missing)
    prefix = prefix_for(plan.controller, plan.word, d.config)
    folder = Path(tempfile.mkdtemp(prefix=f"ctrlgen-firmware-avr-{prefix}-"))
    try:
        obj = compile_controller(TARGET, source_dir, prefix, folder, DEFAULT_OPT)
        (folder / "f64.h").write_bytes(static_bytes("f64.h"))
        (folder / "example.c").write_text(render_avr_example(d, plan, scenario))
        flags = [*PROGRAM_FLAGS, *TARGET.cflags]
        run_tool([TARGET.cc, *flags, f"-I{source_dir}", "-c", "example.c", "-o", "example.o"], folder)
        elf = folder / f"{prefix}.example.elf"
        run_tool([TARGET.cc, *TARGET.cflags, "-Os", "example.o", str(obj), "-o", elf.name], folder)
        text, data, bss = object_size(TARGET, elf)
        printed = console_lines(emulate(TARGET, elf, timeout=900.0))
    finally:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)
    stats = {line.split()[0]: [int(v) for v in line.split()[1:]] for line in printed if line[:2] in ("c ", "s ")}
    if "c" not in stats or "s" not in stats:
        raise TargetError(f"{prefix} on {TARGET.name}: the example did not finish:\n" + "\n".join(printed[-20:]))
    lines = [line for line in printed if line[:2] == "o " or line[:2] == "m " or line == "END"]
    return AvrRun(lines, text, data, bss, stats["s"][0], *stats["c"])
