"""The SIL evidence the report shows: each controller's generated C run against the exact
plant on the thesis scenario (the SIL's own checks), its simulated peaks, steady-state error
and PFOH DAC staircase."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ctrlgen.sil.build import build
from ctrlgen.sil.scenario import THESIS
from ctrlgen.sil.sil import bittrue_replay, run_c, sil_check

STEADY = (15.0, 20.0)
"""Window of the steady state after the reference step, before the load at 20 s."""


@dataclass
class Evidence:
    result: dict
    fixed: object
    ideal: object
    peaks: dict[str, float]
    steady_error: float
    steady_error_float: float
    staircase: tuple | None


def steady_error(trace, window=STEADY) -> float:
    """max |r - y2| at the samples in ``window``."""
    sel = (trace.t >= window[0]) & (trace.t < window[1])
    return float(np.abs(trace.r[sel] - trace.y[sel, 1]).max())


def _staircase(built, run, plan, slots: int, periods: int = 10):
    """(t_ramp, u_ramp, t_stairs, u_stairs) over the first periods after the step, from the
    C's own ramp(j) applied to its recorded outputs."""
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


_CTX: dict = {}
"""What the forked workers read (set before the pool starts; nothing is pickled on the way in)."""


def _one(job) -> Evidence:
    d, plans, generated, fresh = _CTX["args"]
    plan = plans[job]
    src = generated / f"int{job[1]}" if generated is not None and job in fresh else None
    b = build(plan, source_dir=src)
    check = sil_check(b, THESIS)
    traces, res = check.traces, check.to_json()
    run = run_c(b, THESIS)
    _, bt = bittrue_replay(plan, run)
    return Evidence(
        result=res,
        fixed=traces["fixed"],
        ideal=traces["float"],
        peaks=bt.peaks_real(),
        steady_error=steady_error(traces["fixed"]),
        steady_error_float=steady_error(traces["float"]),
        staircase=_staircase(b, run, plan, d.config.pfoh.dac_updates),
    )


def prepare(d, plans: dict, generated: Path | None, fresh: set[tuple[str, int]]) -> None:
    """What :func:`collect` runs; call it before forking the pool."""
    _CTX["args"] = (d, plans, generated, fresh)


def collect(pool=None) -> dict[tuple[str, int], Evidence]:
    """Build every plan's C (from ``generated`` where it is fresh, else rendered) and run it,
    one job per controller in the forked ``pool`` (or here)."""
    plans = _CTX["args"][1]
    jobs = sorted(plans, key=lambda j: (-j[1], j[0]))
    if pool is None:
        return {job: _one(job) for job in jobs}
    return dict(zip(jobs, pool.map(_one, jobs)))
