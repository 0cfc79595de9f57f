"""UBSan run of the generated C: ``python -m ctrlgen.sil.checks.sanitize [--config FILE]``.

Builds every controller at both word lengths with -fsanitize=undefined
-fno-sanitize-recover=all -fno-wrapv (Python's own build flags carry -fwrapv, which would hide
signed overflow; here the controller, the harness and the wrapper are compiled with ours),
runs the thesis scenario in SIL, then drives every input with the extremes of its integer
range (most negative, most positive, zero, -1, in every pattern) for many steps, calling the
PFOH's ramp() for the DAC slots and for j far beyond them at every step.
Any undefined behaviour aborts the process with a report on stderr. Prints a JSON summary;
exits 1 if an output left its limits or a state wrapped instead of saturating.
"""

from __future__ import annotations

import argparse
import itertools
import sys

from ctrlgen.config import load_config
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.jsonio import dumps
from ctrlgen.pipeline import design_all, plan_controller
from ctrlgen.sil.build import build
from ctrlgen.sil.compiled import bittrue_replay, run_c
from ctrlgen.sil.scenario import THESIS


def extremes(built, plan, dac_updates: int, steps: int = 64) -> dict:
    """Every pattern of {min, max, 0, -1} on the inputs, each held for ``steps`` steps; the C
    must equal the bit-true model (which saturates) at every step and keep u in its limits."""
    from ctrlgen.fixed.bittrue import BitTrue

    bt = BitTrue(plan)
    out_fields = [f for f, _ in plan.program.outputs]
    out_idx = [bt.names.index(v) for _, v in plan.program.outputs]
    ffi, lib, p = built.ffi, built.lib, built.prefix
    a = plan.arith
    st, inp, out = ffi.new(f"{p}_state *"), ffi.new(f"{p}_in *"), ffi.new(f"{p}_out *")
    getattr(lib, f"{p}_init")(st)
    step = getattr(lib, f"{p}_step")
    lo, hi = plan.assign(plan.u_var).clamp
    values = (a.word_min, a.word_max, 0, -1)
    names = plan.program.inputs
    ramp = getattr(lib, f"{p}_ramp", None)
    jmax = (1 << 16) - 1 if plan.word == 16 else (1 << 32) - 1
    slots = [0, 1, dac_updates - 1, dac_updates, dac_updates + 1, jmax] if ramp is not None else []
    bad = mismatch = 0
    n = 0
    for pattern in itertools.product(values, repeat=len(names)):
        for name, v in zip(names, pattern):
            setattr(inp, name, v)
        for _ in range(steps):
            step(st, inp, out)
            vals = bt.step_int(list(pattern))
            n += 1
            bad += not lo <= out.u <= hi
            for j in slots:  # the ramp too: any j, any outputs, never outside the limits
                bad += not lo <= ramp(out, j) <= hi
            c_state = [getattr(st, s) for s in plan.program.states]
            mismatch += c_state != bt.state_ints() or [getattr(out, f) for f in out_fields] != [vals[i] for i in out_idx]
    return {
        "steps": n,
        "outputs_outside_limits": bad,
        "bittrue_mismatches": mismatch,
        "saturations": sum(bt.saturations.values()),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ctrlgen.sil.checks.sanitize")
    ap.add_argument("--config")
    args = ap.parse_args(argv)
    d = design_all(load_config(args.config))
    report = {}
    ok = True
    for word in (32, 16):
        for name in CONTROLLERS:
            plan = plan_controller(d, name, word)
            b = build(plan, sanitize=True)
            run = run_c(b, THESIS)
            diff, _ = bittrue_replay(plan, run)
            ext = extremes(b, plan, d.config.pfoh.dac_updates)
            report[b.prefix] = {"thesis_steps": len(run.u), "bittrue_diff": diff} | ext
            ok &= diff == 0 and ext["outputs_outside_limits"] == 0 and ext["bittrue_mismatches"] == 0
    sys.stdout.write(dumps(report))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
