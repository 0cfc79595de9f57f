"""Evidence computed once per plan, shared by ``ctrlgen run``, ``ctrlgen report`` and
``ctrlgen plan`` through the cache (:mod:`ctrlgen.cache`); what is missing is computed in
parallel over the cores (:mod:`ctrlgen.pool`), one job per plan.

Each result is a pure function of the plan (and of the design, for the comparisons with the
float design), of the source of the stages that compute it, of the compilers and of the
library versions; its cache key digests all of them:

* ``sil``: the generated C on the thesis scenario (the SIL checks, the traces, the peaks of its
  integers, the PFOH DAC staircase): :class:`Evidence`;
* ``behaviour``: the C beside the float design (steady state after the load step, the large
  loads, the load peak): a dict, the main job's summary columns;
* ``plan``: the evidence of ``ctrlgen plan`` (the worst-case and aligned-quantization runs of the
  bit-true model, the steady state and its floor).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctrlgen import cache
from ctrlgen.codegen.templates import STATIC, template_dir
from ctrlgen.design.designs import Design
from ctrlgen.fixed.linear import loop_model
from ctrlgen.fixed.plans import PLAN_CODE
from ctrlgen.pool import ordered_map
from ctrlgen.sil.aligned import aligned_quantization
from ctrlgen.sil.build import Built, build, compilers
from ctrlgen.sil.compiled import run_c, sil_check_run
from ctrlgen.sil.metrics import scenario_metrics
from ctrlgen.sil.scenario import LARGE_LOADS, THESIS, evidence_steps, scenario_for, thesis_scale, worst_case
from ctrlgen.sil.simulate import compare_plan, loop_spec, simulate_float
from ctrlgen.sil.steady import QUIET, steady_state

EVIDENCE_CODE = PLAN_CODE + ("ctrlgen.codegen", "ctrlgen.sil", template_dir(), template_dir() / STATIC)
PARTS = ("sil", "behaviour")

STEADY = (15.0, 20.0)
"""Window of the steady state after the reference step, before the load at 20 s."""

Job = tuple[str, int]


@dataclass
class Evidence:
    """A plan's C on the thesis scenario: ``result`` is ``sil_check(...).to_json()``, ``fixed``
    and ``ideal`` its traces (the C's intersample response and the ideal float program's)."""

    result: dict
    fixed: object
    ideal: object
    peaks: dict[str, float]
    steady_error: float
    steady_error_float: float
    staircase: tuple | None


def plan_evidence(d: Design, plan, steps: int = 1500) -> list[dict]:
    """compare_plan on the plan's scenario (the thesis's on the two-mass plant), on the worst-case sequences for u and y2 (the
    signals aligned) and on the aligned input quantization for u and y2 (the roundings of r and
    the measurements aligned: how far the rounding bound is reached, ctrlgen.sil.aligned)."""
    model = loop_model(plan.quantized_program(), d.plant)
    steps = evidence_steps(plan, steps)
    spec = loop_spec(d, plan.controller)
    outs = ((plan.u_var, "u"), (f"plant_{plan.tracked}", plan.tracked))
    scenarios = (
        [scenario_for(plan)]
        + [worst_case(model, out, steps, spec.h, plan.bounds, name=f"worst-{label}") for out, label in outs]
        + [aligned_quantization(d, plan, steps, out, name=f"aligned-q-{label}") for out, label in outs]
    )
    out = []
    for sc in scenarios:
        c = compare_plan(d, plan, sc)
        fixed = c.pop("traces")[0]
        c["peak_u"] = float(abs(fixed.u).max())
        c["peak_tracked"] = float(abs(fixed.y[:, d.plant.tracked]).max())
        out.append(c)
    return out


def steady_error(trace, window=STEADY) -> float:
    """max |r - y2| at the samples in ``window``."""
    sel = (trace.t >= window[0]) & (trace.t < window[1])
    return float(np.abs(trace.r[sel] - trace.y[sel, 1]).max())


def _staircase(built: Built, run, slots: int, periods: int = 10):
    """(t_ramp, u_ramp, t_stairs, u_stairs) over the first periods after the step, from the
    C's own ramp(j) applied to its recorded outputs."""
    plan = built.plan
    fields = [f for f, _ in plan.program.outputs]
    if "u_start" not in fields or not hasattr(built.lib, f"{built.prefix}_ramp"):
        return None
    ramp = getattr(built.lib, f"{built.prefix}_ramp")
    lsb = plan.formats[plan.u_var].lsb
    h = plan.program.h
    tr, ur, ts, us = [], [], [], []
    for k in range(periods):
        out = built.ffi.new(f"{built.prefix}_out *")
        for c, f in enumerate(fields):
            setattr(out, f, int(run.outs[k, c]))
        t0 = k * h
        tr += [t0, t0 + h]
        ur += [out.u_start * lsb, out.u * lsb]
        for j in range(slots):
            ts.append(t0 + j * h / slots)
            us.append(ramp(out, j) * lsb)
    ts.append(periods * h)
    us.append(us[-1])
    return np.array(tr), np.array(ur), np.array(ts), np.array(us)


def thesis_evidence(built: Built, dac_updates: int) -> Evidence:
    """The SIL checks of ``built`` on the thesis scenario, with the peaks of the bit-true replay
    of the same run and the DAC staircase of its first periods."""
    check, run, bt = sil_check_run(built, scenario_for(built.plan))
    fixed, ideal = check.traces["fixed"], check.traces["float"]
    return Evidence(
        result=check.to_json(),
        fixed=fixed,
        ideal=ideal,
        peaks=bt.peaks_real(),
        steady_error=steady_error(fixed),
        steady_error_float=steady_error(ideal),
        staircase=_staircase(built, run, dac_updates),
    )


def float_run(d, name: str, scenario, substeps: int):
    """The float design's loop on ``scenario`` (stored: the 32- and 16-bit plans of a controller
    compare with the same runs)."""
    key = cache.entry_key("float", EVIDENCE_CODE, d, name, scenario, substeps)
    return cache.cached("float", key, lambda: simulate_float(d, name, scenario, substeps=substeps))


def behaviour(d, built: Built) -> dict:
    """How the generated C behaves next to the float design: steady state after the load step,
    final values under the large loads, the load peak beside the float one, the realization."""
    plan = built.plan
    name = plan.controller
    quiet = run_c(built, QUIET)
    fq = float_run(d, name, QUIET, 1)
    late = fq.t >= 50.0
    loads = {}
    for sc in LARGE_LOADS:
        run = run_c(built, sc)
        loads[sc.name] = float(abs(run.y[-1, 1] - float_run(d, name, sc, 1).y[-1, 1]))
    steady = steady_state(d, plan, fixed=quiet, reference=fq)
    return {
        "realization": plan.realization,
        "offset_free": bool(plan.offset and plan.offset.offset_free),
        "steady_state_err_y2": float(abs(quiet.y[late, 1] - fq.y[late, 1]).max()),
        "y2_lsb": plan.formats[plan.program.measures[-1]].lsb,
        "steady_state_y2": steady["measured"],
        "steady_state_floor_y2": steady["floor"],
        "large_load_final_err": loads,
        "float_load_peak": scenario_metrics(float_run(d, name, THESIS, 8), THESIS)["load_peak"],
    }


def _compilers() -> list:
    """Which compilers build the C (path, size, modification time): a new compiler rebuilds."""
    out = []
    for cc in sorted({*compilers(), "gcc"}):
        path = shutil.which(cc)
        st = os.stat(path) if path else None
        out.append((cc, os.path.realpath(path) if path else None, st and (st.st_size, st.st_mtime_ns)))
    return out


def _key(part: str, d, plan) -> str:
    if part == "sil":
        return cache.entry_key(part, EVIDENCE_CODE, plan, d.config.pfoh.dac_updates, THESIS, _compilers())
    if part == "behaviour":
        return cache.entry_key(part, EVIDENCE_CODE, plan, d, QUIET, LARGE_LOADS, THESIS, _compilers())
    return cache.entry_key(part, EVIDENCE_CODE, plan, d)


_CTX: dict = {}
"""What the forked workers read (set before they fork)."""


def _compute(item: tuple[Job, tuple[str, ...]]) -> dict[str, object]:
    job, parts = item
    d, plans, sources = _CTX["d"], _CTX["plans"], _CTX["sources"]
    plan = plans[job]
    out: dict[str, object] = {}
    if "plan" in parts:
        ev = plan_evidence(d, plan)
        out["plan"] = (ev, steady_state(d, plan) if thesis_scale(plan) else None)
    if "sil" in parts or "behaviour" in parts:
        b = build(plan, source_dir=sources.get(job))
        if "sil" in parts:
            out["sil"] = thesis_evidence(b, d.config.pfoh.dac_updates)
        if "behaviour" in parts:
            out["behaviour"] = behaviour(d, b)
    return out


def evidence(
    d, plans: dict[Job, object], parts: Sequence[str], sources: dict[Job, Path | None] | None = None
) -> dict[Job, dict[str, object]]:
    """``parts`` of the evidence of every plan (job -> part -> result), stored ones from the
    cache, the others computed in parallel; ``sources``: where a job's C is (a generated folder
    holding the bytes it renders to), else it is rendered."""
    jobs = list(plans)
    keys = {(job, part): _key(part, d, plans[job]) for job in jobs for part in parts}
    found = {job: {part: cache.load(part, keys[(job, part)]) for part in parts} for job in jobs}
    todo = [(job, tuple(p for p in parts if found[job][p] is None)) for job in jobs]
    todo = [t for t in todo if t[1]]
    _CTX.update(d=d, plans=plans, sources=sources or {})
    try:
        for (job, _), made in zip(todo, ordered_map(_compute, todo)):
            for part, value in made.items():
                cache.store(part, keys[(job, part)], value)
                found[job][part] = value
    finally:
        _CTX.clear()
    return found
