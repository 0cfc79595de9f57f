"""Example firmware on the Cortex-M4 in QEMU (mps2-an386): the generated controller driven by
a SysTick interrupt every h, the DAC (the PFOH's ramp(j)) by a second, faster timer
interrupt M times a period, against a model of the ECP 210 compiled into the example, on the
thesis scenario. :func:`expected_lines` is the same loop in Python, the controller bit-true and
the plant in the same double-precision operations in the same order, so the firmware's print
must equal it bit for bit.

The plant model is the exact sampling of the plant over one DAC slot h/M with the slot's input
held (the load -0.1 acts from the first slot at or after t = 20 s, the noise 0.01 sin(20 (t -
40)) is added to both positions at the samples from t = 40 s); it is what ``sil.loop`` simulates
for the staircase hold, except that the load steps on a slot boundary.

    python -m sil.firmware [CONTROLLER[WORD] ...]    # run the examples, print a line each
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from generator.bittrue import BitTrue, ramp_value
from generator.design import Design
from generator.plan import Plan
from generator.render import prefix_for, render_template
from generator.sampling import pfoh

from .scenario import THESIS, Scenario
from .target_run import build_program, emulate, qemu_command  # noqa: F401 (qemu_command: for callers)
from .target_toolchain import PROGRAM_FLAGS, TARGETS, TargetError, compile_controller, run_tool

CLOCK_HZ = 25_000_000  # mps2-an386: core clock and APB timer clock
TARGET = TARGETS["cortex-m4"]
MEASURED = {"y": 2, "y1": 0, "y2": 2}  # plant state of each measured input (x = [y1, ., y2, .])


@dataclass(frozen=True)
class Example:
    plan: Plan
    prefix: str
    m: int  # DAC slots per period
    steps: int
    phi: list[list[float]]
    gamma: list[float]
    r_value: float
    load: float
    load_slot: int
    noise_from: int
    noise: list[float]  # at samples noise_from .. steps-1

    @property
    def h(self) -> float:
        return self.plan.program.h


def example(d: Design, plan: Plan, scenario: Scenario = THESIS, steps: int | None = None) -> Example:
    """The example's data for ``plan`` on a thesis-shaped scenario (one reference step at 0, one
    load step, the sinusoidal noise)."""
    if len(scenario.r_steps) != 1 or scenario.r_steps[0][0] != 0.0 or len(scenario.d_steps) != 1 or scenario.noise_table is not None:
        raise ValueError("the firmware example runs scenarios shaped like the thesis's (one r step at 0, one load step, sinusoidal noise)")
    h, m = plan.program.h, d.config.pfoh.dac_updates
    s = pfoh(d.plant.A, d.plant.B, h / m)
    k = steps or int(round(scenario.t_end / h)) + 1
    load_t, load = scenario.d_steps[0]
    noise_from = min(k, math.ceil(scenario.noise_start / h - 1e-9))
    noise = scenario.noise(np.arange(noise_from, k) * h)[:, 0] if noise_from < k else np.zeros(0)
    return Example(
        plan=plan,
        prefix=prefix_for(plan.controller, plan.word, d.config),
        m=m,
        steps=k,
        phi=[[float(x) for x in row] for row in s.Phi],
        gamma=[float(g) for g in s.Gamma[:, 0]],
        r_value=float(scenario.r_steps[0][1]),
        load=float(load),
        load_slot=math.ceil(load_t * m / h - 1e-9),
        noise_from=noise_from,
        noise=[float(v) for v in noise],
    )


def _advance(ex: Example, x: list[float], v: float) -> list[float]:
    """The firmware's plant_advance, operation for operation."""
    out = []
    for i in range(4):
        p = ex.phi[i]
        s = p[0] * x[0]
        s = s + p[1] * x[1]
        s = s + p[2] * x[2]
        s = s + p[3] * x[3]
        out.append(s + ex.gamma[i] * v)
    return out


def expected_lines(ex: Example) -> list[str]:
    """What the firmware prints: per step 'o <inputs> <u>' (integers), then 'm 0', 'END'."""
    plan = ex.plan
    bt = BitTrue(plan)
    fmts = [plan.formats[v] for v in plan.program.inputs]
    out_idx = {f: bt.names.index(v) for f, v in plan.program.outputs}
    u_lsb = 2.0 ** -plan.formats[plan.u_var].frac
    limits = plan.assign(plan.u_var).clamp
    pfoh_kind = plan.controller == "pfoh_lqg"
    x = [0.0] * 4
    lines = []
    for k in range(ex.steps):
        n = ex.noise[k - ex.noise_from] if k >= ex.noise_from else 0.0
        ins = [fmts[0].to_int(ex.r_value)] + [f.to_int(x[MEASURED[v]] + n) for f, v in zip(fmts[1:], plan.program.inputs[1:])]
        vals = bt.step_int(ins)
        o = {f: vals[i] for f, i in out_idx.items()}
        lines.append("o " + " ".join(str(v) for v in [*ins, o["u"]]))
        for j in range(ex.m):
            dac = ramp_value(o["u_start"], o["du"], j, ex.m, plan.word, limits) if pfoh_kind else o["u"]
            load = ex.load if k * ex.m + j >= ex.load_slot else 0.0
            x = _advance(ex, x, dac * u_lsb + load)
    return lines + ["m 0", "END"]


def render_example(ex: Example) -> str:
    plan = ex.plan
    per_line = 4
    noise = [", ".join(repr(v) for v in ex.noise[i : i + per_line]) for i in range(0, len(ex.noise), per_line)] or ["0.0"]
    h_ticks = round(ex.h * CLOCK_HZ)
    fr = {v: repr(math.ldexp(1.0, plan.formats[v].frac)) for v in plan.program.inputs}
    return render_template(
        "firmware/cortex_m4_example.c.j2",
        prefix=ex.prefix,
        word=plan.word,
        ctype=plan.arith.ctype,
        h=repr(ex.h),
        h_ticks=h_ticks,
        m=ex.m,
        pfoh=plan.controller == "pfoh_lqg",
        slot_type="uint16_t" if plan.word == 16 else "uint32_t",
        steps=ex.steps,
        load_slot=ex.load_slot,
        noise_from=ex.noise_from,
        phi=[[repr(x) for x in row] for row in ex.phi],
        gamma=[repr(g) for g in ex.gamma],
        noise=noise,
        r_value=repr(ex.r_value),
        load=repr(ex.load),
        inputs=list(plan.program.inputs),
        measures=[{"name": v, "index": MEASURED[v], "scale": fr[v]} for v in plan.program.inputs[1:]],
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
        run_tool([TARGET.cc, *TARGET.cflags, "-nostdlib", "-nostartfiles", "-T", "link.ld", "example.o", str(obj), "-lgcc", "-o", elf.name], folder)
        cmd = [
            TARGET.emulator, "-M", TARGET.machine, "-display", "none", "-monitor", "none", "-serial", "none",
            "-semihosting-config", "enable=on,target=native", "-icount", "shift=7", "-kernel", elf.name,
        ]  # fmt: skip
        res = run_tool(cmd, folder, timeout=300)
        return [line.strip() for line in (res.stdout + res.stderr).splitlines() if line.strip()]
    finally:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    from generator.config import Config
    from generator.design import CONTROLLERS, design_all
    from generator.plan import make_plan

    from .target_toolchain import GENERATED

    want = argv if argv is not None else sys.argv[1:]
    d = design_all(Config())
    ok = True
    for word in (32, 16):
        for name in CONTROLLERS:
            if want and f"{name}{word}" not in want:
                continue
            ex = example(d, make_plan(d, name, word))
            got, exp = run_example(ex, GENERATED / f"int{word}"), expected_lines(ex)
            same = got == exp
            ok &= same
            print(f"{ex.prefix}: {ex.steps} steps on {TARGET.machine}, {'bit-identical to the Python model' if same else 'DIFFERS'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
