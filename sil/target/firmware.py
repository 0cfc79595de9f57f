"""Example firmware on the Cortex-M4 in QEMU (mps2-an386): the generated controller driven by
a SysTick interrupt every h, the DAC (the PFOH's ramp(j)) by a second, faster timer
interrupt M times a period, against a model of the ECP 210 compiled into the example, on the
thesis scenario. The plant model is the SIL harness's exact sampled plant in the same
double-precision operations, so the firmware prints the trajectory of ``ctrlgen sil`` (with
the DAC staircase for the PFOH) bit for bit: :func:`expected_lines` takes it from the SIL run.

    python -m ctrlgen.sil.target.firmware [CONTROLLER[WORD] ...]    # run the examples, print a line each

``--mcu atmega328p`` runs the ATmega328P example under simavr instead (ctrlgen.sil.target.firmware_avr).
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctrlgen.codegen.render import prefix_for, render_template
from ctrlgen.design.designs import Design
from ctrlgen.design.sampling import pfoh
from ctrlgen.fixed.linear import measured_row
from ctrlgen.fixed.plan import Plan
from ctrlgen.sil.compiled import CRun, disturbance_effect, hold_terms
from ctrlgen.sil.loop import output_noise
from ctrlgen.sil.scenario import Scenario, scenario_for
from ctrlgen.sil.target.toolchain import PROGRAM_FLAGS, TARGETS, TargetError, compile_controller, run_tool

TARGET = TARGETS["cortex-m4"]
CLOCK_HZ = TARGET.clock_hz  # mps2-an386's core clock


def hold_of(plan: Plan) -> str:
    """The hold the example drives: the DAC staircase for the PFOH, else the zero-order hold."""
    return "staircase" if plan.spec.ramp else "zoh"


@dataclass(frozen=True)
class Example:
    plan: Plan
    prefix: str
    m: int  # DAC slots per period
    steps: int
    phi: np.ndarray
    cy: np.ndarray
    g_start: np.ndarray
    g_end: np.ndarray
    g_slot: np.ndarray
    r: np.ndarray
    w: np.ndarray
    noise: np.ndarray


def example(d: Design, plan: Plan, scenario: Scenario | None = None) -> Example:
    """The example's data for ``plan``: the arrays ``ctrlgen.sil.compiled.run_c`` gives the SIL
    harness, on ``scenario`` (default: the plan's, the thesis's on the two-mass plant)."""
    scenario = scenario or scenario_for(plan)
    h, m = plan.program.h, d.config.pfoh.dac_updates
    k = int(round(scenario.t_end / h)) + 1
    t = np.arange(k) * h
    g_s, g_e, g_slot = hold_terms(d.plant, h, hold_of(plan), m)
    return Example(
        plan=plan,
        prefix=prefix_for(plan.controller, plan.word, d.config),
        m=m,
        steps=k,
        phi=pfoh(d.plant.A, d.plant.B, h).Phi,
        cy=np.asarray(d.plant.C, dtype=float),
        g_start=g_s,
        g_end=g_e,
        g_slot=g_slot,
        r=np.asarray(scenario.r(t), dtype=float),
        w=disturbance_effect(d.plant, h, scenario, k),
        noise=output_noise(scenario, t, np.arange(k), d.plant.p),
    )


def expected_lines(run: CRun) -> list[str]:
    """What the firmware must print for the SIL run ``run``: per step 'o <inputs> <outputs>'
    (integers), then 'm 0' (no period missed a DAC update) and 'END'."""
    rows = [" ".join(str(int(v)) for v in [*i, *o]) for i, o in zip(run.ins, run.outs)]
    return [f"o {r}" for r in rows] + ["m 0", "END"]


def _doubles(a) -> list[str]:
    return [repr(float(x)) for x in np.atleast_1d(a)]


def render_example(ex: Example) -> str:
    plan = ex.plan
    h_ticks = round(plan.program.h * CLOCK_HZ)
    fr = {v: repr(math.ldexp(1.0, plan.formats[v].frac)) for v in plan.program.inputs}
    per_line = 6
    r = _doubles(ex.r)
    return render_template(
        "firmware/cortex_m4_example.c.j2",
        prefix=ex.prefix,
        word=plan.word,
        ctype=plan.arith.ctype,
        h=repr(plan.program.h),
        h_ticks=h_ticks,
        m=ex.m,
        pfoh=plan.spec.ramp,
        slot_type="uint16_t" if plan.word == 16 else "uint32_t",
        steps=ex.steps,
        phi=[_doubles(row) for row in ex.phi],
        cy=[_doubles(row) for row in ex.cy],
        g_start=_doubles(ex.g_start),
        g_end=_doubles(ex.g_end),
        g_slot=[_doubles(row) for row in ex.g_slot],
        r=[", ".join(r[i : i + per_line]) for i in range(0, len(r), per_line)],
        w=[_doubles(row) for row in ex.w],
        noise=[_doubles(row) for row in ex.noise],
        inputs=list(plan.program.inputs),
        outputs=[f for f, _ in plan.program.outputs],
        measures=[{"name": v, "index": measured_row(plan.spec.plant, v), "scale": fr[v]} for v in plan.program.inputs[1:]],
        scale={"r": fr["r"]},
        u_lsb=repr(2.0 ** -plan.formats[plan.u_var].frac),
    )


def run_example(ex: Example, source_dir: Path, keep: bool = False) -> list[str]:
    """Build the example against the controller in ``source_dir`` and run it on QEMU; the lines
    it printed."""
    missing = TARGET.skip_reason(emulate=True)
    if missing:
        raise TargetError(missing)
    folder = Path(tempfile.mkdtemp(prefix=f"ctrlgen-firmware-{ex.prefix}-"))
    try:
        obj = compile_controller(TARGET, source_dir, ex.prefix, folder, "-O2")
        (folder / "example.c").write_text(render_example(ex))
        code, ram = TARGET.memory
        (folder / "link.ld").write_text(
            render_template("target/cortex_m.ld.j2", machine=TARGET.machine, target=TARGET.name, code_length=code, ram_length=ram)
        )
        run_tool([TARGET.cc, *PROGRAM_FLAGS, *TARGET.cflags, f"-I{source_dir}", "-c", "example.c", "-o", "example.o"], folder)
        elf = folder / f"{ex.prefix}.example.elf"
        run_tool(
            [
                TARGET.cc,
                *TARGET.cflags,
                "-nostdlib",
                "-nostartfiles",
                "-T",
                "link.ld",
                "example.o",
                str(obj),
                "-lgcc",
                "-o",
                elf.name,
            ],
            folder,
        )
        cmd = [
            TARGET.emulator, "-M", TARGET.machine, "-display", "none", "-monitor", "none", "-serial", "none",
            "-semihosting-config", "enable=on,target=native", "-icount", "shift=7", "-kernel", elf.name,
        ]  # fmt: skip
        res = run_tool(cmd, folder, timeout=300)
        return [line.strip() for line in (res.stdout + res.stderr).splitlines() if line.strip()]
    finally:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)
