"""``ctrlgen sil`` with plant effects: the compiled C, called step by step, against the plant
with its effects (ctrlgen.sil.effects), beside the float controller on the same plant.

The C must still equal its bit-true model at every sample. The plan's error bounds are proven
for the ideal plant, so with effects |C - float| is reported, not judged.
"""

from __future__ import annotations

import numpy as np

from ctrlgen.fixed.bittrue import BitTrue
from ctrlgen.sil.effects import CStep, run_effects
from ctrlgen.sil.metrics import scenario_metrics
from ctrlgen.sil.simulate import float_controller, loop_spec


def active_effects(e) -> list[str]:
    names = []
    if e.mismatch:
        names.append("mismatch " + ", ".join(f"{k} {100 * v:+g}%" for k, v in e.mismatch))
    if e.bumpers:
        names.append("bumpers")
    if e.counts_per_m:
        names.append(f"encoder {e.counts_per_m:g}/m")
    if e.delay:
        names.append(f"delay {e.delay:g} h")
    names += [f"{f.kind} {f.sensor}" for f in e.faults]
    return names


def effects_check(d, built, scenario, substeps: int = 8) -> tuple[dict, dict]:
    """The C on the plant with the scenario's effects beside the float controller: the result
    (plain values, as ``ctrlgen sil --json`` prints it) and the two runs' traces."""
    e = scenario.effects
    plan = built.plan
    name = plan.controller
    spec = loop_spec(d, name)
    plant = e.plant(d.config.plant)
    c = CStep(built)
    kw = dict(measure_both=spec.measure_all, hold=spec.hold, substeps=substeps)
    tc, rail = run_effects(plant, c, scenario, spec.h, e, **kw)
    tf, _ = run_effects(plant, float_controller(d, name), scenario, spec.h, e, **kw)
    bt = BitTrue(plan)
    for ins in c.ins:
        bt.step_int(ins)
    bits = c.bittrue_diff()
    thesis_shaped = scenario.r_steps and scenario.d_steps and 0.0 < scenario.d_steps[0][0] < scenario.t_end
    res = {
        "controller": name,
        "word": plan.word,
        "scenario": scenario.name,
        "effects": active_effects(e),
        "steps": len(tc.t),
        "max_abs_diff_bittrue": bits,
        "max_abs_diff_u_float": float(np.abs(tc.u - tf.u).max()),
        "max_abs_diff_y2_float": float(np.abs(tc.y[:, 1] - tf.y[:, 1]).max()),
        "bumper_contacts": len(rail.contacts),
        "saturations": sum(bt.saturations.values()),
        "limit_clamps": sum(bt.clamps.values()),
        "metrics": scenario_metrics(tc, scenario) if thesis_shaped else {},
        "within_bounds": bits == 0,
    }
    return res, {"fixed": tc, "float": tf}


def effects_line(res: dict) -> str:
    return (
        f"{res['controller']}{res['word']} {res['scenario']} ({'; '.join(res['effects'])}): {res['steps']} steps, "
        f"bit-true diff {res['max_abs_diff_bittrue']}, |C - float| u {res['max_abs_diff_u_float']:.3g} y2 {res['max_abs_diff_y2_float']:.3g}, "
        f"saturations {res['saturations']}, bumper contacts {res['bumper_contacts']}: {'ok' if res['within_bounds'] else 'FAILED'} "
        "(the error bounds are proven for the ideal plant)"
    )
